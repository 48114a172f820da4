"""Carving: a fine closed surface embedded in a coarser BCC mesh (the paper's Fig. 10 setting).

For each size, a closed sphere of about ``tris`` triangles is carved into a BCC box mesh of about
``tets`` tetrahedra (two triangles per element, as in the issue's 100k-into-200k target). Prints
the triangles, elements, elements actually cut, convex pieces, copies, wall and CPU time (all
processes), time per piece, peak memory, and the fitted exponent of time against the number of
triangles; writes ``bench_carve.json``.

    python validation/bench/bench_carve.py                         # 2k and 10k triangles
    python validation/bench/bench_carve.py --sizes 100000:200000   # the issue's target size
    python validation/bench/bench_carve.py --sizes 250000:850000   # the paper's Fig. 10 size

The carve uses ``CUTFEM_WORKERS`` worker processes (default: every core) for large batches.
"""

from __future__ import annotations

import argparse
import platform
import resource
import time

import numpy as np
import pyvista as pv
from _results import scaling, write
from _sidebyside import emit, merge, reset_kernel_stats, side_by_side, states, worker_argv

import cutfem
from cutfem.cutting.parallel import default_workers


def sphere(n_tris: int):
    """A closed, outward sphere of about ``n_tris`` triangles, off-centre in the unit box."""
    res = max(4, int(round(np.sqrt(n_tris / 2))))
    s = pv.Sphere(radius=0.37, center=(0.5013, 0.4987, 0.5021), theta_resolution=res,
                  phi_resolution=res).triangulate().clean()
    return np.asarray(s.points, float), s.faces.reshape(-1, 4)[:, 1:].astype(np.int64)


def bcc(n_tets: int):
    """The smallest BCC box mesh of the unit cube with at least ``n_tets`` elements."""
    n = 2
    while True:
        mesh = cutfem.box_mesh((1, 1, 1), (n, n, n), "bcc")
        if mesh.t.shape[1] >= n_tets:
            return mesh
        n += 1


def cpu_all() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def kernel_threads() -> int:
    """Threads the compiled kernel refines a large batch on (1 in trees without them)."""
    try:
        from cutfem.cutting.parallel import kernel_threads as threads
    except ImportError:
        return 1
    return threads(10**9)


def run(n_tris: int, n_tets: int) -> None:
    """One carve in this process (a worker), after a small warm-up carve."""
    pts, tris = sphere(200)
    cutfem.EmbeddedMesh(bcc(400)).carve((pts, tris))
    reset_kernel_stats()
    pts, tris = sphere(n_tris)
    emb = cutfem.EmbeddedMesh(bcc(n_tets))
    c0, w0 = cpu_all(), time.perf_counter()
    out = emb.carve((pts, tris))
    wall, cpu = time.perf_counter() - w0, cpu_all() - c0
    # counted without making the pieces of flat states (which the carve never makes: their
    # objects would be counted in the peak memory)
    count = {t: getattr(st, "n_pieces", None) or len(st.pieces) for t, st in states(out).items()}
    cut = [t for t, n in count.items() if n > 1]
    pieces = sum(count[t] for t in cut)
    emit({"threads": kernel_threads(), "triangles": int(len(tris)), "tets": int(emb.n_elements),
          "cut_tets": len(cut),
          "pieces": int(pieces), "copies": int(out.n_elements), "wall_s": wall, "cpu_s": cpu,
          "ms_per_piece": 1e3 * wall / max(pieces, 1)})


def _judged(rows: list[dict], lo: int, hi: int, wall: float, mb: float) -> tuple[str, bool]:
    """``(measured, met)`` of the row with ``lo`` to ``hi`` triangles (the largest such)."""
    fit = [r for r in rows if lo <= r["triangles"] <= hi]
    if not fit:
        return "not run", False
    r = max(fit, key=lambda r: r["triangles"])
    threads = f", {r['threads']} kernel threads" if "threads" in r else ""
    return (f"{r['triangles']} triangles into {r['tets']} elements: {r['wall_s']:.0f} s wall, "
            f"{r['cpu_s']:.0f} s CPU{threads}, {r['peak_mb']:.0f} MB",
            r["wall_s"] <= wall and r["peak_mb"] <= mb)


