"""Cutting benchmarks: time to cut box meshes with triangle surfaces.

Run ``python validation/bench/bench_cut.py``; prints a table and writes ``bench_cut.json``
beside this file. Each case runs in fresh processes against the baseline tree (the ``before``
column, see ``_sidebyside.py``) and this one, interleaved: the best of ``--repeat`` cuts after a
warm-up cut, best of ``--runs`` processes; with the speed-up, the peak memory of each and the
percentage of signs the compiled kernel decided exactly. Cases:

* ``sheet-1k``: a 1050-element 6-tet box cut by a wavy sheet of 100 triangles;
* ``fig2``: the paper's Fig. 2, one tetrahedron and 50 random triangles (target 0.3 s);
* ``fig4``: the paper's Fig. 4, 320 elements and 32 planes, 289 sticks (target 0.25 s).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
from _results import write
from _sidebyside import emit, merge, reset_kernel_stats, side_by_side, worker_argv

import cutfem
from cutfem.examples import fig4_sticks

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"
TARGET_S = {"fig2": 0.3, "fig4": 0.25}


def wavy_sheet(nu: int = 10, nv: int = 5, amp: float = 0.08):
    u, v = np.meshgrid(np.linspace(-0.1, 1.1, nu + 1), np.linspace(-0.1, 1.1, nv + 1),
                       indexing="ij")
    z = 0.5 + amp * np.sin(2 * np.pi * u) * np.cos(np.pi * v)
    pts = np.column_stack([u.ravel(), v.ravel(), z.ravel()])
    idx = np.arange(pts.shape[0]).reshape(nu + 1, nv + 1)
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
    tris = np.vstack([np.column_stack([a.ravel(), b.ravel(), c.ravel()]),
                      np.column_stack([a.ravel(), c.ravel(), d.ravel()])])
    return pts, tris


def cases():
    sheet_mesh = cutfem.box_mesh((1, 1, 1), (5, 5, 7), "6tet")
    yield "sheet-1k", sheet_mesh, wavy_sheet()
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    yield "fig2", (tet, np.array([[0, 1, 2, 3]])), cutfem.read_surface(
        EXAMPLES / "fig2_triangles.obj")
    yield "fig4", *fig4_sticks()


def worker(argv: list[str]) -> None:
    """One case, timed in this process after one warm-up cut (imports, compilation)."""
    name, repeat = argv[0], int(argv[1])
    reset_kernel_stats()
    for case, mesh, surf in cases():
        if case != name:
            continue
        cpu, wall = [], []
        for k in range(repeat + 1):
            emb0 = cutfem.EmbeddedMesh(mesh)
            c0, w0 = time.process_time(), time.perf_counter()
            emb = emb0.cut(surf)
            if k == 0:
                reset_kernel_stats()
                continue
            cpu.append(time.process_time() - c0)
            wall.append(time.perf_counter() - w0)
        emit({"case": name, "tets": int(emb0.n_elements), "triangles": int(len(surf[1])),
              "cut_tets": len(emb.cut_tetrahedra()), "copies": int(emb.n_elements),
              "pieces": int(emb.n_pieces), "cpu_s": float(min(cpu)), "wall_s": float(min(wall))})


def main(argv=None) -> list[dict]:
    work = worker_argv(argv)
    if work is not None:
        return worker(work)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="timed cuts per process (best)")
    parser.add_argument("--runs", type=int, default=2,
                        help="interleaved before / after processes per case (best)")
    parser.add_argument("--no-before", action="store_true", help="skip the baseline column")
    args = parser.parse_args(argv)
    rows = []
    print(f"machine: {platform.machine()} {platform.processor() or ''}, python "
          f"{platform.python_version()}")
    print(f"{'case':10s} {'tets':>6s} {'tris':>5s} {'cut tets':>8s} {'copies':>7s} "
          f"{'pieces':>6s} {'before s':>8s} {'wall s':>7s} {'speed-up':>8s} {'MB':>6s} "
          f"{'exact %':>8s}")
    for name, _, _ in cases():
        before, after = side_by_side(__file__, [name, str(args.repeat)], repeat=args.runs,
                                     before=not args.no_before)
        row = merge(before, after, keys=("wall_s", "cpu_s"))
        row["exact_percent"] = 100 * row.get("exact_fraction", 0.0)
        rows.append(row)
        nan = float("nan")
        print(f"{name:10s} {row['tets']:6d} {row['triangles']:5d} {row['cut_tets']:8d} "
              f"{row['copies']:7d} {row['pieces']:6d} {row.get('before_wall_s', nan):8.3f} "
              f"{row['wall_s']:7.3f} {row.get('speedup_wall_s') or nan:8.2f} "
              f"{row['peak_mb']:6.0f} {row['exact_percent']:8.4f}", flush=True)
    targets = [{"what": f"{r['case']}: {r['tets']} elements, {r['triangles']} triangles, "
                        f"{r['copies']} copies",
                "target": f"<= {TARGET_S[r['case']]:g} s", "measured": f"{r['wall_s']:.2f} s wall",
                "met": r["wall_s"] <= TARGET_S[r["case"]]} for r in rows if r["case"] in TARGET_S]
    write(__file__, title="Cutting the paper's scenes", rows=rows, targets=targets,
          columns=[("case", "case"), ("tets", "elements"), ("triangles", "triangles"),
                   ("cut_tets", "cut elements"), ("copies", "copies"), ("pieces", "pieces"),
                   ("before_wall_s", "before: wall s (9e05139)"), ("wall_s", "wall s"),
                   ("speedup_wall_s", "speed-up (wall)"), ("cpu_s", "CPU s"),
                   ("speedup_cpu_s", "speed-up (CPU)"), ("before_peak_mb", "before: peak MB"),
                   ("peak_mb", "peak MB"), ("exact_percent", "% signs decided exactly")])
    return rows


if __name__ == "__main__":
    main()
