"""Linear solvers: AMG-preconditioned CG (GMRES/MINRES fallback) and a sparse direct solver.

The AMG is pyamg's smoothed aggregation with the six rigid-body modes as near-null space and
3x3 blocks (when the free DOFs are node-complete), applied as one symmetric V-cycle (a forward
Gauss-Seidel sweep before the coarse correction, a backward one after) inside our CG
(:func:`pcg`). An :class:`AMGCache` keeps the hierarchy between the solves of a Newton
iteration sequence. Every solve checks the true residual ``|b - A x| / |b|``.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import SolverError
from ..resources import building, format_count
from .footprint import linear_solve_footprint

SOLVERS = ("auto", "amg", "direct", "cg", "gmres", "minres")

#: ``solver="auto"`` uses the direct solver below this many unknowns, AMG-CG above.
AUTO_DIRECT_LIMIT = 10_000

#: Options of ``pyamg.smoothed_aggregation_solver``. The candidates (rigid-body modes) are not
#: relaxed further (``improve_candidates=None``): that costs most of the setup for about one CG
#: iteration less (figures in docs/performance.md). The smoothing is the V-cycle's own.
AMG_OPTIONS = {
    "max_coarse": 300,
    "strength": "symmetric",
    "smooth": "jacobi",
    "coarse_solver": "splu",
    "improve_candidates": None,
}


@dataclass
class LinearSolveInfo:
    """Statistics of one linear solve.

    ``setup_time`` is the AMG hierarchy's setup (zero when a kept one was reused) or, for
    ``method = "direct"``, the sparse LU factorization; ``solve_time`` the Krylov iterations or
    the triangular solves and the residual check.
    """

    method: str
    iterations: int = 0
    setup_time: float = 0.0
    solve_time: float = 0.0
    residual: float = 0.0
    fallback: str | None = None
    history: list = field(default_factory=list)
    #: True when the AMG hierarchy came from an :class:`AMGCache` (no setup this solve).
    reused: bool = False


class AMGPreconditioner:
    """One symmetric V-cycle of pyamg smoothed aggregation, as a callable ``M(r) -> z``.

    The hierarchy (aggregation, prolongators, coarse operators) is pyamg's, built on 3x3
    blocks; the cycle is written out over its levels instead of ``ml.aspreconditioner()``,
    whose ``solve`` also computes two fine-level residuals and three norms per application.
    Every level is smoothed by one forward sweep of pointwise Gauss-Seidel on a CSR copy before
    the coarse correction and one backward sweep after, so the V-cycle is symmetric (CG needs
    it) at less than half the cost of block Gauss-Seidel on BSR (docs/performance.md). The
    residual handed down after the forward sweep is ``-U x`` (``U`` the strict upper triangle
    of the level matrix, kept per level): the sweep from zero solves ``(D + L) x = b``, so this
    is ``b - A x`` at half the cost.

    Parameters
    ----------
    A : sparse matrix (n, n), symmetric positive definite
    near_null : ndarray (n, k), optional
        Near-null space (rigid-body modes).
    blocks : bool or int
        BSR blocks of this size (``True``: 3; 2 in the plane; 0: none); ``n`` a multiple.
    options : dict, optional
        Options of ``pyamg.smoothed_aggregation_solver`` (default :data:`AMG_OPTIONS`).

    Attributes
    ----------
    ml : pyamg.MultilevelSolver
    A : scipy.sparse.csr_matrix
        The fine-level matrix (CSR, sorted indices), for the products of the Krylov method.
    setup_time : float
        Seconds spent in the setup.
    """

    def __init__(self, A, near_null: np.ndarray | None = None, blocks: bool = True,
                 options: dict | None = None):
        import pyamg
        from pyamg.relaxation.relaxation import gauss_seidel

        t0 = time.perf_counter()
        size = block_size(blocks)
        Ab = A.tobsr(blocksize=(size, size)) if size > 1 else A.tocsr()
        B = None if near_null is None else np.ascontiguousarray(near_null, dtype=float)
        with _fixed_global_random_state():
            self.ml = pyamg.smoothed_aggregation_solver(Ab, B=B, **(options or AMG_OPTIONS))
        self.n = A.shape[0]
        self.shape = A.shape
        self.blocks = blocks
        self._gs = gauss_seidel
        self._csr = []
        for lvl in self.ml.levels:
            M = sp.csr_matrix(lvl.A)
            M.sort_indices()
            self._csr.append(M)
        for lvl, M in zip(self.ml.levels[:-1], self._csr[:-1], strict=True):
            lvl.A = M                            # pyamg's BSR copies are no longer needed
        self.A = self._csr[0]
        self._upper = [_strict_upper(M, -1.0) for M in self._csr[:-1]]
        self.setup_time = time.perf_counter() - t0

    def __call__(self, r: np.ndarray) -> np.ndarray:
        """Apply one V-cycle to ``r`` (zero initial guess)."""
        return self._cycle(0, np.ravel(np.asarray(r, dtype=float)))

    def _cycle(self, lvl: int, b: np.ndarray) -> np.ndarray:
        levels = self.ml.levels
        L = levels[lvl]
        if lvl == len(levels) - 1:
            return np.asarray(self.ml.coarse_solver(L.A, b)).ravel()
        x = np.zeros_like(b)
        A = self._csr[lvl]
        self._gs(A, x, b, sweep="forward")
        # the sweep from x = 0 solves (D + L) x = b, so b - A x = -U x: half a product
        coarse = L.R @ (self._upper[lvl] @ x)
        x += L.P @ self._cycle(lvl + 1, coarse)
        self._gs(A, x, b, sweep="backward")
        return x

    def operator_complexity(self) -> float:
        """Sum of the nonzeros of all levels over those of the fine level."""
        return float(self.ml.operator_complexity())


def _strict_upper(A: sp.csr_matrix, scale: float = 1.0) -> sp.csr_matrix:
    """``scale * triu(A, 1)`` of a CSR matrix with sorted indices, in CSR (sorted indices).

    A masked copy of the arrays: ``scipy.sparse.triu`` goes through COO and re-sorts.
    """
    n = A.shape[0]
    itype = A.indices.dtype
    row = np.repeat(np.arange(n, dtype=itype), np.diff(A.indptr))
    keep = A.indices > row
    counts = np.bincount(row[keep], minlength=n)
    del row
    indptr = np.zeros(n + 1, dtype=itype)
    np.cumsum(counts, out=indptr[1:])
    data = A.data[keep]
    if scale != 1.0:
        data *= scale
    U = sp.csr_matrix((data, A.indices[keep], indptr), shape=A.shape)
    U.has_sorted_indices = True
    return U


@dataclass
class AMGCache:
    """An AMG hierarchy kept across the linear solves of Newton's method.

    The tangent changes little from one Newton iteration to the next, so the hierarchy built
    for an earlier tangent still preconditions the current one well (it is symmetric positive
    definite, and CG runs on the current matrix to the same tolerance, so only the iteration
    count can change). With the kept hierarchy CG is given ``budget = max(growth * fresh,
    fresh + slack)`` iterations, ``fresh`` being the count of the solve that built it; if it
    has not converged by then, the hierarchy is rebuilt for the current matrix and the solve
    repeated from the same initial guess. A solve that converged but needed more than halfway
    from ``fresh`` to ``budget`` has the hierarchy rebuilt at the next solve (the counts grow as
    the tangent drifts, so this avoids most failed attempts). The rule depends on iteration
    counts only.

    Parameters
    ----------
    growth : float
        Allowed ratio of CG iterations with the kept hierarchy to those with a fresh one.
    slack : int
        Allowed extra CG iterations (matters for small counts).
    max_age : int, optional
        Rebuild after this many reuses regardless (None: no limit).

    Attributes
    ----------
    builds, reuses : int
        Hierarchies built and solves that reused one.
    """

    growth: float = 1.5
    slack: int = 5
    max_age: int | None = None
    builds: int = 0
    reuses: int = 0
    M: AMGPreconditioner | None = field(default=None, repr=False)
    fresh_iterations: int = 0
    age: int = 0
    stale: bool = False

    def budget(self) -> int:
        """Largest CG iteration count that keeps the hierarchy."""
        return int(max(self.growth * self.fresh_iterations, self.fresh_iterations + self.slack))

    def usable(self, n: int, blocks: bool) -> bool:
        """Whether the kept hierarchy may precondition an (n, n) matrix now."""
        return (self.M is not None and not self.stale and self.M.n == n
                and self.M.blocks == blocks
                and (self.max_age is None or self.age < self.max_age))

    def clear(self):
        """Drop the kept hierarchy."""
        self.M, self.fresh_iterations, self.age, self.stale = None, 0, 0, False


def _direct(A, b, nb):
    """SuperLU without pivoting first (the tangent is usually symmetric positive definite, and
    threshold pivoting wrecks the fill-reducing ordering: a cut P2 beam took 23 s instead of
    0.6 s), then with the default threshold pivoting if that fails (indefinite tangents).

    Returns the solution, its true relative residual and the seconds spent factorizing."""
    A = A.tocsc()
    x, res, factorization = None, np.inf, 0.0
    for opts in ({"diag_pivot_thresh": 0.0, "options": {"SymmetricMode": True}}, {}):
        t0 = time.perf_counter()
        try:
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", **opts)
        except RuntimeError as exc:
            if opts:
                continue
            raise SolverError(f"direct solver failed: {exc}") from None
        finally:
            factorization += time.perf_counter() - t0
        x = lu.solve(b)
        res = _residual(A, x, b, nb) if np.all(np.isfinite(x)) else np.inf
        if res <= 1e-8:
            break
    return x, res, factorization


def block_size(blocks: bool | int) -> int:
    """AMG block size of ``blocks``: ``True`` 3 (3D components), ``False`` 1 (none), an int."""
    return (3 if blocks else 1) if isinstance(blocks, (bool, np.bool_)) else max(1, int(blocks))


def solve_linear(A: sp.csr_matrix, b: np.ndarray, method: str = "amg",
                 near_null: np.ndarray | None = None, rtol: float = 1e-8,
                 maxiter: int = 1000, blocks: bool = True, accept: float = 1e-5,
                 x0: np.ndarray | None = None,
                 cache: AMGCache | None = None) -> tuple[np.ndarray, LinearSolveInfo]:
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
    maxiter : int
        Largest number of Krylov iterations.
    blocks : bool or int
        AMG blocks (BSR): ``True`` 3x3, an int that size (``n`` a multiple, node-complete).
    accept : float
        Largest true relative residual accepted after the fallbacks; beyond it SolverError.
    x0 : ndarray (n,), optional
        Initial guess of the Krylov method.
    cache : AMGCache, optional
        Keeps the AMG hierarchy from one call to the next (Newton iterations): see
        :class:`AMGCache`. Without it every call builds its own.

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
        with building(f"direct solve of {format_count(n)} unknowns (SuperLU)",
                      linear_solve_footprint(n, A.nnz, "direct").peak):
            x, info.residual, info.setup_time = _direct(A, b, nb)
        info.solve_time = time.perf_counter() - t0 - info.setup_time
        if not (info.residual <= accept):
            raise SolverError(f"direct solve: true relative residual {info.residual:.3g} "
                              "(singular matrix?)")
        return x, info

    with _blas_single_thread():
        return _iterative(A, b, nb, method, near_null, rtol, maxiter, blocks, accept, x0,
                          cache, info)


@contextlib.contextmanager
def _fixed_global_random_state(seed: int = 0):
    """numpy's global random state seeded for the duration, then restored.

    pyamg estimates spectral radii (the Jacobi weight of the smoothed prolongation) from
    ``np.random.rand`` start vectors, so without this the hierarchy, and every AMG-solved
    result to its rounding, would depend on whatever had drawn from the global state before:
    a study run on Dask workers would not reproduce the serial run.
    """
    # pyamg draws from the legacy global state, so that is the state to fix
    state = np.random.get_state()  # noqa: NPY002
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def _blas_single_thread():
    """BLAS limited to one thread, when threadpoolctl is installed (otherwise no change).

    The AMG setup and the Krylov loop make many small level-1/2 BLAS calls that threads do not
    speed up, and spinning OpenBLAS threads slow them down on a busy machine
    (docs/performance.md).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext()
    return threadpool_limits(1, user_api="blas")


