"""Incremental cut steps: a blade advancing through a mesh, 10 triangles per step.

Prints per mesh size the median time of one step (a strip of 10 small triangles that touches a
few dozen tetrahedra), how many tetrahedra a step re-cut (their subdivision changed) and how many
it cut for the first time, the first step apart (it builds the spatial index and the node
grouping of the uncut mesh, once per mesh), the time to label the connected pieces of the new
mesh (a pass over the whole mesh, done on demand and not part of a step) and the time to build
the mesh from its states from scratch; writes ``bench_blade.json``.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from _results import scaling, write

import cutfem


def blade_step(k: int, h: float = 1 / 26):
    """Ten triangles: a strip in the plane y = 0.5031, advancing in x with k.

    Its size follows the mesh spacing ``h`` (1.1 h wide, 4.4 h deep), so that a step touches
    about the same number of elements, some 50, on every mesh.
    """
    width, depth = 1.1 * h, 4.4 * h
    x0 = 0.05 + k * width
    xs = np.linspace(x0, x0 + width, 6)
    top = np.column_stack([xs, np.full(6, 0.5031), np.full(6, 0.5 + depth / 2)])
    bot = np.column_stack([xs, np.full(6, 0.5031), np.full(6, 0.5 - depth / 2)])
    pts = np.vstack([top, bot])
    tris = [[i, i + 1, 6 + i] for i in range(5)] + [[i + 1, 7 + i, 6 + i] for i in range(5)]
    return pts, np.array(tris)


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[12, 26, 40],
                        help="cubes per edge (6 tetrahedra per cube)")
    parser.add_argument("--steps", type=int, default=6)
    args = parser.parse_args(argv)
    print(f"machine: {platform.machine()}, python {platform.python_version()}")
    print(f"{'tets':>8s} {'re-cut/step':>12s} {'new/step':>9s} {'first ms':>9s} "
          f"{'median ms':>10s} {'pieces ms':>10s} {'rebuild ms':>11s}")
    rows = []
    for n in args.sizes:
        emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (n, n, n), "6tet"))
        times, changed, new, pieces = [], [], [], []
        for k in range(args.steps + 1):
            t0 = time.perf_counter()
            nxt = emb.cut(blade_step(k, 1.0 / n))
            times.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            _ = nxt.n_pieces
            pieces.append(time.perf_counter() - t0)
            changed.append(sum(1 for t, st in nxt.states.items() if emb.states.get(t) is not st))
            new.append(len(nxt.states) - len(emb.states))
            emb = nxt
        first, times, changed, new = times[0], times[1:], changed[1:], new[1:]
        t0 = time.perf_counter()
        type(emb).from_states(emb.topology, emb.states)
        rebuild = time.perf_counter() - t0
        row = {"tets": int(emb.topology.T.shape[0]), "changed_per_step": float(np.mean(changed)),
               "new_per_step": float(np.mean(new)), "first_step_ms": 1e3 * first,
               "median_step_ms": 1e3 * float(np.median(times)),
               "pieces_ms": 1e3 * float(np.median(pieces[1:])), "rebuild_ms": 1e3 * rebuild}
        rows.append(row)
        print(f"{row['tets']:8d} {row['changed_per_step']:12.0f} {row['new_per_step']:9.0f} "
              f"{row['first_step_ms']:9.1f} {row['median_step_ms']:10.1f} "
              f"{row['pieces_ms']:10.1f} {row['rebuild_ms']:11.1f}")
    fit = scaling(rows, "tets", "median_step_ms", "blade step: ms against mesh elements")
    near = min(rows, key=lambda r: abs(r["tets"] - 100_000))
    targets = [{"what": f"blade step, 10 triangles, {near['changed_per_step']:.0f} elements "
                        f"re-cut, {near['tets']}-element mesh",
                "target": "< 50 ms", "measured": f"{near['median_step_ms']:.1f} ms",
                "met": near["median_step_ms"] < 50.0},
               {"what": "step time against mesh size", "target": "independent (exponent ~0)",
                "measured": "n/a" if fit["exponent"] is None else f"{fit['exponent']:.2f}",
                "met": fit["exponent"] is not None and fit["exponent"] < 0.15}]
    write(__file__, title="Incremental cut steps: a blade, 10 triangles per step", rows=rows,
          targets=targets, scalings=[fit],
          columns=[("tets", "elements"), ("changed_per_step", "elements re-cut / step"),
                   ("new_per_step", "newly cut / step"),
                   ("first_step_ms", "first step ms (builds indexes)"),
                   ("median_step_ms", "median step ms"),
                   ("pieces_ms", "piece labels ms (on demand)"),
                   ("rebuild_ms", "mesh from states ms")])
    return rows


if __name__ == "__main__":
    main()
