"""AMG-preconditioned CG on the Neo-Hookean cantilever tangent: iterations and cost per iteration.

For each size, the tangent is taken at a deformed state (the linear-elastic solution of the
cantilever [0,10]x[0,1]^2, clamped at x-, shear load at x+) and solved with CG + smoothed
aggregation (rtol 1e-8, as in Newton). Printed and written to ``bench_amg.json``:

- CG iterations with a fresh hierarchy (they should stay bounded under refinement);
- the time of one product with the tangent (``A @ x`` in CSR, the format CG uses; BSR with
  3x3 blocks beside it), of one V-cycle ``M(r)`` and of one preconditioned CG iteration (a
  whole CG solve divided by its iterations), and the ratio of the latter to the matvec
  (target: at most 10). These are process CPU times (the machine is shared, so wall time
  includes waiting), the least over interleaved rounds; the CG solve's wall time is beside;
- the setup time, levels and operator complexity.

    python validation/bench/bench_amg.py                         # ~10k, ~40k, ~100k DOFs
    python validation/bench/bench_amg.py --sizes 65x7x7 200x20x20 320x32x32   # up to ~1M
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import cutfem  # noqa: E402
from cutfem.fem import LinearElastic, NeoHookean, Problem  # noqa: E402
from cutfem.fem.linsolve import AMGPreconditioner, pcg, solve_linear  # noqa: E402

E, NU, LOAD = 1000.0, 0.3, 0.05
DEFAULT_SIZES = ["65x7x7", "100x10x10", "140x14x14"]


def timed(f, n: int, clock) -> float:
    """Time of ``n`` calls of ``f`` on ``clock``, per call."""
    t0 = clock()
    for _ in range(n):
        f()
    return (clock() - t0) / n


def tangent(cells):
    """Free-DOF Neo-Hookean tangent at the linear-elastic solution, right-hand side, modes."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((10.0, 1.0, 1.0), cells))
    lin = Problem(emb, LinearElastic.from_E_nu(E, NU))
    lin.add_dirichlet("x-")
    lin.add_traction("x+", (0.0, -LOAD, 0.0))
    u = lin.solve(solver="amg").u
    nh = Problem(emb, NeoHookean.from_E_nu(E, NU))
    nh.add_dirichlet("x-")
    nh.add_traction("x+", (0.0, -LOAD, 0.0))
    fixed, _ = nh.constraints()
    free = np.setdiff1d(np.arange(nh.n_dofs), fixed)
    _, g, K = nh.evaluate(1.05 * u, 1.0)        # a little off equilibrium: a non-zero residual
    return K[free][:, free], -g[free], nh.null_space(free)


def run(cells, rounds_n: int) -> dict:
    A, b, B = tangent(cells)
    n = A.shape[0]
    P = AMGPreconditioner(A, B, blocks=True)
    Acg, Absr = P.A, A.tobsr(blocksize=(3, 3))
    x = np.random.default_rng(0).standard_normal(n)
    xs, its, ok = pcg(Acg, b, P, rtol=1e-8, maxiter=1000)
    assert ok
    res = float(np.linalg.norm(b - A @ xs) / np.linalg.norm(b))
    # rounds of (matvecs, V-cycles, one CG solve), interleaved, on the process CPU clock (the
    # machine is shared: wall time includes waiting for the other jobs); the least over rounds
    # (sharing the machine only ever adds time)
    nmv = max(5, its)
    rounds = {k: [] for k in ("matvec_s", "matvec_bsr_s", "vcycle_s", "cg_s", "wall_cg_s")}
    for _ in range(rounds_n):
        rounds["matvec_s"].append(timed(lambda: Acg @ x, nmv, time.process_time))
        rounds["matvec_bsr_s"].append(timed(lambda: Absr @ x, nmv, time.process_time))
        rounds["vcycle_s"].append(timed(lambda: P(x), its, time.process_time))
        t0, w0 = time.process_time(), time.perf_counter()
        pcg(Acg, b, P, rtol=1e-8, maxiter=1000)
        rounds["cg_s"].append(time.process_time() - t0)
        rounds["wall_cg_s"].append(time.perf_counter() - w0)
    out = {k: float(np.min(v)) for k, v in rounds.items()}
    ratio = out["cg_s"] / its / out["matvec_s"]
    # the library path (setup + CG), to check it agrees
    _, info = solve_linear(A, b, "amg", near_null=B, rtol=1e-8)
    cg_iter = out["cg_s"] / its
    return {"cells": "x".join(map(str, cells)), "dofs": int(n), "nnz": int(A.nnz),
            "levels": len(P.ml.levels), "complexity": P.operator_complexity(),
            "setup_s": P.setup_time, "cg_its": int(its), "cg_s": out["cg_s"],
            "cg_wall_s": out["wall_cg_s"],
            "residual": res, "solve_linear_its": int(info.iterations),
            "matvec_ms": 1e3 * out["matvec_s"], "matvec_bsr_ms": 1e3 * out["matvec_bsr_s"],
            "vcycle_ms": 1e3 * out["vcycle_s"], "cg_iteration_ms": 1e3 * cg_iter,
            "vcycle_matvecs": out["vcycle_s"] / out["matvec_s"],
            "iteration_matvecs": ratio}


