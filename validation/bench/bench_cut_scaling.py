"""Cutting throughput: one plane through box meshes of growing size, and the first cut of a
1M-element box.

Prints, per size, the number of tetrahedra, the number the plane cuts, the cut time (process
CPU time and wall time) before (the baseline tree, see ``_sidebyside.py``) and now, the
speed-up, the peak memory of each, cut tetrahedra per second and the fitted exponent of time
against the number of cut tetrahedra (1 means linear in what the cut touches); then, with
``--first-cut N``, the whole first cut of an ``N^3``-cube box: ``box_mesh``,
``EmbeddedMesh(mesh)`` and one tilted plane, each timed. Writes ``bench_cut_scaling.json``.

    python validation/bench/bench_cut_scaling.py                      # 6k to 384k elements
    python validation/bench/bench_cut_scaling.py --sizes 10 40 55 --first-cut 55   # with 1M
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from _results import scaling, write
from _sidebyside import emit, merge, reset_kernel_stats, side_by_side, worker_argv

import cutfem
from cutfem.examples import plane_square

SURFACE = ([0.5037, 0.5, 0.5], [1.0, 0.1, 0.05], 2.0)


def warm_up() -> None:
    """One small cut: imports and compilation are not part of the timed cut."""
    cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet")).cut(
        plane_square(*SURFACE))
    reset_kernel_stats()


def plane_cut(n: int) -> None:
    warm_up()
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (n, n, n), "6tet"))
    surface = plane_square(*SURFACE)
    c0, w0 = time.process_time(), time.perf_counter()
    cut = emb.cut(surface)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    emit({"tets": int(emb.n_elements), "cut_tets": len(cut.cut_tetrahedra()), "cpu_s": cpu,
          "wall_s": wall})


def first_cut(n: int) -> None:
    warm_up()
    marks = [(time.perf_counter(), time.process_time())]
    mesh = cutfem.box_mesh((1, 1, 1), (n, n, n), "6tet")
    marks.append((time.perf_counter(), time.process_time()))
    emb = cutfem.EmbeddedMesh(mesh)
    marks.append((time.perf_counter(), time.process_time()))
    cut = emb.cut(plane_square(*SURFACE))
    marks.append((time.perf_counter(), time.process_time()))
    (w0, c0), (w1, c1), (w2, c2), (w3, c3) = marks
    emit({"tets": int(emb.n_elements), "cut_tets": len(cut.cut_tetrahedra()),
          "box_mesh_s": w1 - w0, "embed_s": w2 - w1, "cut_s": w3 - w2, "wall_s": w3 - w0,
          "box_mesh_cpu_s": c1 - c0, "embed_cpu_s": c2 - c1, "cut_cpu_s": c3 - c2,
          "cpu_s": c3 - c0})


def main(argv=None) -> list[dict]:
    work = worker_argv(argv)
    if work is not None:
        return (first_cut if work[0] == "first" else plane_cut)(int(work[1]))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 20, 30, 40],
                        help="cubes per edge (6 tetrahedra per cube)")
    parser.add_argument("--first-cut", type=int, default=0,
                        help="cubes per edge of the first-cut case (55: 1M elements; 0: none)")
    parser.add_argument("--runs", type=int, default=1,
                        help="interleaved processes per case, before and now (the best of each)")
    parser.add_argument("--no-before", action="store_true", help="skip the baseline column")
    args = parser.parse_args(argv)
    print(f"machine: {platform.machine()}, python {platform.python_version()}")
    print(f"{'tets':>8s} {'cut tets':>9s} {'before s':>9s} {'wall s':>7s} {'speed-up':>8s} "
          f"{'CPU bef.':>8s} {'CPU s':>6s} {'MB before':>9s} {'MB':>6s} {'exact %':>8s}")
    rows = []
    for n in args.sizes:
        before, after = side_by_side(__file__, ["plane", str(n)], repeat=args.runs,
                                     before=not args.no_before)
        row = merge(before, after, keys=("wall_s", "cpu_s"))
        row["cut_tets_per_s"] = row["cut_tets"] / row["wall_s"]
        row["exact_percent"] = 100 * row.get("exact_fraction", 0.0)
        rows.append(row)
        print(f"{row['tets']:8d} {row['cut_tets']:9d} {row.get('before_wall_s', np.nan):9.2f} "
              f"{row['wall_s']:7.2f} {row.get('speedup_wall_s') or np.nan:8.2f} "
              f"{row.get('before_cpu_s', np.nan):8.2f} {row['cpu_s']:6.2f} "
              f"{row.get('before_peak_mb', np.nan):9.0f} {row['peak_mb']:6.0f} "
              f"{row['exact_percent']:8.4f}", flush=True)
    fit = scaling(rows, "cut_tets", "wall_s", "plane cut: wall s against cut tetrahedra")
    if fit["exponent"] is not None:
        print(f"fitted exponent of time against cut tetrahedra: {fit['exponent']:.2f}")
    big = max(rows, key=lambda r: r["tets"])
    targets = [{"what": f"a plane through {big['tets']} elements ({big['cut_tets']} cut)",
                "target": "<= 2 s at 1M elements",
                "measured": f"{big['wall_s']:.2f} s wall, {big['cpu_s']:.2f} s CPU",
                "met": big["tets"] >= 950_000 and big["wall_s"] <= 2.0},
               {"what": "time against cut tetrahedra", "target": "exponent close to 1",
                "measured": "n/a" if fit["exponent"] is None else f"{fit['exponent']:.2f}",
                "met": fit["exponent"] is not None and abs(fit["exponent"] - 1) < 0.2}]
    extra = {}
    if args.first_cut:
        before, after = side_by_side(__file__, ["first", str(args.first_cut)],
                                     repeat=args.runs, before=not args.no_before)
        keys = ("wall_s", "box_mesh_s", "embed_s", "cut_s")
        first = merge(before, after, keys=keys + tuple(
            k for k in ("cpu_s", "box_mesh_cpu_s", "embed_cpu_s", "cut_cpu_s")
            if before is None or k in before))
        extra["first_cut"] = first
        print(f"first cut of {first['tets']} elements (wall s, CPU s): box_mesh "
              f"{first['box_mesh_s']:.2f} / {first['box_mesh_cpu_s']:.2f}, EmbeddedMesh "
              f"{first['embed_s']:.2f} / {first['embed_cpu_s']:.2f}, plane {first['cut_s']:.2f} "
              f"/ {first['cut_cpu_s']:.2f}, total {first['wall_s']:.2f} / {first['cpu_s']:.2f} "
              f"(before: wall {first.get('before_wall_s', np.nan):.2f} = box_mesh "
              f"{first.get('before_box_mesh_s', np.nan):.2f} + EmbeddedMesh "
              f"{first.get('before_embed_s', np.nan):.2f} + plane "
              f"{first.get('before_cut_s', np.nan):.2f}, CPU "
              f"{first.get('before_cpu_s', np.nan):.2f}); peak {first['peak_mb']:.0f} MB "
              f"(before {first.get('before_peak_mb', np.nan):.0f})")
        targets.append({"what": f"first cut of a {first['tets']}-element box (box_mesh, "
                                "EmbeddedMesh, one tilted plane)", "target": "<= 3 s in all",
                        "measured": f"{first['wall_s']:.2f} s wall, {first['cpu_s']:.2f} s CPU",
                        "met": first["tets"] >= 950_000 and first["wall_s"] <= 3.0})
    write(__file__, title="Cutting throughput: one plane through box meshes", rows=rows,
          targets=targets, scalings=[fit], extra=extra,
          columns=[("tets", "elements"), ("cut_tets", "cut elements"),
                   ("before_wall_s", "before: wall s (9e05139)"), ("wall_s", "wall s"),
                   ("speedup_wall_s", "speed-up (wall)"), ("cpu_s", "CPU s"),
                   ("before_peak_mb", "before: peak MB"), ("peak_mb", "peak MB"),
                   ("cut_tets_per_s", "cut elements / s"),
                   ("exact_percent", "% signs decided exactly")])
    return rows


if __name__ == "__main__":
    main()
