"""Cutting benchmarks: time to cut box meshes with triangle surfaces.

Run ``python validation/bench/bench_cut.py``; prints a table (median of ``--repeat`` runs,
process CPU time and wall time) and writes ``bench_cut.json`` beside this file. Cases:

* ``sheet-1k``: a 1050-element 6-tet box cut by a wavy sheet of 100 triangles;
* ``fig2``: the paper's Fig. 2, one tetrahedron and 50 random triangles (target 5 s);
* ``fig4``: the paper's Fig. 4, 320 elements and 32 planes, 289 sticks (target 2 s).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
from _results import write

import cutfem
from cutfem.examples import fig4_sticks

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"
TARGET_S = {"fig2": 5.0, "fig4": 2.0}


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


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (median reported)")
    args = parser.parse_args(argv)
    rows = []
    print(f"machine: {platform.machine()} {platform.processor() or ''}, python "
          f"{platform.python_version()}")
    print(f"{'case':10s} {'tets':>6s} {'tris':>5s} {'cut tets':>8s} {'copies':>7s} "
          f"{'pieces':>6s} {'cpu s':>7s} {'wall s':>7s}")
    for name, mesh, surf in cases():
        cpu, wall = [], []
        for _ in range(args.repeat):
            emb0 = cutfem.EmbeddedMesh(mesh)
            c0, w0 = time.process_time(), time.perf_counter()
            emb = emb0.cut(surf)
            cpu.append(time.process_time() - c0)
            wall.append(time.perf_counter() - w0)
        row = {"case": name, "tets": int(emb0.n_elements), "triangles": int(len(surf[1])),
               "cut_tets": len(emb.cut_tetrahedra()), "copies": int(emb.n_elements),
               "pieces": int(emb.n_pieces), "cpu_s": float(np.median(cpu)),
               "wall_s": float(np.median(wall))}
        rows.append(row)
        print(f"{name:10s} {row['tets']:6d} {row['triangles']:5d} {row['cut_tets']:8d} "
              f"{row['copies']:7d} {row['pieces']:6d} {row['cpu_s']:7.3f} {row['wall_s']:7.3f}")
    targets = [{"what": f"{r['case']}: {r['tets']} elements, {r['triangles']} triangles, "
                        f"{r['copies']} copies",
                "target": f"< {TARGET_S[r['case']]:g} s", "measured": f"{r['wall_s']:.2f} s wall",
                "met": r["wall_s"] < TARGET_S[r["case"]]} for r in rows if r["case"] in TARGET_S]
    write(__file__, title="Cutting the paper's scenes", rows=rows, targets=targets,
          columns=[("case", "case"), ("tets", "elements"), ("triangles", "triangles"),
                   ("cut_tets", "cut elements"), ("copies", "copies"), ("pieces", "pieces"),
                   ("cpu_s", "CPU s (median)"), ("wall_s", "wall s (median)")])
    return rows


if __name__ == "__main__":
    main()
