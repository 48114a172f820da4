"""Blade steps (cutfem.cutting.blade): cost against mesh size and against the work a step does.

A straight blade moves through a box of 6-tetrahedron cubes at constant velocity; each step cuts
the strip it swept (its size follows the element size ``h``: 4.4 h deep, 1.1 h long, so a step
touches about the same tetrahedra on every mesh). Three ways a step is placed:

* ``rest``: the body at rest (the cut in rest coordinates, spatial index of the elements);
* ``deformed``: against node positions of a smooth displacement field (the cut maps the strip
  into every touched copy exactly; the same positions every step, so nothing is convected);
* ``moving``: the positions change every step (a rigid drift), so each strip starts from the
  previous front convected with the material, with its stitch (``BladeTrack``).

A moving body is also solved between its cuts: the ``solve s`` column times one linear elastic
solve (assembly and AMG-preconditioned solve of the cut mesh under gravity, clamped at z = 0) on
the meshes of ``--solve-sizes``. That is the finite-element part of a time step, O(n) by nature
(every element is assembled, every DOF solved for); the step columns are the cut alone.

Printed per mesh size and mode: the median step time (wall clock, and the CPU time of this
process, which other work on a shared machine disturbs far less; the fits use it), the
tetrahedra a step re-cut, and the CPU time per re-cut tetrahedron; then, on the middle mesh,
steps of growing depth (2 to 16 h) against the tetrahedra they touch. Exponents: step time
against mesh size (0 means independent of it) and against tetrahedra touched (1 means
proportional). Writes ``bench_blade_sweep.json``. Wall-clock
figures on a shared machine are noisy; the exponents are what to compare.

With ``--before-sizes`` the step of each mode on those meshes is also measured side by side in
fresh processes against the baseline tree (``_sidebyside.py``; ``CUTFEM_BASELINE`` picks the
tree): the ``before`` columns. A step leaves the new mesh's simulation mesh, node arrays and
origins to be assembled when first asked for (an O(n) pass, not part of a cut); the ``assemble
ms`` column times that first use (``mesh``, ``copy_nodes``, ``node_origin``) after the last step.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
from _results import fit_exponent, scaling, write
from _sidebyside import emit, merge, side_by_side, worker_argv

import cutfem
from cutfem.cutting.blade import Blade, BladeTrack
from cutfem.fem import LinearElastic, Problem


def make_blade(h: float, depth: float = 4.4, y: float = 0.5031) -> Blade:
    """A segment along z, ``depth`` h long, moving along x by 1.1 h per unit time."""
    d = depth * h
    edge = [[0.05, y, 0.5 - d / 2], [0.05, y, 0.5 + d / 2]]
    return Blade(edge=edge, velocity=[1.1 * h, 0.0, 0.0])


def smooth_positions(X: np.ndarray, amp: float) -> np.ndarray:
    """Rest positions plus a small smooth displacement (no element inverts)."""
    u = amp * np.column_stack([np.sin(2 * X[:, 1]), np.sin(2 * X[:, 2]), np.sin(2 * X[:, 0])])
    return X + u


def run_steps(emb, blade: Blade, mode: str, steps: int, h: float):
    """Median step time (s), mean tetrahedra re-cut per step, the first step's time."""
    track = BladeTrack(blade)
    X = emb.mesh.p.T
    times, cpu, changed = [], [], []
    for k in range(steps + 1):
        if mode == "rest":
            x = None
        elif mode == "deformed":
            x = smooth_positions(emb.mesh.p.T, 0.01 * h)
        else:
            x = smooth_positions(emb.mesh.p.T, 0.01 * h) + [1e-3 * h * k, 0.0, 0.0]
        t0, c0 = time.perf_counter(), time.process_time()
        emb, rec = track.step(emb, float(k), float(k + 1), positions=x)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        changed.append(rec.changed)
    del X
    return (float(np.median(times[1:])), float(np.mean(changed[1:])), times[0], emb,
            float(np.median(cpu[1:])))


def first_use_ms(emb) -> float:
    """Time of the first use of a stepped mesh's simulation mesh, nodes and node origins."""
    t0 = time.perf_counter()
    _ = emb.mesh, emb.copy_nodes, emb.node_origin
    return 1e3 * (time.perf_counter() - t0)