def _iterative(A, b, nb, method, near_null, rtol, maxiter, blocks, accept, x0, cache, info):
    """The Krylov branch of :func:`solve_linear`."""
    n = A.shape[0]
    size = block_size(blocks)
    blocks = size if size > 1 and n % size == 0 else 0
    krylov = {"amg": "cg", "cg": "cg", "gmres": "gmres", "minres": "minres"}[method]
    t_solve = 0.0
    if method == "cg":
        t0 = time.perf_counter()
        d = A.diagonal()
        if np.any(d <= 0):
            raise SolverError("Jacobi preconditioner: non-positive diagonal")
        dinv = 1.0 / d
        M, Amv = (lambda r: dinv * r), A
        info.setup_time = time.perf_counter() - t0
        t0 = time.perf_counter()
        x, it, ok = _krylov(krylov, A, Amv, b, M, rtol, maxiter, x0, info.history)
        t_solve += time.perf_counter() - t0
    else:
        x, it, ok = None, 0, False
        if cache is not None and cache.usable(n, blocks):
            # the kept hierarchy; CG runs on the current matrix (in the hierarchy's format)
            P = cache.M
            t0 = time.perf_counter()
            Amv = A.tocsr()                # the format of the hierarchy's fine matrix
            budget = min(maxiter, cache.budget())
            x, it, ok = _krylov(krylov, A, Amv, b, P, rtol, budget, x0, info.history)
            t_solve += time.perf_counter() - t0
            info.reused = True
            cache.reuses += 1
            cache.age += 1
            if ok and 2 * it > cache.fresh_iterations + cache.budget():
                cache.stale = True            # drifting towards the budget: rebuild next time
        if not ok:
            with building(f"AMG hierarchy of {format_count(n)} unknowns",
                          linear_solve_footprint(n, A.nnz, method).peak):
                P = AMGPreconditioner(A, near_null, blocks)
            info.setup_time = P.setup_time
            t0 = time.perf_counter()
            Amv = P.A
            x, it2, ok = _krylov(krylov, A, Amv, b, P, rtol, maxiter, x0, info.history)
            t_solve += time.perf_counter() - t0
            it += it2
            info.reused = False
            if cache is not None:
                cache.M, cache.fresh_iterations, cache.age, cache.stale = P, it2, 0, False
                cache.builds += 1
        M = P
    t0 = time.perf_counter()
    info.iterations = it
    info.residual = _residual(A, x, b, nb)
    if not ok or not info.residual <= max(10 * rtol, 1e-12) * 10:
        # CG breaks down on an indefinite tangent: retry with GMRES, then MINRES
        for alt in ("gmres", "minres"):
            if alt == krylov:
                continue
            x2, it2, ok2 = _krylov(alt, A, Amv, b, M, rtol, maxiter, x0, info.history)
            r2 = _residual(A, x2, b, nb)
            info.iterations += it2
            if r2 < info.residual:
                x, info.residual, info.fallback = x2, r2, alt
            if ok2 and r2 <= 100 * rtol:
                break
        if cache is not None:
            cache.stale = True            # an indefinite tangent: start afresh next time
    info.solve_time = t_solve + time.perf_counter() - t0
    if not np.all(np.isfinite(x)):
        raise SolverError("linear solve produced non-finite values")
    if not info.residual <= accept:
        raise SolverError(f"{method}: true relative residual {info.residual:.3g} after "
                          f"{info.iterations} iterations (fallback {info.fallback})")
    return x, info


