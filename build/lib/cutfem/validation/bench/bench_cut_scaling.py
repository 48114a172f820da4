"""Cutting throughput: one plane through box meshes of growing size.

Prints, per size, the number of tetrahedra, the number the plane cuts, the cut time (median of
``--repeat`` runs, process CPU time and wall time), cut tetrahedra per second, and the fitted
exponent of time against the number of cut tetrahedra (1 means linear in what the cut touches);
writes ``bench_cut_scaling.json`` beside this file.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from _results import scaling, write

import cutfem
from cutfem.examples import plane_square


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 20, 30, 40],
                        help="cubes per edge (6 tetrahedra per cube)")
    parser.add_argument("--repeat", type=int, default=1)
    args = parser.parse_args(argv)
    print(f"machine: {platform.machine()}, python {platform.python_version()}")
    print(f"{'tets':>8s} {'cut tets':>9s} {'cpu s':>7s} {'wall s':>7s} {'cut tets/s':>10s}")
    rows = []
    surface = plane_square([0.5037, 0.5, 0.5], [1.0, 0.1, 0.05], 2.0)
    for n in args.sizes:
        emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (n, n, n), "6tet"))
        cpu, wall = [], []
        for _ in range(args.repeat):
            c0, w0 = time.process_time(), time.perf_counter()
            cut = emb.cut(surface)
            cpu.append(time.process_time() - c0)
            wall.append(time.perf_counter() - w0)
        row = {"tets": int(emb.n_elements), "cut_tets": len(cut.cut_tetrahedra()),
               "cpu_s": float(np.median(cpu)), "wall_s": float(np.median(wall))}
        row["cut_tets_per_s"] = row["cut_tets"] / row["wall_s"]
        rows.append(row)
        print(f"{row['tets']:8d} {row['cut_tets']:9d} {row['cpu_s']:7.2f} {row['wall_s']:7.2f} "
              f"{row['cut_tets_per_s']:10.0f}")
    fit = scaling(rows, "cut_tets", "wall_s", "plane cut: wall s against cut tetrahedra")
    if fit["exponent"] is not None:
        print(f"fitted exponent of time against cut tetrahedra: {fit['exponent']:.2f}")
    big = max(rows, key=lambda r: r["tets"])
    targets = [{"what": f"a plane through {big['tets']} elements ({big['cut_tets']} cut)",
                "target": "< 5 s (for 400k elements)", "measured": f"{big['wall_s']:.2f} s wall",
                "met": big["tets"] >= 380_000 and big["wall_s"] < 5.0},
               {"what": "time against cut tetrahedra", "target": "exponent close to 1",
                "measured": "n/a" if fit["exponent"] is None else f"{fit['exponent']:.2f}",
                "met": fit["exponent"] is not None and abs(fit["exponent"] - 1) < 0.2}]
    write(__file__, title="Cutting throughput: one plane through box meshes", rows=rows,
          targets=targets, scalings=[fit],
          columns=[("tets", "elements"), ("cut_tets", "cut elements"), ("cpu_s", "CPU s"),
                   ("wall_s", "wall s"), ("cut_tets_per_s", "cut elements / s")])
    return rows


if __name__ == "__main__":
    main()
