"""Newton's line search against a plain full-step Newton on a large Neo-Hookean cantilever.

The cantilever of issue 21: box 10 x 1 x 1, 150 x 15 x 15 cubes of six tetrahedra (116k DOFs,
P1), E = 1e4, nu = 0.3, clamped at x = 0, dead traction (0, 0, -5) on x = 10, 4 load steps,
Newton tolerance 1e-8, AMG-CG to 1e-6. Three runs, each in its own process and interleaved:

* ``cutfem``: ``Problem.solve`` (the line search of ``cutfem.fem.newton``);
* ``plain``: the same problem, the same linear solver and AMG reuse, full Newton steps,
  halved only while an element would invert (the reference the line search must not lose to);
* ``before``: ``cutfem run`` of the same scene on the code at ``--before`` (a checkout of the
  baseline commit, default ``/work/wt/baseline``; skipped when it does not exist).

Prints Newton iterations per load step, wall time and the tip deflection of each, writes
``bench_line_search.json``. ``--cells 40x4x4`` gives a quick run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DEFAULT_CELLS = "150x15x15"
E, NU, TRACTION, STEPS, CG_RTOL, NEWTON_RTOL = 1e4, 0.3, -5.0, 4, 1e-6, 1e-8


def _scene(cells) -> str:
    return f"""[mesh]
box = {{ size = [10.0, 1.0, 1.0], cells = {list(cells)}, pattern = "6tet" }}
[material]
model = "neo-hookean"
E = {E}
nu = {NU}
[[boundary]]
region = {{ side = "x-" }}
displacement = [0.0, 0.0, 0.0]
[[load]]
kind = "traction"
region = {{ side = "x+" }}
traction = [0.0, 0.0, {TRACTION}]
[solver]
linear = "amg"
rtol = {CG_RTOL}
newton_tol = {NEWTON_RTOL}
load_steps = {STEPS}
[[probe]]
name = "tip"
point = [10.0, 0.5, 0.5]
"""


def _problem(cells):
    import cutfem
    from cutfem.fem import NeoHookean, Problem

    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((10.0, 1.0, 1.0), cells, "6tet"))
    prob = Problem(emb, NeoHookean.from_E_nu(E, NU))
    prob.add_dirichlet("x-")
    prob.add_traction("x+", traction=(0.0, 0.0, TRACTION))
    return prob


def _tip(prob, u) -> float:
    el, bary = prob.emb.locate([[10.0, 0.5, 0.5]])
    return float((prob.disc.point_operator(el, bary) @ u)[2])


def run_cutfem(cells) -> dict:
    """Problem.solve with the library's Newton."""
    import cutfem  # noqa: F401  (imports are not part of the solve)

    t0 = time.perf_counter()
    prob = _problem(cells)
    res = prob.solve(load_steps=STEPS, solver="amg", rtol=NEWTON_RTOL, linear_rtol=CG_RTOL)
    return {"iterations": [len(st.linear_iterations) for st in res.steps],
            "seconds": time.perf_counter() - t0, "tip": _tip(prob, res.u),
            "dofs": prob.n_dofs}


def run_plain(cells) -> dict:
    """Full Newton steps (halved only while an element inverts), same linear solver."""
    from cutfem.fem.linsolve import AMGCache, solve_linear
    from cutfem.fem.newton import Restriction

    t0 = time.perf_counter()
    prob = _problem(cells)
    fixed, values = prob.constraints()
    free = np.setdiff1d(np.arange(prob.n_dofs), fixed)
    restrict, cache, B = Restriction(free), AMGCache(), prob.null_space(free)
    u = np.zeros(prob.n_dofs)
    iterations = []
    for k in range(1, STEPS + 1):
        s = k / STEPS
        ref, its = None, 0
        while True:
            _, g, _ = prob.evaluate(u, s, tangent=False)
            rn = float(np.linalg.norm(g[free]))
            ref = max(prob.load_norm(s, free), rn) if ref is None else ref
            if rn <= NEWTON_RTOL * ref:
                break
            if its == 50:
                raise RuntimeError(f"plain Newton: no convergence in load step {k}")
            du, _ = solve_linear(restrict(prob.tangent(u, s)), -g[free], "amg", near_null=B,
                                 rtol=CG_RTOL, accept=1e-3, cache=cache)
            alpha = 1.0
            while True:
                trial = u.copy()
                trial[free] += alpha * du
                if np.isfinite(prob.energy(trial, s)):
                    break
                alpha *= 0.5
            u, its = trial, its + 1
        iterations.append(its)
    return {"iterations": iterations, "seconds": time.perf_counter() - t0,
            "tip": _tip(prob, u), "dofs": prob.n_dofs}


