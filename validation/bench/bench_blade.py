"""Incremental cut steps: a blade advancing through a mesh, 10 triangles per step.

Prints per mesh size the median time of one step (a strip of 10 small triangles that touches a
few dozen tetrahedra) and how many tetrahedra a step touched; writes ``bench_blade.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

import cutfem


def blade_step(k: int, width: float = 0.03, depth: float = 0.12):
    """Ten triangles: a strip along x at y = 0.503, advancing in x with k."""
    x0 = 0.05 + k * width
    xs = np.linspace(x0, x0 + width, 6)
    top = np.column_stack([xs, np.full(6, 0.5031), np.full(6, 0.5 + depth / 2)])
    bot = np.column_stack([xs, np.full(6, 0.5031), np.full(6, 0.5 - depth / 2)])
    pts = np.vstack([top, bot])
    tris = [[i, i + 1, 6 + i] for i in range(5)] + [[i + 1, 7 + i, 6 + i] for i in range(5)]
    return pts, np.array(tris)


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[12, 26])
    parser.add_argument("--steps", type=int, default=6)
    args = parser.parse_args(argv)
    print(f"machine: {platform.machine()}, python {platform.python_version()}")
    print(f"{'tets':>8s} {'touched/step':>12s} {'median ms':>10s} {'of which rebuild ms':>20s}")
    rows = []
    for n in args.sizes:
        emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (n, n, n), "6tet"))
        times, touched = [], []
        for k in range(args.steps):
            before = len(emb.cut_tetrahedra())
            t0 = time.perf_counter()
            emb = emb.cut(blade_step(k))
            times.append(time.perf_counter() - t0)
            touched.append(len(emb.cut_tetrahedra()) - before)
        t0 = time.perf_counter()
        type(emb)._from_states(emb._base, emb._states)
        rebuild = time.perf_counter() - t0
        row = {"tets": int(emb._base.T.shape[0]), "touched_per_step": float(np.mean(touched)),
               "median_step_ms": 1e3 * float(np.median(times)), "rebuild_ms": 1e3 * rebuild}
        rows.append(row)
        print(f"{row['tets']:8d} {row['touched_per_step']:12.0f} {row['median_step_ms']:10.1f} "
              f"{row['rebuild_ms']:20.1f}")
    Path(__file__).with_suffix(".json").write_text(json.dumps(rows, indent=2))
    return rows


if __name__ == "__main__":
    main()
