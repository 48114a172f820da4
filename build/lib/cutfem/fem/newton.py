"""Newton's method with a backtracking line search on the energy.

The energy is minimized over the free DOFs (the constrained ones hold their prescribed values).
A step is accepted when it satisfies the Armijo condition on the energy, which is ``inf`` where
det F <= 0 for Neo-Hookean, so the line search also keeps J > 0 at every quadrature point.
Convergence: ``|r_free| <= rtol * max(|f_load_free|, |r_free|, |reactions|)`` (the latter two at
the step's first iterate).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import ConvergenceError, SolverError
from .linsolve import AMGCache, solve_linear


@dataclass
class NewtonOptions:
    """Options of the Newton solver.

    Attributes
    ----------
    rtol, atol : float
        Convergence: ``|r_free| <= rtol * reference`` or ``|r_free| <= atol``.
    max_iterations : int
    linear_solver : str
        See :func:`~cutfem.fem.linsolve.solve_linear`.
    linear_rtol : float
        Relative tolerance of the Krylov solver.
    max_halvings : int
        Line-search step halvings before giving up.
    armijo : float
        Sufficient-decrease constant of the line search.
    reuse_amg : bool
        Keep the AMG hierarchy between the linear solves made with these options (Newton
        iterations, load steps, time steps) and rebuild it only when CG needs clearly more
        iterations than with a fresh one (:class:`~cutfem.fem.linsolve.AMGCache`).
    amg_cache : AMGCache or None
        The kept hierarchy (created when ``reuse_amg``; None otherwise).
    """

    rtol: float = 1e-8
    atol: float = 1e-14
    max_iterations: int = 30
    linear_solver: str = "auto"
    linear_rtol: float = 1e-8
    max_halvings: int = 30
    armijo: float = 1e-4
    reuse_amg: bool = True
    amg_cache: AMGCache | None = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        if self.reuse_amg and self.amg_cache is None:
            self.amg_cache = AMGCache()


@dataclass
class Timings:
    """Accumulated wall-clock time per stage (seconds)."""

    assembly: float = 0.0
    amg_setup: float = 0.0
    solve: float = 0.0
    line_search: float = 0.0
    setup: float = 0.0
    total: float = 0.0

    def as_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass
class NewtonStats:
    """History of one Newton solve (one load step)."""

    residuals: list = field(default_factory=list)
    steps: list = field(default_factory=list)
    linear_iterations: list = field(default_factory=list)
    reference: float = 0.0
    converged: bool = False
    #: Per linear solve: True when it reused a kept AMG hierarchy (no setup).
    amg_reused: list = field(default_factory=list)

    @property
    def iterations(self) -> int:
        return len(self.linear_iterations)


class Restriction:
    """``K[free][:, free]`` for a sequence of CSR matrices with one sparsity pattern.

    The positions of the kept entries in ``K.data`` and the submatrix's pattern are computed
    at the first call and reused while the pattern stays the same (checked on every call:
    the same index arrays, or equal ones), so a Newton iteration only gathers ``K.data``.
    At 266k DOFs this took 0.05 s instead of 0.9 s for scipy's fancy indexing.

    Parameters
    ----------
    free : ndarray of int
        Sorted indices of the kept rows and columns.
    """

    def __init__(self, free: np.ndarray):
        self.free = np.asarray(free, dtype=np.int64)
        self._key = None

    def _same_pattern(self, K) -> bool:
        if self._key is None:
            return False
        indptr, indices = self._key
        if K.indptr is indptr and K.indices is indices:
            return True
        return (K.indptr.shape == indptr.shape and K.indices.shape == indices.shape
                and np.array_equal(K.indptr, indptr) and np.array_equal(K.indices, indices))

    def __call__(self, K) -> sp.csr_matrix:
        """The submatrix ``K[free][:, free]`` (CSR, sorted indices if ``K``'s are)."""
        K = sp.csr_matrix(K)
        if not self._same_pattern(K):
            n, m = K.shape[0], len(self.free)
            itype = np.int32 if K.nnz < 2**31 - 1 else np.int64
            col = np.full(n, -1, dtype=itype)
            col[self.free] = np.arange(m, dtype=itype)
            is_free = col >= 0
            keep = np.repeat(is_free, np.diff(K.indptr))           # entries of kept rows
            keep &= is_free[K.indices]                             # ... in kept columns
            self.sel = np.flatnonzero(keep).astype(itype)
            csum = np.zeros(K.nnz + 1, dtype=np.int64)
            np.cumsum(keep, out=csum[1:])
            counts = (csum[K.indptr[1:]] - csum[K.indptr[:-1]])[self.free]
            self.indptr = np.zeros(m + 1, dtype=itype)
            np.cumsum(counts, out=self.indptr[1:])
            self.indices = col[K.indices[self.sel]]
            self.sorted = bool(K.has_sorted_indices)
            self._key = (K.indptr, K.indices)
        m = len(self.free)
        A = sp.csr_matrix((K.data[self.sel], self.indices, self.indptr), shape=(m, m))
        A.has_sorted_indices = self.sorted
        return A


def newton(system, u: np.ndarray, free: np.ndarray, s: float, opts: NewtonOptions,
           timings: Timings, null_space=None,
           blocks: bool = True) -> tuple[np.ndarray, NewtonStats]:
    """Minimize ``system.energy(u, s)`` over ``u[free]``.

    ``system`` provides ``evaluate(u, s, tangent) -> (energy, gradient, K)``,
    ``tangent(u, s) -> K``, ``energy(u, s) -> float`` and ``load_norm(s, free) -> float``.
    The tangent is assembled only at iterates that have not converged.
    """
    u = np.array(u, dtype=float)
    stats = NewtonStats()
    f_ref = system.load_norm(s, free)
    B = None if null_space is None else null_space(free)
    restrict = Restriction(free)
    for it in range(opts.max_iterations + 1):
        t0 = time.perf_counter()
        # the gradient first: a converged iterate needs no tangent
        E, g, _ = system.evaluate(u, s, tangent=False)
        timings.assembly += time.perf_counter() - t0
        gf = g[free]
        rn = float(np.linalg.norm(gf))
        if not np.isfinite(rn):
            raise SolverError("Newton: residual is not finite")
        if it == 0:
            # the load: external forces, or the reactions for displacement-driven steps
            fixed = np.ones(len(u), dtype=bool)
            fixed[free] = False
            stats.reference = max(f_ref, rn, float(np.linalg.norm(g[fixed])))
        stats.residuals.append(rn)
        if rn <= opts.rtol * stats.reference or rn <= opts.atol:
            stats.converged = True
            return u, stats
        if it == opts.max_iterations:
            break
        t0 = time.perf_counter()
        Kff = restrict(system.tangent(u, s))            # counted as assembly of the system
        timings.assembly += time.perf_counter() - t0
        du, info = solve_linear(Kff, -gf, opts.linear_solver, near_null=B,
                                rtol=opts.linear_rtol, blocks=blocks, accept=1e-3,
                                cache=opts.amg_cache)
        timings.amg_setup += info.setup_time
        timings.solve += info.solve_time
        stats.linear_iterations.append(info.iterations)
        stats.amg_reused.append(info.reused)
        slope = float(gf @ du)
        if slope > 0:                                  # indefinite tangent: ascent direction
            du, slope = -du, -slope
        t0 = time.perf_counter()
        alpha = 1.0
        trial = u.copy()
        for _ in range(opts.max_halvings):
            trial[free] = u[free] + alpha * du
            Et = system.energy(trial, s)
            tol = 1e-12 * (abs(E) + 1e-300) + 1e-14 * abs(slope)
            if np.isfinite(Et) and Et <= E + opts.armijo * alpha * slope + tol:
                break
            if np.isfinite(Et) and abs(Et - E) <= 1e-8 * max(abs(E), 1e-300):
                # the energy change is at round-off level: decide on the residual instead
                _, gt, _ = system.evaluate(trial, s, tangent=False)
                if np.linalg.norm(gt[free]) <= (1 - 1e-4 * alpha) * rn:
                    break
            alpha *= 0.5
        else:
            timings.line_search += time.perf_counter() - t0
            raise ConvergenceError(f"Newton: line search failed at iteration {it} (residual "
                                   f"{rn:.3e})", history=stats.residuals)
        timings.line_search += time.perf_counter() - t0
        stats.steps.append(alpha)
        u = trial
    raise ConvergenceError(
        f"Newton did not converge in {opts.max_iterations} iterations: residual "
        f"{stats.residuals[-1]:.3e} > {opts.rtol:g} x {stats.reference:.3e}",
        history=stats.residuals)