def worker(n: int, mode: str, steps: int) -> None:
    """One mode's steps on an n^3-cube box, in this process."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (n, n, n), "6tet"))
    med, changed, first, cut, cpu = run_steps(emb, make_blade(1.0 / n), mode, steps, 1.0 / n)
    emit({"tets": 6 * n ** 3, "mode": mode, "median_step_ms": 1e3 * med,
          "median_step_cpu_ms": 1e3 * cpu, "changed_per_step": changed,
          "first_step_ms": 1e3 * first, "assemble_ms": first_use_ms(cut)})


def side_by_side_rows(sizes, modes, steps: int, runs: int) -> list[dict]:
    """Each mode on each mesh against the baseline tree and this one, in fresh processes."""
    rows = []
    print(f"{'tets':>8s} {'mode':>9s} {'before ms':>10s} {'median ms':>10s} {'speed-up':>8s} "
          f"{'assemble ms':>12s} {'MB before':>9s} {'MB':>6s}")
    for n in sizes:
        for mode in modes:
            before, after = side_by_side(__file__, [str(n), mode, str(steps)], repeat=runs,
                                         key="median_step_ms")
            row = merge(before, after, keys=("median_step_ms", "median_step_cpu_ms"))
            rows.append(row)
            print(f"{row['tets']:8d} {mode:>9s} {row.get('before_median_step_ms', np.nan):10.1f} "
                  f"{row['median_step_ms']:10.1f} "
                  f"{row.get('speedup_median_step_ms') or np.nan:8.2f} "
                  f"{row['assemble_ms']:12.1f} {row.get('before_peak_mb', np.nan):9.0f} "
                  f"{row['peak_mb']:6.0f}", flush=True)
    return rows


def solve_seconds(emb) -> float:
    """One linear elastic solve on the cut mesh: a block clamped at z = 0 under gravity."""
    t0 = time.perf_counter()
    p = Problem(emb, LinearElastic.from_E_nu(1e4, 0.3, density=1.0))
    p.add_gravity((0, 0, -9.81))
    p.add_dirichlet("z-")
    u = np.asarray(p.solve(free_pieces="drop").u)
    if not np.all(np.isfinite(u)):
        raise RuntimeError("the solve gave a non-finite displacement")
    return time.perf_counter() - t0


def main(argv=None) -> list[dict]:
    work = worker_argv(argv)
    if work is not None:
        return worker(int(work[0]), work[1], int(work[2]))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[12, 26, 55],
                        help="cubes per edge (6 tetrahedra per cube): 10k, 105k, 1M")
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--modes", nargs="+", default=["rest", "deformed", "moving"])
    parser.add_argument("--depths", type=float, nargs="+", default=[2.0, 4.0, 8.0, 16.0])
    parser.add_argument("--solve-sizes", type=int, nargs="*", default=[12, 26],
                        help="meshes (cubes per edge) on which to time one FE solve")
    parser.add_argument("--before-sizes", type=int, nargs="*", default=[],
                        help="meshes on which to measure each mode against the baseline tree")
    parser.add_argument("--runs", type=int, default=1, help="interleaved processes (best)")
    args = parser.parse_args(argv)
    print(f"machine: {platform.machine()}, python {platform.python_version()}")
    before_rows = side_by_side_rows(args.before_sizes, args.modes, args.steps, args.runs)
    print(f"{'tets':>8s} {'mode':>9s} {'re-cut/step':>12s} {'median ms':>10s} "
          f"{'cpu ms':>8s} {'cpu/re-cut':>10s} {'first ms':>9s} {'solve s':>8s}")
    rows, meshes = [], {}
    for n in args.sizes:
        t0 = time.perf_counter()
        emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (n, n, n), "6tet"))
        build = time.perf_counter() - t0
        meshes[n] = emb
        for mode in args.modes:
            med, changed, first, cut, cpu = run_steps(emb, make_blade(1.0 / n), mode,
                                                      args.steps, 1.0 / n)
            row = {"tets": 6 * n ** 3, "mode": mode, "changed_per_step": changed,
                   "median_step_ms": 1e3 * med, "median_step_cpu_ms": 1e3 * cpu,
                   "ms_per_changed": 1e3 * cpu / max(changed, 1),
                   "first_step_ms": 1e3 * first, "build_s": build}
            if mode == "moving" and n in args.solve_sizes:
                row["solve_s"] = solve_seconds(cut)
            del cut
            rows.append(row)
            print(f"{row['tets']:8d} {mode:>9s} {changed:12.1f} {1e3 * med:10.1f} "
                  f"{1e3 * cpu:8.1f} {row['ms_per_changed']:10.2f} {1e3 * first:9.1f} "
                  f"{row.get('solve_s', float('nan')):8.2f}", flush=True)
        if n != args.sizes[min(1, len(args.sizes) - 1)]:
            del meshes[n]
    fits = [scaling([r for r in rows if r["mode"] == m], "tets", "median_step_cpu_ms",
                    f"{m}: step CPU ms against mesh elements") for m in args.modes]
    solved = [r for r in rows if "solve_s" in r]
    solve_fit = scaling(solved, "tets", "solve_s", "moving body: FE solve s against mesh "
                        "elements (O(n) by nature)") if len(solved) > 1 else None
    n_mid = args.sizes[min(1, len(args.sizes) - 1)]
    emb = meshes[n_mid]
    print(f"\nsteps of growing depth on {6 * n_mid ** 3} elements (rest, deformed)")
    print(f"{'depth h':>8s} {'mode':>9s} {'re-cut/step':>12s} {'median ms':>10s} "
          f"{'cpu ms':>8s}")
    depth_rows = []
    for mode in ("rest", "deformed"):
        for depth in args.depths:
            med, changed, _, _, cpu = run_steps(emb, make_blade(1.0 / n_mid, depth), mode,
                                                args.steps, 1.0 / n_mid)
            depth_rows.append({"depth_h": depth, "mode": mode, "changed_per_step": changed,
                               "median_step_ms": 1e3 * med, "median_step_cpu_ms": 1e3 * cpu})
            print(f"{depth:8.1f} {mode:>9s} {changed:12.1f} {1e3 * med:10.1f} {1e3 * cpu:8.1f}",
                  flush=True)
    for mode in ("rest", "deformed"):
        sub = [r for r in depth_rows if r["mode"] == mode]
        fits.append({"x": "changed_per_step", "y": "median_step_cpu_ms",
                     "label": f"{mode}: step CPU ms against tetrahedra re-cut "
                              f"({6 * n_mid ** 3} elements)",
                     "exponent": fit_exponent([r["changed_per_step"] for r in sub],
                                              [r["median_step_cpu_ms"] for r in sub])})
    for f in fits + ([solve_fit] if solve_fit else []):
        e = "n/a" if f["exponent"] is None else f"{f['exponent']:.2f}"
        print(f"exponent {e}: {f['label']}")
    targets = [{"what": f"{f['label']}", "target": "~0" if "mesh" in f["label"] else "~1",
                "measured": "n/a" if f["exponent"] is None else f"{f['exponent']:.2f}",
                "met": f["exponent"] is not None and (
                    abs(f["exponent"]) < 0.15 if "mesh" in f["label"]
                    else abs(f["exponent"] - 1) < 0.25)} for f in fits]
    write(__file__, title="Blade steps: cost against mesh size and tetrahedra touched",
          rows=rows, targets=targets, scalings=fits + ([solve_fit] if solve_fit else []),
          extra={"depth_rows": depth_rows, "side_by_side_rows": before_rows},
          columns=[("tets", "elements"), ("mode", "placement"),
                   ("changed_per_step", "tetrahedra re-cut / step"),
                   ("median_step_ms", "median step ms (wall)"),
                   ("median_step_cpu_ms", "median step CPU ms"),
                   ("ms_per_changed", "CPU ms per re-cut"),
                   ("first_step_ms", "first step ms (builds indexes)"),
                   ("solve_s", "moving: one FE solve s"),
                   ("build_s", "mesh build s")])
    return rows


if __name__ == "__main__":
    main()