def main(argv=None) -> list[dict]:
    from _results import scaling, write

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=DEFAULT_SIZES, help="NXxNYxNZ cube counts")
    ap.add_argument("--rounds", type=int, default=5, help="timing rounds (the least is kept)")
    args = ap.parse_args(argv)
    cols = [("cells", "cells"), ("dofs", "DOFs"), ("levels", "levels"),
            ("complexity", "op. complexity"), ("setup_s", "setup s"), ("cg_its", "CG its"),
            ("matvec_ms", "A@x ms"), ("matvec_bsr_ms", "A@x ms (BSR)"),
            ("vcycle_ms", "V-cycle ms"), ("cg_iteration_ms", "CG iteration ms"),
            ("cg_s", "CG CPU s"), ("cg_wall_s", "CG wall s"),
            ("vcycle_matvecs", "V-cycle / A@x"), ("iteration_matvecs", "CG iteration / A@x")]
    print("P1 Neo-Hookean cantilever tangent, CG + smoothed aggregation, rtol 1e-8")
    print(" ".join(f"{lab:>14}" for _, lab in cols))
    rows = []
    for s in args.sizes:
        r = run(tuple(int(v) for v in s.split("x")), args.rounds)
        rows.append(r)
        print(" ".join(f"{r[k]:>14.3g}" if isinstance(r[k], float) else f"{r[k]:>14}"
                       for k, _ in cols), flush=True)
    its = [r["cg_its"] for r in rows]
    worst = max(r["iteration_matvecs"] for r in rows)
    its_exp = scaling(rows, "dofs", "cg_its", "CG iterations")["exponent"]
    targets = [
        {"what": "one preconditioned CG iteration, in tangent matvecs (every size)",
         "target": "<= 10 matvecs",
         "measured": ", ".join(f"{r['iteration_matvecs']:.1f}" for r in rows),
         "met": bool(worst <= 10)},
        {"what": "CG iterations bounded under refinement",
         "target": "exponent against DOFs <= 0.15",
         "measured": f"{its} (exponent {its_exp:.2f})" if its_exp is not None else str(its),
         "met": bool(its_exp is None or its_exp <= 0.15)},
    ]
    for t in targets:
        print(f"{t['what']}: {t['measured']} (target {t['target']}, "
              f"{'met' if t['met'] else 'NOT met'})")
    write(__file__, title="AMG-CG on the Neo-Hookean tangent: iterations and cost per iteration",
          columns=cols, rows=rows, targets=targets,
          scalings=[scaling(rows, "dofs", "cg_its", "CG iterations"),
                    scaling(rows, "dofs", "cg_s", "CG solve time")])
    return rows


if __name__ == "__main__":
    main()
