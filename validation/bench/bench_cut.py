"""Cutting benchmarks: time to cut box meshes with triangle surfaces.

Run ``python validation/bench/bench_cut.py``; prints a table and writes ``bench_cut.json``
beside this file. Cases:

* ``sheet-1k``: a 1050-element 6-tet box cut by a wavy sheet of 100 triangles (issue 2);
* ``fig4``: the paper's Fig. 4, 320 elements and 32 planes (289 sticks).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

import cutfem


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


def planes(xs, axis):
    out_p, out_t = [], []
    for x in xs:
        q = np.array([[-1, -1], [2, -1], [2, 2], [-1, 2]], float)
        out_t.append(np.array([[0, 1, 2], [0, 2, 3]]) + 4 * len(out_p))
        out_p.append(np.insert(q, axis, x, axis=1))
    return np.vstack(out_p), np.vstack(out_t)


def cases():
    sheet_mesh = cutfem.box_mesh((1, 1, 1), (5, 5, 7), "6tet")
    yield "sheet-1k", sheet_mesh, wavy_sheet()
    xs = (np.arange(16) + 0.5) / 16 + 0.013
    px, tx = planes(xs, 0)
    py, ty = planes(xs - 0.027, 1)
    yield "fig4", cutfem.box_mesh((1, 1, 1), (4, 4, 4), "5tet"), (np.vstack([px, py]),
                                                                  np.vstack([tx, ty + len(px)]))


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (median reported)")
    args = parser.parse_args(argv)
    rows = []
    print(f"machine: {platform.machine()} {platform.processor() or ''}, python "
          f"{platform.python_version()}")
    print(f"{'case':10s} {'tets':>6s} {'tris':>5s} {'cut tets':>8s} {'copies':>7s} "
          f"{'pieces':>6s} {'median s':>9s}")
    for name, mesh, surf in cases():
        times = []
        for _ in range(args.repeat):
            emb0 = cutfem.EmbeddedMesh(mesh)
            t0 = time.perf_counter()
            emb = emb0.cut(surf)
            times.append(time.perf_counter() - t0)
        row = {"case": name, "tets": int(mesh.t.shape[1]), "triangles": int(len(surf[1])),
               "cut_tets": len(emb.cut_tetrahedra()), "copies": int(emb.n_elements),
               "pieces": int(emb.n_pieces), "median_s": float(np.median(times)),
               "times_s": times}
        rows.append(row)
        print(f"{name:10s} {row['tets']:6d} {row['triangles']:5d} {row['cut_tets']:8d} "
              f"{row['copies']:7d} {row['pieces']:6d} {row['median_s']:9.3f}")
    out = Path(__file__).with_suffix(".json")
    out.write_text(json.dumps(rows, indent=2))
    return rows


if __name__ == "__main__":
    main()
