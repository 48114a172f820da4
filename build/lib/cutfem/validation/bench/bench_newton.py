"""One Newton iteration of a Neo-Hookean cantilever (P1): cutfem against plain scikit-fem.

The cantilever [0,10]x[0,1]^2 (``box_mesh``, six tetrahedra per cube) is clamped at x- and
loaded by a dead shear traction at x+; ``Problem.solve(solver="amg")`` runs Newton to rtol 1e-8.
Each size runs in its own process (so its peak RSS is its own). Per size: DOFs, Newton
iterations, CG iterations, AMG hierarchies built, the one-time CSR pattern, and per Newton
iteration (stage total / linear solves) assembly, AMG setup and CG, their sum, the time per DOF
and peak memory. At the ``--peer`` size the same problem is also solved "the plain way" in
scikit-fem (BilinearForm/LinearForm with ``skfem.helpers``, default quadrature,
``skfem.solve`` with its default direct solver), one Newton iteration, and the ratio is given.
Writes ``bench_newton.json`` (``validation/bench/_results.py`` format).

``--clock cpu`` measures process CPU time instead of wall time (the machine may be shared: wall
time then includes waiting for the other jobs; CPU time counts every thread, BLAS's included).
``--blas-threads 1`` sets ``OPENBLAS_NUM_THREADS`` of the measured processes (on a busy
machine OpenBLAS's spinning worker threads slow the AMG setup down several times).

    python validation/bench/bench_newton.py                     # ~13k, ~36k, ~95k; peer at 95k
    python validation/bench/bench_newton.py --sizes 65x7x7 140x14x14 200x20x20 320x32x32 \\
        --peer ''                                              # up to ~1.05M DOFs
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

E, NU, LOAD = 1000.0, 0.3, 0.05
DEFAULT_SIZES = ["65x7x7", "100x10x10", "140x14x14"]
TARGET_RATIO = 5.0


def _cells(text: str) -> tuple[int, int, int]:
    return tuple(int(v) for v in text.split("x"))


def _clock(kind: str):
    return time.process_time if kind == "cpu" else time.perf_counter


def ours(cells, reuse: bool = True) -> dict:
    """Solve the cantilever with cutfem; per-stage times per Newton iteration."""
    import pyamg  # noqa: F401  (imported up front: a one-time cost, not the first setup's)

    import cutfem
    from cutfem.fem import NeoHookean, Problem

    clock = time.perf_counter
    t0 = clock()
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((10.0, 1.0, 1.0), cells))
    pb = Problem(emb, NeoHookean.from_E_nu(E, NU))
    pb.add_dirichlet("x-")
    pb.add_traction("x+", (0.0, -LOAD, 0.0))
    t_problem = clock() - t0
    t0 = clock()
    _ = pb.disc.pattern                      # built once; reused by every assembly
    t_pattern = clock() - t0
    c0 = time.process_time()
    res = pb.solve(solver="amg", reuse_amg=reuse)
    cpu_solve = time.process_time() - c0
    assert res.converged
    t = res.timings
    its = int(res.iterations)
    per = {k: t[k] / its for k in ("assembly", "amg_setup", "solve", "line_search")}
    reused = [r for st in res.steps for r in st.amg_reused]
    tip = float(np.mean(pb.disc.node_displacements(res.u)[pb.disc.doflocs[:pb.disc.n_nodes, 0]
                                                          > 10.0 - 1e-9, 1]))
    row = {"cells": "x".join(map(str, cells)), "elements": int(pb.disc.n_elements),
           "dofs": int(pb.n_dofs), "newton_its": its,
           "cg_its": [int(v) for v in res.linear_iterations],
           "amg_builds": int(sum(not r for r in reused)),
           "problem_s": t_problem, "pattern_s": t_pattern,
           **{f"{k}_s": v for k, v in per.items()},
           "iteration_s": per["assembly"] + per["amg_setup"] + per["solve"],
           "solve_total_s": t["total"] - t["setup"], "solve_cpu_s": cpu_solve,
           "tip_uy": tip, "reuse_amg": reuse,
           "load_avg": os.getloadavg()[0],
           "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    row["us_per_dof"] = 1e6 * row["iteration_s"] / row["dofs"]
    return row


def plain_skfem(cells) -> dict:
    """One Newton iteration written the plain way (the scikit-fem examples' style)."""
    import skfem
    from skfem.helpers import ddot, det, grad, inv, transpose

    clock = time.perf_counter
    mesh = skfem.MeshTet.init_tensor(*(np.linspace(0, s, n + 1)
                                       for s, n in zip((10.0, 1.0, 1.0), cells, strict=True)))
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    lam, mu = E * NU / ((1 + NU) * (1 - 2 * NU)), E / (2 * (1 + NU))

    def F_of(w):
        g = grad(w["u"])
        return g + np.eye(3)[:, :, None, None]

    @skfem.BilinearForm
    def tangent(du, v, w):
        F = F_of(w)
        Fi = inv(F)
        FiT = transpose(Fi)
        J = det(F)
        G = grad(du)
        lnJ = np.log(J)
        A = (mu * G + (mu - lam * lnJ) * np.einsum("ij...,kj...,kl...->il...", FiT, G, FiT)
             + lam * np.einsum("ij...,ji...", Fi, G) * FiT)
        return ddot(A, grad(v))

    @skfem.LinearForm
    def residual(v, w):
        F = F_of(w)
        FiT = transpose(inv(F))
        P = mu * (F - FiT) + lam * np.log(det(F)) * FiT
        return ddot(P, grad(v))

    fbasis = skfem.FacetBasis(mesh, basis.elem, facets=mesh.facets_satisfying(
        lambda x: np.isclose(x[0], 10.0)))

    @skfem.LinearForm
    def load(v, w):
        return -LOAD * v[1]

    u = basis.zeros()
    D = basis.get_dofs(lambda x: np.isclose(x[0], 0.0)).all()
    t0 = clock()
    uw = basis.interpolate(u)
    K = tangent.assemble(basis, u=uw)
    r = residual.assemble(basis, u=uw) - load.assemble(fbasis)
    t1 = clock()
    du = skfem.solve(*skfem.condense(K, -r, D=D))
    t2 = clock()
    assert np.all(np.isfinite(du))
    return {"cells": "x".join(map(str, cells)), "dofs": int(basis.N), "assembly_s": t1 - t0,
            "solve_s": t2 - t1, "iteration_s": t2 - t0,
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def _child(kind: str, cells: str, clock: str, reuse: bool, blas: int | None) -> dict:
    """Run one measurement in a fresh interpreter; returns its JSON row."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", kind, cells,
           "--clock", clock] + ([] if reuse else ["--no-reuse"])
    env = dict(os.environ)
    if blas:
        env["OPENBLAS_NUM_THREADS"] = env["OMP_NUM_THREADS"] = str(blas)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=DEFAULT_SIZES, help="NXxNYxNZ cube counts")
    ap.add_argument("--peer", default="140x14x14",
                    help="size also solved the plain scikit-fem way ('' to skip)")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    ap.add_argument("--blas-threads", type=int, default=None,
                    help="OPENBLAS_NUM_THREADS of the measured processes (default: unchanged)")
    ap.add_argument("--no-reuse", action="store_true",
                    help="build a fresh AMG hierarchy for every linear solve")
    ap.add_argument("--child", nargs=2, metavar=("KIND", "CELLS"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        if args.clock == "cpu":               # every stage timer of the library reads this
            time.perf_counter = time.process_time
        kind, cells = args.child
        row = ours(_cells(cells), not args.no_reuse) if kind == "ours" else plain_skfem(
            _cells(cells))
        row["clock"] = args.clock
        print(json.dumps(row))
        return row

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _results import scaling, write

    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python "
          f"{platform.python_version()}; P1 Neo-Hookean cantilever, {args.clock} clock, "
          f"AMG hierarchy {'rebuilt every solve' if args.no_reuse else 'reused'}, BLAS threads "
          f"{args.blas_threads or 'default'}, load average {os.getloadavg()[0]:.1f}")
    hdr = (f"{'cells':>10} {'DOFs':>8} {'its':>3} {'CG its':>14} {'AMG':>3} {'pattern':>7} "
           f"{'asm s':>6} {'AMG s':>6} {'CG s':>6} {'iter s':>6} {'us/DOF':>6} {'RSS MB':>7}")
    print(hdr)
    rows = []
    for s in args.sizes:
        r = _child("ours", s, args.clock, not args.no_reuse, args.blas_threads)
        rows.append(r)
        print(f"{r['cells']:>10} {r['dofs']:>8} {r['newton_its']:>3} "
              f"{','.join(map(str, r['cg_its'])):>14} {r['amg_builds']:>3} "
              f"{r['pattern_s']:7.2f} {r['assembly_s']:6.2f} {r['amg_setup_s']:6.2f} "
              f"{r['solve_s']:6.2f} {r['iteration_s']:6.2f} {r['us_per_dof']:6.1f} "
              f"{r['peak_rss_mb']:7.0f}", flush=True)
    sc = scaling(rows, "dofs", "iteration_s", "Newton iteration, P1 Neo-Hookean")
    if sc["exponent"] is not None:
        print(f"fitted exponent of time per Newton iteration against DOFs: {sc['exponent']:.2f}")
    extra = {}
    targets = []
    if sc["exponent"] is not None:
        targets.append({"what": "exponent of time per Newton iteration against DOFs "
                                f"({rows[0]['dofs']}..{rows[-1]['dofs']})",
                        "target": "close to 1 (<= 1.15)", "measured": f"{sc['exponent']:.2f}",
                        "met": bool(sc["exponent"] <= 1.15)})
        upd = [r["us_per_dof"] for r in rows]
        targets.append({"what": "time per DOF flat (largest / smallest us per DOF)",
                        "target": "<= 1.5", "measured": f"{max(upd) / min(upd):.2f}",
                        "met": bool(max(upd) / min(upd) <= 1.5)})
    big = max(rows, key=lambda r: r["dofs"])
    if big["dofs"] >= 1_000_000:
        targets.append({"what": f"{big['dofs']} DOF Newton solve fits in memory",
                        "target": "peak RSS < 24 GiB", "measured":
                            f"{big['peak_rss_mb'] / 1024:.1f} GiB",
                        "met": bool(big["peak_rss_mb"] < 24 * 1024)})
    if args.peer:
        peer = _child("plain", args.peer, args.clock, True, None)     # the peer keeps BLAS threads
        mine = next((r for r in rows if r["cells"] == args.peer), None)
        if mine is None:
            mine = _child("ours", args.peer, args.clock, not args.no_reuse, args.blas_threads)
        ratio = peer["iteration_s"] / mine["iteration_s"]
        peer["ratio"] = ratio
        extra["plain_skfem"] = peer
        print(f"plain scikit-fem at {peer['dofs']} DOFs: assembly {peer['assembly_s']:.1f} s, "
              f"direct solve {peer['solve_s']:.1f} s, iteration {peer['iteration_s']:.1f} s, "
              f"RSS {peer['peak_rss_mb']:.0f} MB; {ratio:.1f}x the time of cutfem's")
        for r in rows:
            r["ratio_to_plain"] = (peer["iteration_s"] / r["iteration_s"]
                                   if r["cells"] == args.peer else None)
        targets.append({"what": f"speed-up over plain scikit-fem at {peer['dofs']} DOFs",
                        "target": f">= {TARGET_RATIO:g}x", "measured": f"{ratio:.1f}x",
                        "met": bool(ratio >= TARGET_RATIO)})
    for t in targets:
        print(f"target: {t['what']}: {t['measured']} ({t['target']}: "
              f"{'met' if t['met'] else 'NOT met'})")
    cols = [("cells", "cells"), ("elements", "tetrahedra"), ("dofs", "DOFs"),
            ("newton_its", "Newton its"), ("cg_its", "CG its"), ("amg_builds", "AMG builds"),
            ("pattern_s", "pattern s (once)"), ("assembly_s", "assembly s/it"),
            ("amg_setup_s", "AMG setup s/it"), ("solve_s", "CG s/it"),
            ("iteration_s", "iteration s"), ("us_per_dof", "us/DOF"),
            ("peak_rss_mb", "peak RSS MB"), ("ratio_to_plain", "plain scikit-fem / ours")]
    extra["clock"] = args.clock
    extra["blas_threads"] = args.blas_threads
    extra["reuse_amg"] = not args.no_reuse
    write(__file__, title="Newton iteration of a P1 Neo-Hookean cantilever: time per stage, "
                          "per DOF, memory, and plain scikit-fem",
          columns=cols, rows=rows, targets=targets, scalings=[sc], extra=extra)
    return {"ours": rows, **extra}


if __name__ == "__main__":
    main()