def pcg(A, b: np.ndarray, M, rtol: float = 1e-8, maxiter: int = 1000,
        x0: np.ndarray | None = None) -> tuple[np.ndarray, int, bool]:
    """Preconditioned conjugate gradients (the algorithm of ``scipy.sparse.linalg.cg``).

    Stops when the recursively updated residual satisfies ``|r| <= rtol |b|``. The inner
    products are numpy reductions rather than BLAS calls: on a busy machine the BLAS threads
    of many tiny level-1 calls cost more than they save.

    Parameters
    ----------
    A : sparse matrix or object with ``A @ x``
    b : ndarray (n,)
    M : callable ``M(r) -> z``, the preconditioner (symmetric positive definite)
    rtol : float
    maxiter : int
    x0 : ndarray (n,), optional

    Returns
    -------
    x : ndarray (n,)
    iterations : int
        Products with ``A`` in the loop.
    converged : bool
    """
    x = np.zeros_like(b) if x0 is None else np.array(x0, dtype=float)
    r = b - A @ x if x0 is not None else b.copy()
    tol = rtol * float(np.sqrt(_dot(b, b)))
    p = None
    rho_prev = 1.0
    for it in range(maxiter):
        if np.sqrt(_dot(r, r)) <= tol:
            return x, it, True
        z = M(r)
        rho = _dot(r, z)
        if p is None:
            p = z.copy()
        else:
            p *= rho / rho_prev
            p += z
        q = A @ p
        pq = _dot(p, q)
        if not (np.isfinite(pq) and pq != 0.0 and np.isfinite(rho)):
            return x, it + 1, False                       # breakdown
        alpha = rho / pq
        x += alpha * p
        r -= alpha * q
        rho_prev = rho
    return x, maxiter, bool(np.sqrt(_dot(r, r)) <= tol)