def carve_targets(rows: list[dict]) -> list[dict]:
    """The issue's two carve targets, each judged on its own row."""
    out = []
    for what, target, (lo, hi), wall, mb in (
            ("carve 100k triangles into 200k+ BCC elements", "<= 60 s and <= 2 GiB",
             (95_000, 105_000), 60, 2048),
            ("carve at the Fig. 10 scale (250k triangles into 850k+ elements)",
             "<= 5 min and <= 5 GiB", (240_000, 10**9), 300, 5120)):
        measured, met = _judged(rows, lo, hi, wall, mb)
        out.append({"what": what, "target": target, "measured": measured, "met": met})
    return out


def main(argv=None) -> list[dict]:
    work = worker_argv(argv)
    if work is not None:
        return run(*(int(v) for v in work[0].split(":")))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="+", default=["2000:4000", "10000:20000"],
                        help="triangles:elements pairs")
    parser.add_argument("--no-before", action="store_true",
                        help="skip the baseline column (the Fig. 10 size takes the baseline "
                             "half an hour and 15 GiB)")
    args = parser.parse_args(argv)
    print(f"machine: {platform.machine()}, python {platform.python_version()}, "
          f"{default_workers()} worker processes")
    print(f"{'tris':>7s} {'tets':>7s} {'cut':>6s} {'pieces':>8s} {'copies':>7s} "
          f"{'before s':>8s} {'wall s':>8s} {'speed-up':>8s} {'cpu s':>8s} {'ms/piece':>8s} "
          f"{'MB before':>9s} {'MB':>7s} {'exact %':>8s}")
    rows = []
    for size in args.sizes:
        before, after = side_by_side(__file__, [size], before=not args.no_before)
        r = merge(before, after, keys=("wall_s", "cpu_s"))
        r["exact_percent"] = 100 * r.get("exact_fraction", 0.0)
        rows.append(r)
        print(f"{r['triangles']:7d} {r['tets']:7d} {r['cut_tets']:6d} {r['pieces']:8d} "
              f"{r['copies']:7d} {r.get('before_wall_s', np.nan):8.1f} {r['wall_s']:8.1f} "
              f"{r.get('speedup_wall_s') or np.nan:8.2f} {r['cpu_s']:8.1f} "
              f"{r['ms_per_piece']:8.2f} {r.get('before_peak_mb', np.nan):9.0f} "
              f"{r['peak_mb']:7.0f} {r['exact_percent']:8.4f}", flush=True)
    fit = scaling(rows, "triangles", "wall_s", "carve: wall s against triangles (2 per element)")
    if fit["exponent"] is not None:
        print(f"fitted exponent of time against triangles: {fit['exponent']:.2f}")
    targets = carve_targets(rows)
    write(__file__, title="Carving a fine closed surface into a BCC mesh", rows=rows,
          targets=targets, scalings=[fit],
          columns=[("triangles", "triangles"), ("tets", "elements"), ("cut_tets", "cut elements"),
                   ("pieces", "convex pieces"), ("copies", "copies"),
                   ("threads", "kernel threads"),
                   ("before_wall_s", "before: wall s (9e05139)"), ("wall_s", "wall s"),
                   ("speedup_wall_s", "speed-up (wall)"),
                   ("cpu_s", "CPU s (all processes)"), ("ms_per_piece", "ms / piece"),
                   ("before_peak_mb", "before: peak MB"), ("peak_mb", "peak MB"),
                   ("exact_percent", "% signs decided exactly")])
    return rows


if __name__ == "__main__":
    main()