def run_before(cells, tree: Path) -> dict | None:
    """``cutfem run`` of the scene on the code in ``tree`` (wall time of the whole command)."""
    if not (tree / "cutfem").is_dir():
        return None
    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp) / "scene.toml"
        scene.write_text(_scene(cells))
        # run in the tree: ``python -m`` puts the working directory first on sys.path, so a
        # run from a checkout would import that checkout's cutfem whatever PYTHONPATH says
        env, where = dict(os.environ, PYTHONPATH=str(tree)), str(tree)
        imported = subprocess.run([sys.executable, "-c", "import cutfem; print(cutfem.__file__)"],
                                  check=True, env=env, cwd=where, capture_output=True,
                                  text=True).stdout.strip()
        if not Path(imported).resolve().is_relative_to(tree.resolve()):
            raise RuntimeError(f"--before {tree}: cutfem imports from {imported}")
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "cutfem.cli", "run", str(scene), "--out",
                        str(Path(tmp) / "out")], check=True, env=env, cwd=where,
                       capture_output=True)
        seconds = time.perf_counter() - t0
        summary = json.loads((Path(tmp) / "out" / "summary.json").read_text())
    return {"iterations": [n["iterations"] for n in summary["newton"]], "seconds": seconds,
            "tip": summary["probes"]["tip"]["displacement"][2], "dofs": None}


def _child(which: str, cells) -> dict:
    cmd = [sys.executable, __file__, "--child", which, "--cells", "x".join(map(str, cells))]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", default=DEFAULT_CELLS,
                    help="cubes per direction (another size than the issue's is printed, "
                    "not written to bench_line_search.json)")
    ap.add_argument("--before", default="/work/wt/baseline",
                    help="checkout of the baseline commit ('' to skip)")
    ap.add_argument("--child", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    cells = tuple(int(v) for v in args.cells.split("x"))
    if args.child:
        print(json.dumps({"cutfem": run_cutfem, "plain": run_plain}[args.child](cells)))
        return
    rows = []
    for which in ("cutfem", "plain", "before"):
        if which == "before":
            got = run_before(cells, Path(args.before)) if args.before else None
            if got is None:
                continue
        else:
            got = _child(which, cells)
        rows.append({"run": which, "cells": args.cells,
                     "iterations": ",".join(map(str, got["iterations"])),
                     "total_iterations": sum(got["iterations"]),
                     "seconds": round(got["seconds"], 2), "tip": got["tip"]})
        print(f"{which:8s} iterations {rows[-1]['iterations']:14s} (total "
              f"{rows[-1]['total_iterations']:2d})  {got['seconds']:8.1f} s  tip "
              f"{got['tip']:.6f}", flush=True)
    if args.cells != DEFAULT_CELLS:
        return
    from _results import write  # noqa: PLC0415 (the benchmark helper beside this script)

    ours = next(r for r in rows if r["run"] == "cutfem")
    plain = next(r for r in rows if r["run"] == "plain")
    write(__file__, title="Newton line search against plain full-step Newton (116k DOFs)",
          columns=[("run", "run"), ("cells", "cells"), ("iterations", "Newton its per step"),
                   ("total_iterations", "total"), ("seconds", "wall s"), ("tip", "tip w")],
          rows=rows,
          targets=[{"what": "Newton iterations: line search <= plain full-step Newton",
                    "target": f"<= {plain['total_iterations']}",
                    "measured": str(ours["total_iterations"]),
                    "met": ours["total_iterations"] <= plain["total_iterations"]}])


if __name__ == "__main__":
    sys.path.insert(0, str(HERE))
    main()
