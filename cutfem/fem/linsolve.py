"""Linear solvers: AMG-preconditioned CG (GMRES/MINRES fallback) and a sparse direct solver.

The AMG is pyamg's smoothed aggregation with the six rigid-body modes as near-null space and
3x3 blocks (when the free DOFs are node-complete). Every solve checks the true residual
``|b - A x| / |b|``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import SolverError

SOLVERS = ("auto", "amg", "direct", "cg", "gmres", "minres")

#: ``solver="auto"`` uses the direct solver below this many unknowns, AMG-CG above.
AUTO_DIRECT_LIMIT = 10_000


@dataclass
class LinearSolveInfo:
    """Statistics of one linear solve."""

    method: str
    iterations: int = 0
    setup_time: float = 0.0
    solve_time: float = 0.0
    residual: float = 0.0
    fallback: str | None = None
    history: list = field(default_factory=list)


def _direct(A, b, nb):
    """SuperLU without pivoting first (the tangent is usually symmetric positive definite, and
    threshold pivoting wrecks the fill-reducing ordering: a cut P2 beam took 23 s instead of
    0.6 s), then with the default threshold pivoting if that fails (indefinite tangents)."""
    A = A.tocsc()
    x, res = None, np.inf
    for opts in ({"diag_pivot_thresh": 0.0, "options": {"SymmetricMode": True}}, {}):
        try:
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", **opts)
        except RuntimeError as exc:
            if opts:
                continue
            raise SolverError(f"direct solver failed: {exc}") from None
        x = lu.solve(b)
        res = _residual(A, x, b, nb) if np.all(np.isfinite(x)) else np.inf
        if res <= 1e-8:
            break
    return x, res


def solve_linear(A: sp.csr_matrix, b: np.ndarray, method: str = "amg",
                 near_null: np.ndarray | None = None, rtol: float = 1e-8,
                 maxiter: int = 1000, blocks: bool = True, accept: float = 1e-5,
                 x0: np.ndarray | None = None) -> tuple[np.ndarray, LinearSolveInfo]:
    """Solve ``A x = b``.

    Parameters
    ----------
    A : sparse matrix (n, n), symmetric
    b : ndarray (n,)
    method : ``"amg"`` (CG + smoothed aggregation), ``"cg"`` (CG + Jacobi), ``"gmres"``,
        ``"minres"`` (both AMG-preconditioned), ``"direct"`` (SuperLU, MMD_AT_PLUS_A) or
        ``"auto"`` (direct below ``AUTO_DIRECT_LIMIT`` unknowns, else amg)
    near_null : (n, k), optional
        Near-null space for the AMG (rigid-body modes).
    rtol : float
        Relative tolerance of the Krylov method.
    blocks : bool
        Use 3x3 blocks (BSR) in the AMG; requires ``n % 3 == 0`` and node-complete DOFs.
    accept : float
        Largest true relative residual accepted after the fallbacks; beyond it SolverError.

    Returns
    -------
    x, LinearSolveInfo
    """
    if method not in SOLVERS:
        raise SolverError(f"unknown linear solver {method!r}; choose one of {SOLVERS}")
    if method == "auto":
        method = "direct" if A.shape[0] < AUTO_DIRECT_LIMIT else "amg"
    b = np.asarray(b, dtype=float)
    if not np.all(np.isfinite(b)):
        raise SolverError("right-hand side is not finite")
    nb = float(np.linalg.norm(b))
    n = A.shape[0]
    if nb == 0.0:
        return np.zeros(n), LinearSolveInfo(method)
    info = LinearSolveInfo(method)
    if method == "direct":
        t0 = time.perf_counter()
        x, info.residual = _direct(A, b, nb)
        info.setup_time = time.perf_counter() - t0
        if not (info.residual <= accept):
            raise SolverError(f"direct solve: true relative residual {info.residual:.3g} "
                              "(singular matrix?)")
        return x, info

    t0 = time.perf_counter()
    M = None
    if method == "cg":
        d = A.diagonal()
        if np.any(d <= 0):
            raise SolverError("Jacobi preconditioner: non-positive diagonal")
        M = sp.diags(1.0 / d)
    else:
        M = amg_preconditioner(A, near_null, blocks and n % 3 == 0)
    info.setup_time = time.perf_counter() - t0
    krylov = {"amg": "cg", "cg": "cg", "gmres": "gmres", "minres": "minres"}[method]
    t0 = time.perf_counter()
    x, it, ok = _krylov(krylov, A, b, M, rtol, maxiter, x0, info.history)
    info.iterations = it
    info.residual = _residual(A, x, b, nb)
    if not ok or not info.residual <= max(10 * rtol, 1e-12) * 10:
        # CG breaks down on an indefinite tangent: retry with GMRES, then MINRES
        for alt in ("gmres", "minres"):
            if alt == krylov:
                continue
            x2, it2, ok2 = _krylov(alt, A, b, M, rtol, maxiter, x0, info.history)
            r2 = _residual(A, x2, b, nb)
            info.iterations += it2
            if r2 < info.residual:
                x, info.residual, info.fallback = x2, r2, alt
            if ok2 and r2 <= 100 * rtol:
                break
    info.solve_time = time.perf_counter() - t0
    if not np.all(np.isfinite(x)):
        raise SolverError("linear solve produced non-finite values")
    if not info.residual <= accept:
        raise SolverError(f"{method}: true relative residual {info.residual:.3g} after "
                          f"{info.iterations} iterations (fallback {info.fallback})")
    return x, info


def amg_preconditioner(A: sp.csr_matrix, near_null: np.ndarray | None, blocks: bool = True):
    """Smoothed-aggregation V-cycle as a LinearOperator."""
    import pyamg

    if blocks:
        Ab = A.tobsr(blocksize=(3, 3))
    else:
        Ab = A.tocsr()
    B = None if near_null is None else np.ascontiguousarray(near_null, dtype=float)
    ml = pyamg.smoothed_aggregation_solver(Ab, B=B, max_coarse=300, strength="symmetric",
                                           smooth="jacobi", coarse_solver="splu")
    return ml.aspreconditioner(cycle="V")


def _krylov(kind, A, b, M, rtol, maxiter, x0, history):
    count = [0]

    def cb(xk):
        count[0] += 1

    if kind == "cg":
        x, info = spla.cg(A, b, x0=x0, rtol=rtol, atol=0.0, maxiter=maxiter, M=M, callback=cb)
    elif kind == "gmres":
        x, info = spla.gmres(A, b, x0=x0, rtol=rtol, atol=0.0, restart=100,
                             maxiter=max(1, maxiter // 100), M=M, callback=cb,
                             callback_type="pr_norm")
    else:
        try:
            x, info = spla.minres(A, b, x0=x0, rtol=rtol, maxiter=maxiter, M=M, callback=cb)
        except ValueError:                 # the AMG of an indefinite matrix is indefinite
            count[0] = 0
            x, info = spla.minres(A, b, x0=x0, rtol=rtol, maxiter=10 * maxiter, callback=cb)
    history.append((kind, count[0], int(info)))
    return x, count[0], info == 0


def _residual(A, x, b, nb):
    r = float(np.linalg.norm(b - A @ x)) / nb
    return r if np.isfinite(r) else np.inf
