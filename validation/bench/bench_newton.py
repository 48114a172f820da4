"""One Newton iteration of a Neo-Hookean cantilever (P1): cutfem against plain scikit-fem.

For each size: DOFs, Newton iterations, time per iteration split into assembly, AMG setup and
CG solve, time per DOF, and peak memory. At the ``--peer`` size the same problem is also
solved "the plain way" in scikit-fem (BilinearForm/LinearForm with ``skfem.helpers``, default
quadrature, ``skfem.solve`` with its default direct solver), one Newton iteration, and the ratio
is printed. Writes ``bench_newton.json``.

    python validation/bench/bench_newton.py                     # ~13k, ~95k DOFs, peer at 95k
    python validation/bench/bench_newton.py --sizes 100x10x10 200x20x20 350x35x35   # up to ~1.3M
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import time
from pathlib import Path

import numpy as np
import skfem
from skfem.helpers import ddot, det, grad, inv, transpose

import cutfem
from cutfem.fem import NeoHookean, Problem

E, NU, LOAD = 1000.0, 0.3, 0.05


def ours(cells) -> dict:
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((10.0, 1.0, 1.0), cells))
    pb = Problem(emb, NeoHookean.from_E_nu(E, NU))
    pb.add_dirichlet("x-")
    pb.add_traction("x+", (0.0, -LOAD, 0.0))
    res = pb.solve(solver="amg")
    t = res.timings
    its = max(1, int(np.sum(res.iterations)) if np.ndim(res.iterations) else int(res.iterations))
    tt = t if isinstance(t, dict) else vars(t)
    per = {k: tt.get(k, 0.0) / its for k in ("assembly", "amg_setup", "solve")}
    return {"cells": "x".join(map(str, cells)), "dofs": int(pb.n_dofs), "newton_its": its,
            **{f"{k}_s": v for k, v in per.items()}, "iteration_s": sum(per.values()),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def plain_skfem(cells) -> dict:
    """One Newton iteration written the plain way (the scikit-fem examples' style)."""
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
    t0 = time.perf_counter()
    uw = basis.interpolate(u)
    K = tangent.assemble(basis, u=uw)
    r = residual.assemble(basis, u=uw) - load.assemble(fbasis)
    t1 = time.perf_counter()
    du = skfem.solve(*skfem.condense(K, -r, D=D))
    t2 = time.perf_counter()
    assert np.all(np.isfinite(du))
    return {"dofs": int(basis.N), "assembly_s": t1 - t0, "solve_s": t2 - t1,
            "iteration_s": t2 - t0}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["65x7x7", "140x14x14"])
    ap.add_argument("--peer", default="140x14x14", help="size solved also the plain way ('' off)")
    args = ap.parse_args(argv)
    print(f"machine: {platform.machine()}, python {platform.python_version()}, P1 Neo-Hookean")
    print(f"{'cells':>10} {'DOFs':>8} {'its':>4} {'asm s':>7} {'AMG s':>7} {'CG s':>7} "
          f"{'iter s':>7} {'us/DOF':>7} {'RSS MB':>7}")
    rows = []
    for s in args.sizes:
        r = ours(tuple(int(v) for v in s.split("x")))
        rows.append(r)
        print(f"{r['cells']:>10} {r['dofs']:>8} {r['newton_its']:>4} {r['assembly_s']:7.2f} "
              f"{r['amg_setup_s']:7.2f} {r['solve_s']:7.2f} {r['iteration_s']:7.2f} "
              f"{1e6 * r['iteration_s'] / r['dofs']:7.1f} {r['peak_rss_mb']:7.0f}", flush=True)
    if len(rows) > 1:
        k = np.polyfit(np.log([r["dofs"] for r in rows]),
                       np.log([r["iteration_s"] for r in rows]), 1)[0]
        print(f"fitted exponent of time per Newton iteration against DOFs: {k:.2f}")
    out = {"ours": rows}
    if args.peer:
        peer = plain_skfem(tuple(int(v) for v in args.peer.split("x")))
        mine = next(r for r in rows if r["cells"] == args.peer)
        out["plain_skfem"] = peer
        print(f"plain scikit-fem at {peer['dofs']} DOFs: assembly {peer['assembly_s']:.1f} s, "
              f"direct solve {peer['solve_s']:.1f} s, iteration {peer['iteration_s']:.1f} s; "
              f"ratio to cutfem {peer['iteration_s'] / mine['iteration_s']:.1f}x")
    Path(__file__).with_suffix(".json").write_text(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
