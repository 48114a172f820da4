"""Measured peak memory of each stage against the estimates that refuse what cannot fit.

Every case runs in a fresh process; before each stage the resident set's high-water mark is
reset (:func:`cutfem.resources.measured_peak`), so a stage's figure is its own peak above what
existed before it. Beside it is the estimate the library checks before allocating
(``cutfem.box_meshes``, ``cutfem.cutting.footprint``, ``cutfem.fem.footprint``,
``cutfem.scene.footprint``) and their ratio; the target is a ratio within [0.5, 2] everywhere.
The last rows are whole scene runs (``Scene.run`` writing its outputs) against the scene's
chained estimate, and the time a refused scene takes from ``Scene.run`` to the error.

    python validation/bench/bench_memory.py            # ~3 min on 2 idle cores, < 1 GiB
    python validation/bench/bench_memory.py --quick    # the smaller half
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _results import write  # noqa: E402

MB = 2.0**20

#: (kind, parameters); "mesh" cases measure the box mesh and the embedded mesh, "problem"
#: cases the setup, the pattern with the first tangent and a static solve, "cut" a plane cut.
CASES = [
    ("mesh", {"cells": [40, 40, 40], "pattern": "6tet"}),
    ("mesh", {"cells": [40, 40, 40], "pattern": "5tet"}),
    ("mesh", {"cells": [32, 32, 32], "pattern": "bcc"}),
    ("mesh", {"cells": [400, 400], "pattern": "4tri"}),
    ("problem", {"cells": [32, 32, 32], "order": 1, "solver": "amg"}),
    ("problem", {"cells": [16, 16, 16], "order": 2, "solver": "amg"}),
    ("problem", {"cells": [24, 24, 24], "order": 1, "solver": "amg", "material": "neo"}),
    ("problem", {"cells": [16, 16, 16], "order": 1, "solver": "direct"}),
    ("problem", {"cells": [8, 8, 8], "order": 2, "solver": "direct"}),
    ("cut", {"cells": [32, 32, 32]}),
    ("scene", {"cells": [32, 32, 32], "order": 1, "linear": "amg"}),
    ("scene", {"cells": [12, 12, 12], "order": 2, "linear": "amg"}),
    ("refusal", {"cells": [100000, 100000, 100000]}),
]
QUICK = [
    ("mesh", {"cells": [20, 20, 20], "pattern": "6tet"}),
    ("mesh", {"cells": [200, 200], "pattern": "2tri"}),
    ("problem", {"cells": [16, 16, 16], "order": 1, "solver": "amg"}),
    ("problem", {"cells": [8, 8, 8], "order": 2, "solver": "amg"}),
    ("problem", {"cells": [12, 12, 12], "order": 1, "solver": "direct"}),
    ("cut", {"cells": [16, 16, 16]}),
    ("scene", {"cells": [16, 16, 16], "order": 1, "linear": "amg"}),
    ("refusal", {"cells": [100000, 100000, 100000]}),
]


def _stage(rows: list, stage: str, what: str, fn, estimate, **counts):
    """Run ``fn`` under :func:`measured_peak`; append a row with its estimate."""
    import gc

    from cutfem.resources import measured_peak

    gc.collect()
    t0 = time.perf_counter()
    with measured_peak() as m:
        result = fn()
    est = estimate(result) if callable(estimate) else estimate
    rows.append({"stage": stage, "case": what, **counts, "measured_mb": m.peak / MB,
                 "estimate_mb": est / MB, "ratio": est / max(m.peak, 1), "method": m.method,
                 "seconds": time.perf_counter() - t0})
    return result


def _mesh_case(p: dict, rows: list) -> None:
    import cutfem
    from cutfem.box_meshes import box_mesh_footprint
    from cutfem.cutting.footprint import uncut_footprint

    cells, pattern = p["cells"], p["pattern"]
    what = f"{'x'.join(map(str, cells))} {pattern}"
    size = [1.0] * len(cells)
    mesh = _stage(rows, "box mesh", what, lambda: cutfem.box_mesh(size, cells, pattern),
                  box_mesh_footprint(cells, pattern).peak)
    m = mesh.t.shape[1]
    _stage(rows, "embedded mesh", what, lambda: cutfem.EmbeddedMesh(mesh),
           uncut_footprint(m, len(cells)).peak, elements=m)


def _problem_case(p: dict, rows: list) -> None:
    import numpy as np

    import cutfem
    from cutfem.fem import LinearElastic, NeoHookean, Problem
    from cutfem.fem.footprint import (
        linear_solve_footprint,
        setup_footprint,
        stiffness_nonzeros,
        tangent_footprint,
    )

    cells, order, solver = p["cells"], p["order"], p["solver"]
    neo = p.get("material") == "neo"
    what = f"{'x'.join(map(str, cells))} P{order} {solver}{' neo-hookean' if neo else ''}"
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 1.0, 1.0), cells))
    material = (NeoHookean if neo else LinearElastic).from_E_nu(1.0, 0.3)
    n_el, n_nodes = emb.n_elements, emb.n_nodes
    nnz = stiffness_nonzeros(n_nodes, n_el, order)

    def setup():
        prob = Problem(emb, material, order=order)
        prob.add_dirichlet("x-")
        prob.add_gravity((0.0, -1e-3, 0.0), density=1.0)
        return prob

    prob = _stage(rows, "problem setup", what, setup, setup_footprint(n_el, order).peak,
                  elements=n_el)
    K = _stage(rows, "pattern + tangent", what, lambda: prob.tangent(np.zeros(prob.n_dofs)),
               tangent_footprint(n_el, order, nnz).peak, elements=n_el, dofs=prob.n_dofs)
    rows[-1]["nonzeros"] = int(K.nnz)
    rows[-1]["nonzeros_estimate"] = int(nnz)
    del K
    _stage(rows, f"{solver} solve", what, lambda: prob.solve(solver=solver),
           linear_solve_footprint(prob.n_dofs, nnz, solver, nonlinear=neo).peak,
           elements=n_el, dofs=prob.n_dofs)


def _cut_case(p: dict, rows: list) -> None:
    import cutfem
    from cutfem.cutting.distribution import soup_insertions
    from cutfem.cutting.footprint import cut_footprint
    from cutfem.cutting.soup import as_triangle_soup
    from cutfem.examples import plane_square

    cells = p["cells"]
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 1.0, 1.0), cells))
    surface = as_triangle_soup(plane_square((0.5013, 0.4987, 0.5031), (0.3, 0.5, 0.81), 2.0))
    pairs = sum(len(v) for v in soup_insertions(emb, *surface).values())
    _stage(rows, "plane cut", f"{'x'.join(map(str, cells))} 6tet", lambda: emb.cut(surface),
           cut_footprint(pairs, emb.n_elements).peak, elements=emb.n_elements, pairs=pairs)


def _scene_dict(cells, order: int = 1, linear: str = "amg") -> dict:
    return {"mesh": {"box": {"size": [4.0, 1.0, 1.0], "cells": list(cells)}},
            "material": {"E": 200e9, "nu": 0.3, "density": 7850.0},
            "discretization": {"order": order}, "solver": {"linear": linear},
            "boundary": [{"region": {"side": "x-"}}],
            "load": [{"kind": "gravity", "acceleration": [0.0, -9.81, 0.0]}]}


def _scene_case(p: dict, rows: list) -> None:
    from cutfem.box_meshes import box_mesh_counts
    from cutfem.scene import Scene
    from cutfem.scene.footprint import peak_stage, scene_footprint

    scene = Scene(_scene_dict(p["cells"], p["order"], p["linear"]))
    nodes, elements = box_mesh_counts(p["cells"])
    peak, _ = peak_stage(scene_footprint(scene.spec, nodes, elements))
    with tempfile.TemporaryDirectory() as tmp:
        _stage(rows, "scene run", f"{'x'.join(map(str, p['cells']))} P{p['order']} "
               f"{p['linear']}", lambda: scene.run(out=Path(tmp) / "out", progress="quiet"),
               peak, elements=elements)


def _refusal_case(p: dict, rows: list) -> None:
    from cutfem.errors import ResourceError
    from cutfem.scene import Scene

    scene = Scene(_scene_dict(p["cells"]))
    t0 = time.perf_counter()
    try:
        scene.run(progress="quiet")
    except ResourceError as exc:
        rows.append({"stage": "refusal", "case": "x".join(map(str, p["cells"])),
                     "seconds": time.perf_counter() - t0, "message": str(exc)})


KINDS = {"mesh": _mesh_case, "problem": _problem_case, "cut": _cut_case,
         "scene": _scene_case, "refusal": _refusal_case}


def _child(case: str) -> None:
    kind, params = json.loads(case)
    rows: list = []
    KINDS[kind](params, rows)
    print(json.dumps(rows))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller cases")
    ap.add_argument("--case", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case:
        _child(args.case)
        return
    rows = []
    for case in QUICK if args.quick else CASES:
        out = subprocess.run([sys.executable, __file__, "--case", json.dumps(case)],
                             capture_output=True, text=True, check=True)
        got = json.loads(out.stdout.strip().splitlines()[-1])
        for r in got:
            if "ratio" in r:
                print(f"{r['stage']:18s} {r['case']:28s} measured {r['measured_mb']:8.1f} MB "
                      f"estimate {r['estimate_mb']:8.1f} MB  ratio {r['ratio']:.2f}", flush=True)
            else:
                print(f"{r['stage']:18s} {r['case']:28s} refused in {r['seconds'] * 1e3:.1f} ms: "
                      f"{r['message']}", flush=True)
        rows += got
    ratios = [r["ratio"] for r in rows if "ratio" in r]
    refusals = [r["seconds"] for r in rows if r["stage"] == "refusal"]
    targets = [{"what": "estimate / measured peak, every stage", "target": "within [0.5, 2]",
                "measured": f"{min(ratios):.2f}-{max(ratios):.2f}",
                "met": all(0.5 <= r <= 2 for r in ratios)}]
    if refusals:
        targets.append({"what": "refusal of the 1e15-cell scene (Scene.run to the error)",
                        "target": "< 1 s", "measured": f"{max(refusals) * 1e3:.1f} ms",
                        "met": max(refusals) < 1.0})
    write(__file__, title="Peak memory of each stage against its estimate",
          columns=[("stage", "stage"), ("case", "case"), ("elements", "elements"),
                   ("dofs", "DOFs"), ("measured_mb", "measured MB"),
                   ("estimate_mb", "estimate MB"), ("ratio", "estimate / measured")],
          rows=rows, targets=targets)


if __name__ == "__main__":
    main()