def _dot(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.einsum("i,i->", a, b))


def _krylov(kind, A, Amv, b, M, rtol, maxiter, x0, history):
    """Run one Krylov method; ``Amv`` is ``A`` in the format used for products."""
    if kind == "cg":
        x, it, ok = pcg(Amv, b, M, rtol, maxiter, x0)
        history.append((kind, it, 0 if ok else 1))
        return x, it, ok
    count = [0]

    def cb(xk):
        count[0] += 1

    Mop = M if M is None or isinstance(M, spla.LinearOperator) else spla.LinearOperator(
        A.shape, matvec=M, dtype=float)
    if kind == "gmres":
        x, info = spla.gmres(Amv, b, x0=x0, rtol=rtol, atol=0.0, restart=100,
                             maxiter=max(1, maxiter // 100), M=Mop, callback=cb,
                             callback_type="pr_norm")
    else:
        try:
            x, info = spla.minres(Amv, b, x0=x0, rtol=rtol, maxiter=maxiter, M=Mop,
                                  callback=cb)
        except ValueError:                 # the AMG of an indefinite matrix is indefinite
            count[0] = 0
            x, info = spla.minres(Amv, b, x0=x0, rtol=rtol, maxiter=10 * maxiter, callback=cb)
    history.append((kind, count[0], int(info)))
    return x, count[0], info == 0


def _residual(A, x, b, nb):
    r = float(np.linalg.norm(b - A @ x)) / nb
    return r if np.isfinite(r) else np.inf
