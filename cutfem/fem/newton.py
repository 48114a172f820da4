"""Newton's method with a watchdog line search that sees round-off.

The energy is minimized over the free DOFs (the constrained ones hold their prescribed values).
Every evaluation carries the magnitudes of the terms it summed
(:class:`~cutfem.fem.assembly.Evaluation`), which give two round-off levels: the energy's
(``NOISE * eps * energy_scale``) and the residual's floor (``eps * (FLOOR * gradient_scale +
ROUNDING * || K diag(u) ||_F)``, the second term the residual's sensitivity to the rounding of
``u`` itself, which dominates where displacements are large against the strains, as in
bending).

* Steps (a watchdog, :func:`_advance`): the full Newton step, halved only while ``J <= 0``
  somewhere (the energy is ``inf`` there), is taken when it improves on the best iterate so
  far and, up to ``WATCH - 1`` times in a row, even when it does not; after that the solve
  returns to the best iterate and line-searches from it. "Improves" and the line search's
  acceptance compare energies where they differ by more than their noise (the Armijo
  condition in the line search) and residual norms below that, where the energies compare
  round-off (a decrease of the residual smaller than its floor is none). The line search
  halves the step.
* Convergence: ``|r_free| <= rtol * max(|f_load_free|, |r_0|, |reactions|)`` (the latter two at
  the step's first iterate), or ``|r_free| <= atol``, or ``|r_free|`` at the residual's
  round-off floor, below which no iterate can be told apart, or within ``STALL`` floors of it
  when no step improves on it any more (both reported in :class:`NewtonStats`).
* A problem that is linear (``system.is_linear``) is solved in one Newton step: the linear
  solve then runs to the Newton tolerance, and a residual it leaves within ``STALL`` floors is
  the rounding of that solve (converged at the floor).

The rules are stated in docs/solver.md.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import ConvergenceError, SolverError
from .assembly import Evaluation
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
    atol: float = 0.0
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
    #: Round-off floor of the residual norm at every iterate (``FLOOR * eps * scale``).
    floors: list = field(default_factory=list)
    #: True when the step converged at its round-off floor, above ``rtol * reference``.
    at_floor: bool = False
    #: Newton decrement ``sqrt(-r . du)`` of every Newton step (the energy norm of the step,
    #: in which Newton's quadratic convergence shows without the tangent's conditioning).
    decrements: list = field(default_factory=list)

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


#: Round-off level of an energy: this many ulps of the sum of the magnitudes of its terms.
NOISE = 64.0
#: Round-off floor of a residual norm: this many ulps of the bound on its terms' magnitudes,
FLOOR = 64.0
#: ... plus this many ulps of its sensitivity to the rounding of u, ``|| K diag(u) ||_F``
#: (iterates stall at about a fifth of it: docs/solver.md, "Round-off levels").
ROUNDING = 1.0
#: A line search that finds no better iterate within this many floors has converged there.
STALL = 4.0
#: Full Newton steps in a row that may fail to improve on the best iterate (watchdog).
WATCH = 3
#: The energy decides a step only where the predicted decrease exceeds its noise this often.
RESOLVED = 10.0
_EPS = float(np.finfo(float).eps)


def evaluation(system, u: np.ndarray, s: float) -> Evaluation:
    """``system.evaluation(u, s)`` when the system has it, else built from ``evaluate``."""
    if hasattr(system, "evaluation"):
        return system.evaluation(u, s)
    E, g, _ = system.evaluate(u, s, tangent=False)
    return Evaluation(E, g, None, abs(E), float(np.linalg.norm(g)))


def newton(system, u: np.ndarray, free: np.ndarray, s: float, opts: NewtonOptions,
           timings: Timings, null_space=None,
           blocks: bool = True) -> tuple[np.ndarray, NewtonStats]:
    """Minimize ``system.energy(u, s)`` over ``u[free]``.

    ``system`` provides ``evaluation(u, s) -> Evaluation`` (energy and gradient with their
    scales; energy ``inf`` where the state is inadmissible), ``tangent(u, s) -> K`` and
    ``load_norm(s, free) -> float``, and optionally ``is_linear`` and
    ``reference_includes_start`` (default True: the residual at the start is part of the
    reference force, as for a displacement-driven load step). The tangent is assembled
    only at iterates that have not converged, and the gradient of an accepted line-search
    trial is the next iterate's.

    Raises
    ------
    ConvergenceError
        With the residual history, when the line search finds no acceptable step or the
        iterations run out.
    """
    u = np.array(u, dtype=float)
    stats = NewtonStats()
    f_ref = system.load_norm(s, free)
    B = None if null_space is None else null_space(free)
    restrict = Restriction(free)
    linear = bool(getattr(system, "is_linear", False))
    t0 = time.perf_counter()
    ev = evaluation(system, u, s)
    timings.assembly += time.perf_counter() - t0
    rounding = 0.0                                     # of the last tangent
    best, watch = _Best(u, ev, 0.0), 0
    for it in range(opts.max_iterations + 1):
        if not np.isfinite(ev.energy):
            raise SolverError("Newton: the start of the step is inadmissible (det F <= 0 "
                              "somewhere)")
        gf = ev.gradient[free]
        rn = float(np.linalg.norm(gf))
        if not np.isfinite(rn):
            raise SolverError("Newton: residual is not finite")
        if it == 0:
            # the load: external forces, or the reactions for displacement-driven steps
            fixed = np.ones(len(u), dtype=bool)
            fixed[free] = False
            start = rn if getattr(system, "reference_includes_start", True) else 0.0
            stats.reference = max(f_ref, start, float(np.linalg.norm(ev.gradient[fixed])))
        stats.residuals.append(rn)
        stats.floors.append(residual_floor(ev, rounding))
        if rn <= opts.rtol * stats.reference or rn <= opts.atol:
            stats.converged = True
            return u, stats
        if it == opts.max_iterations:
            break
        t0 = time.perf_counter()
        K = system.tangent(u, s)
        Kff = restrict(K)                              # counted as assembly of the system
        timings.assembly += time.perf_counter() - t0
        # the rounding of u itself (eps |u_j| per DOF) moves the residual by K diag(u) eps
        rounding = rounding_sensitivity(K, u, free)
        floor = stats.floors[-1] = residual_floor(ev, rounding)
        # a linear problem's one solve ran to the tolerance: what it left within STALL floors
        # is the rounding of that solve, which a second solve only redistributes
        if rn <= floor or (linear and it > 0 and rn <= STALL * floor):
            stats.converged = stats.at_floor = True
            return u, stats
        lin_rtol = opts.linear_rtol
        if linear:                                     # one step: solve to the Newton tolerance
            lin_rtol = min(lin_rtol, 0.5 * max(opts.rtol * stats.reference, floor) / rn)
        du, info = solve_linear(Kff, -gf, opts.linear_solver, near_null=B, rtol=lin_rtol,
                                blocks=blocks, accept=1e-3, cache=opts.amg_cache)
        timings.amg_setup += info.setup_time
        timings.solve += info.solve_time
        stats.linear_iterations.append(info.iterations)
        stats.amg_reused.append(info.reused)
        stats.decrements.append(float(np.sqrt(abs(gf @ du))))
        if best.du is None:                            # the current iterate is the best one
            best.du, best.floor = du, floor
        t0 = time.perf_counter()
        try:
            u, ev, alpha, best, watch = _advance(system, u, free, du, s, opts, floor, best,
                                                 watch)
        except ConvergenceError as err:
            if rn <= STALL * floor:                    # no step can improve on round-off
                stats.converged = stats.at_floor = True
                return u, stats
            raise ConvergenceError(f"Newton: line search failed at iteration {it} (residual "
                                   f"{rn:.3e}, round-off floor {floor:.1e}): {err}",
                                   history=stats.residuals) from None
        finally:
            timings.line_search += time.perf_counter() - t0
        stats.steps.append(alpha)
    raise ConvergenceError(
        f"Newton did not converge in {opts.max_iterations} iterations: residual "
        f"{stats.residuals[-1]:.3e} > {opts.rtol:g} x {stats.reference:.3e} (round-off floor "
        f"{stats.floors[-1]:.1e}); residuals "
        + ", ".join(f"{r:.2e}" for r in stats.residuals[-6:]),
        history=stats.residuals)


@dataclass
class _Best:
    """The best iterate of a Newton solve so far, with the Newton direction computed there."""

    u: np.ndarray
    ev: Evaluation
    floor: float
    du: np.ndarray | None = None


def _advance(system, u: np.ndarray, free: np.ndarray, du: np.ndarray, s: float,
             opts: NewtonOptions, floor: float, best: _Best, watch: int):
    """One Newton step with a watchdog (Chamberlain et al. 1982): the full step, halved only
    while it is inadmissible, is taken when it improves on the best iterate so far, and taken
    anyway up to ``WATCH - 1`` times in a row; at the ``WATCH``-th step without improvement
    the solve returns to the best iterate and line-searches along its direction.

    So where plain Newton converges (a large-rotation step typically raises the energy once
    and then falls far below it) Newton takes exactly its steps, and where it would wander
    the energy line search takes over. Returns ``(u, ev, alpha, best, watch)``.
    """
    trial, et, alpha = full_step(system, u, free, du, s, opts)
    if et is not None and _improves(et, best, free, floor):
        return trial, et, alpha, _Best(trial, et, floor), 0
    if et is not None and watch + 1 < WATCH:
        return trial, et, alpha, best, watch + 1
    u, ev, alpha = line_search(system, best.u, free, best.du, best.ev, s, opts, best.floor)
    return u, ev, alpha, _Best(u, ev, floor), 0


def _halvings(system, u: np.ndarray, free: np.ndarray, du: np.ndarray, s: float,
              opts: NewtonOptions):
    """``(alpha, trial, evaluation)`` for ``alpha = 1, 1/2, 1/4, ...`` (``max_halvings``
    of them); the evaluation is None where the trial is inadmissible (``J <= 0``)."""
    alpha = 1.0
    for _ in range(opts.max_halvings):
        trial = u.copy()
        trial[free] = u[free] + alpha * du
        et = evaluation(system, trial, s)
        yield alpha, trial, (et if np.isfinite(et.energy) else None)
        alpha *= 0.5


def full_step(system, u: np.ndarray, free: np.ndarray, du: np.ndarray, s: float,
              opts: NewtonOptions):
    """``u + alpha du`` with ``alpha = 1`` halved only while the state is inadmissible
    (``J <= 0`` somewhere): ``(trial, evaluation, alpha)``, or ``(None, None, alpha)``."""
    for alpha, trial, et in _halvings(system, u, free, du, s, opts):
        if et is not None:
            return trial, et, alpha
    return None, None, 0.0


def _improves(et: Evaluation, best: _Best, free: np.ndarray, floor: float) -> bool:
    """Is ``et`` better than the best iterate: a lower energy where the two energies differ
    by more than their noise, else a residual lower by more than its round-off floor."""
    noise = NOISE * _EPS * (et.energy_scale + best.ev.energy_scale)
    change = et.energy - best.ev.energy
    if abs(change) > RESOLVED * noise:
        return change < 0
    return (float(np.linalg.norm(et.gradient[free]))
            < float(np.linalg.norm(best.ev.gradient[free])) - floor)


def line_search(system, u: np.ndarray, free: np.ndarray, du: np.ndarray, ev: Evaluation,
                s: float, opts: NewtonOptions, floor: float = 0.0
                ) -> tuple[np.ndarray, Evaluation, float]:
    """The accepted iterate ``u + alpha du``, its evaluation and ``alpha`` (rules: module doc).

    ``du`` is turned into a descent direction if it is not one (an indefinite tangent).
    ``floor`` is the residual's round-off floor: a smaller decrease of the residual norm is
    not one.
    """
    g0 = ev.gradient[free]
    rn = float(np.linalg.norm(g0))
    slope = float(g0 @ du)
    if slope > 0:                                      # indefinite tangent: ascent direction
        du, slope = -du, -slope
    noise0 = NOISE * _EPS * ev.energy_scale
    alpha = 0.0
    for alpha, trial, et in _halvings(system, u, free, du, s, opts):
        if et is None:
            continue
        noise = noise0 + NOISE * _EPS * et.energy_scale
        if 0.5 * alpha * -slope > RESOLVED * noise:
            accept = et.energy - ev.energy <= opts.armijo * alpha * slope + noise
        else:                                          # energies at round-off: the residual
            accept = float(np.linalg.norm(et.gradient[free])) < rn - floor
        if accept:
            return trial, et, alpha
    raise ConvergenceError(f"no acceptable step down to {alpha:.1e} of the Newton step")


def residual_floor(ev: Evaluation, rounding: float) -> float:
    """The residual norm's round-off floor at an evaluation, with ``rounding`` from
    :func:`rounding_sensitivity` (0 before the first tangent)."""
    return _EPS * (FLOOR * ev.gradient_scale + ROUNDING * rounding)


def rounding_sensitivity(K, u: np.ndarray, rows: np.ndarray, chunk: int = 65536) -> float:
    """``|| K[rows] diag(u) ||_F``: the root-mean-square change of the residual ``r[rows]``
    when every ``u_j`` moves by its own rounding, in units of ``eps`` (row blocks, so that no
    copy of the whole ``K`` is made)."""
    K = sp.csr_matrix(K)
    total = 0.0
    for r0 in range(0, len(rows), chunk):
        block = K[rows[r0:r0 + chunk]]
        total += float(np.sum((block.data * u[block.indices]) ** 2))
    return float(np.sqrt(total))
