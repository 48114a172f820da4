"""2D cutting benchmarks: a line through a large triangle mesh, and the paper's Fig. 1.

Run ``python validation/bench/bench_cut2d.py``; prints a table (best of ``--repeat`` runs,
process CPU time and wall time per stage) and writes ``bench_cut2d.json`` beside this file.
Cases:

* ``line-<n>``: ``box_mesh`` of the unit square in ``n x n`` squares of two triangles
  (``2 n^2`` triangles; ``--sizes``, default up to 707, about one million triangles),
  ``EmbeddedMesh(mesh)``, one tilted line across the whole mesh;
* ``fig1``: the paper's Fig. 1 sheet (128 triangles) and spiral cut (17 turns, 1020
  segments); the paper reports 587 triangles in the final embedding mesh;
* ``fig1-scene`` (skip with ``--no-scene``): the whole scene ``docs/examples/fig1_cloth.toml``
  (one second of hanging cloth, the spiral cut arriving at 0.05 s; a few minutes), run once:
  CPU and wall time of the run and of its cut, Newton iterations.
"""

from __future__ import annotations

import argparse
import platform
import resource
import time
from pathlib import Path

import numpy as np
from _results import scaling, write

import cutfem
from cutfem.examples import fig1_spiral

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"

LINE = (np.array([[-0.1, 0.1234567], [1.1, 0.8765432]]), np.array([[0, 1]]))
PAPER_FIG1 = {"triangles": 128, "after": 587}


def _timed(fn, *args):
    c0, w0 = time.process_time(), time.perf_counter()
    out = fn(*args)
    return out, time.process_time() - c0, time.perf_counter() - w0


def line_case(n: int, repeat: int) -> dict:
    best = None
    for _ in range(repeat):
        mesh, c_mesh, w_mesh = _timed(cutfem.box_mesh, (1.0, 1.0), (n, n), "2tri")
        emb, c_emb, w_emb = _timed(cutfem.EmbeddedMesh, mesh)
        cut, c_cut, w_cut = _timed(emb.cut, LINE)
        row = {"case": f"line-{n}", "triangles": int(mesh.t.shape[1]),
               "line_triangles": int(mesh.t.shape[1]),       # the x of the scaling fit only
               "cut_triangles": len(cut.cut_triangles()), "elements": int(cut.n_elements),
               "pieces": int(cut.n_pieces), "mesh_cpu_s": c_mesh, "embed_cpu_s": c_emb,
               "cut_cpu_s": c_cut, "cut_wall_s": w_cut,
               "total_cpu_s": c_mesh + c_emb + c_cut, "total_wall_s": w_mesh + w_emb + w_cut}
        if best is None or row["total_cpu_s"] < best["total_cpu_s"]:
            best = row
    return best


def fig1_case(repeat: int) -> dict:
    best = None
    for _ in range(repeat):
        mesh, spiral = fig1_spiral()
        emb = cutfem.EmbeddedMesh(mesh)
        cut, c_cut, w_cut = _timed(emb.cut, spiral)
        row = {"case": "fig1", "triangles": int(mesh.t.shape[1]),
               "cut_triangles": len(cut.cut_triangles()), "elements": int(cut.n_elements),
               "pieces": int(cut.n_pieces), "mesh_cpu_s": 0.0, "embed_cpu_s": 0.0,
               "cut_cpu_s": c_cut, "cut_wall_s": w_cut, "total_cpu_s": c_cut,
               "total_wall_s": w_cut}
        if best is None or row["cut_cpu_s"] < best["cut_cpu_s"]:
            best = row
    return best


def scene_case() -> dict:
    """The Fig. 1 cloth scene, run once (its cut timed inside the run)."""
    import tempfile

    scene = cutfem.Scene.from_toml(EXAMPLES / "fig1_cloth.toml")
    with tempfile.TemporaryDirectory() as tmp:
        res, c_run, w_run = _timed(lambda: scene.run(out=Path(tmp) / "fig1",
                                                     progress="quiet"))
    s = res.summary
    cut = s["cuts"][0]
    return {"case": "fig1-scene", "triangles": int(s["counts"]["original_elements"]),
            "cut_triangles": int(s["counts"].get("cut_elements", 0)),
            "elements": int(cut["elements"]), "pieces": int(cut["pieces"]),
            "mesh_cpu_s": 0.0, "embed_cpu_s": 0.0, "cut_cpu_s": None,      # timed in the run
            "cut_wall_s": float(cut.get("seconds", float("nan"))),
            "total_cpu_s": c_run, "total_wall_s": w_run,
            "steps": int(s["solve"]["steps"]),
            "newton_iterations": int(sum(n.get("iterations", 0) for n in s["newton"]))}


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (best reported)")
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 250, 500, 707],
                        help="squares per side of the line cases")
    parser.add_argument("--no-scene", action="store_true",
                        help="skip the Fig. 1 scene (a few minutes)")
    args = parser.parse_args(argv)
    print(f"machine: {platform.machine()} {platform.processor() or ''}, python "
          f"{platform.python_version()}")
    header = (f"{'case':9s} {'triangles':>9s} {'cut':>6s} {'elements':>9s} {'mesh':>6s} "
              f"{'embed':>6s} {'cut cpu':>8s} {'cut wall':>8s} {'total':>7s}")
    print(header)
    rows = [fig1_case(args.repeat)] + [line_case(n, args.repeat) for n in args.sizes]
    if not args.no_scene:
        rows.append(scene_case())
    for r in rows:
        print(f"{r['case']:9s} {r['triangles']:9d} {r['cut_triangles']:6d} {r['elements']:9d} "
              f"{r['mesh_cpu_s']:6.2f} {r['embed_cpu_s']:6.2f} {r['cut_cpu_s'] or np.nan:8.3f} "
              f"{r['cut_wall_s']:8.3f} {r['total_cpu_s']:7.2f}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory {peak:.0f} MiB")
    fig1 = rows[0]
    print(f"Fig. 1: {fig1['triangles']} triangles -> {fig1['elements']} after the cut "
          f"(paper: {PAPER_FIG1['triangles']} -> {PAPER_FIG1['after']})")
    lines = [r for r in rows if r["case"].startswith("line")]
    write(__file__, title="Cutting in 2D: a line through a large mesh, and Fig. 1", rows=rows,
          columns=[("case", "case"), ("triangles", "triangles"),
                   ("cut_triangles", "cut triangles"), ("elements", "elements after"),
                   ("pieces", "pieces"), ("mesh_cpu_s", "box_mesh CPU s"),
                   ("embed_cpu_s", "EmbeddedMesh CPU s"), ("cut_cpu_s", "cut CPU s"),
                   ("cut_wall_s", "cut wall s"), ("total_cpu_s", "total CPU s")],
          scalings=[scaling(lines, "line_triangles", "cut_cpu_s", "line cut CPU s")],
          extra={"paper_fig1": PAPER_FIG1, "peak_memory_mib": peak})
    return rows


if __name__ == "__main__":
    main()
