"""Benchmark of the static solver on the cantilever [0,10]x[0,1]^2 (clamped x-, shear at x+).

Prints, per size: DOFs, assembly time (one Newton iteration's tangent + residual, Neo-Hookean),
AMG setup time, CG time and iterations (linear elasticity, rtol 1e-8), and the direct solver's
time where feasible (SuperLU, MMD_AT_PLUS_A; skipped above --direct-limit DOFs); writes
``bench_solver.json``.

    python validation/bench/bench_solver.py                      # three default sizes, P1
    python validation/bench/bench_solver.py --order 2 --sizes 10x1x1,20x2x2,40x4x4
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _results import scaling, write

import cutfem
from cutfem.fem import LinearElastic, NeoHookean, Problem, solve_linear


def run(cells, order, direct_limit):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((10.0, 1.0, 1.0), cells))
    lin = Problem(emb, LinearElastic.from_E_nu(1000.0, 0.3), order=order)
    lin.add_dirichlet("x-")
    lin.add_traction("x+", (0.0, -1.0, 0.0))
    fixed, _ = lin.constraints()
    free = np.setdiff1d(np.arange(lin.n_dofs), fixed)
    # assembly: one Newton iteration of Neo-Hookean (pattern built beforehand, as in Newton)
    nh = Problem(emb, NeoHookean.from_E_nu(1000.0, 0.3), order=order)
    nh.add_traction("x+", (0.0, -1.0, 0.0))
    u = 1e-3 * np.random.default_rng(0).standard_normal(nh.n_dofs)
    t0 = time.perf_counter()
    _ = nh.disc.pattern
    t_pattern = time.perf_counter() - t0
    t0 = time.perf_counter()
    nh.evaluate(u, 1.0)
    t_asm = time.perf_counter() - t0
    _, g, K = lin.evaluate(np.zeros(lin.n_dofs))
    Kff, b = K[free][:, free], -g[free]
    x, info = solve_linear(Kff, b, "amg", near_null=lin.null_space(free), rtol=1e-8)
    t_direct = None
    if len(free) <= direct_limit:
        t0 = time.perf_counter()
        xd, _ = solve_linear(Kff, b, "direct")
        t_direct = time.perf_counter() - t0
        assert np.abs(xd - x).max() <= 1e-5 * np.abs(xd).max()
    return dict(cells="x".join(map(str, cells)), elements=emb.mesh.t.shape[1], dofs=len(free),
                pattern=t_pattern, assembly=t_asm, amg_setup=info.setup_time,
                solve=info.solve_time, its=info.iterations, residual=info.residual,
                direct=t_direct)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="40x4x4,80x8x8,160x16x16",
                    help="comma-separated NXxNYxNZ cube counts")
    ap.add_argument("--order", type=int, default=1)
    ap.add_argument("--direct-limit", type=int, default=160_000,
                    help="largest DOF count for the direct solver")
    args = ap.parse_args(argv)
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    hdr = (f"{'cells':>12} {'elements':>9} {'DOFs':>8} {'pattern':>8} {'assembly':>9} "
           f"{'AMG setup':>9} {'CG solve':>9} {'CG its':>6} {'residual':>9} {'direct':>8}")
    print(f"P{args.order}, cantilever 10x1x1, times in seconds")
    print(hdr)
    rows = []
    for cells in sizes:
        r = run(cells, args.order, args.direct_limit)
        r["amg_total"] = r["amg_setup"] + r["solve"]
        rows.append(r)
        d = "-" if r["direct"] is None else f"{r['direct']:.2f}"
        print(f"{r['cells']:>12} {r['elements']:>9} {r['dofs']:>8} {r['pattern']:>8.2f} "
              f"{r['assembly']:>9.2f} {r['amg_setup']:>9.2f} {r['solve']:>9.2f} "
              f"{r['its']:>6} {r['residual']:>9.1e} {d:>8}", flush=True)
    write(__file__, title=f"Linear cantilever (P{args.order}): AMG-CG against the direct solver",
          rows=rows, scalings=[scaling(rows, "dofs", "amg_total", "AMG setup + CG, s")],
          columns=[("cells", "cells"), ("elements", "elements"), ("dofs", "DOFs"),
                   ("assembly", "assembly s"), ("amg_setup", "AMG setup s"),
                   ("solve", "CG s"), ("its", "CG its"), ("direct", "direct s")])


if __name__ == "__main__":
    main()
