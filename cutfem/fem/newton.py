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

from ..errors import ConvergenceError, SolverError
from .linsolve import solve_linear


@dataclass
class NewtonOptions:
    """Options of the Newton solver."""

    rtol: float = 1e-8
    atol: float = 1e-14
    max_iterations: int = 30
    linear_solver: str = "auto"
    linear_rtol: float = 1e-8
    max_halvings: int = 30
    armijo: float = 1e-4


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

    @property
    def iterations(self) -> int:
        return len(self.linear_iterations)


def newton(system, u: np.ndarray, free: np.ndarray, s: float, opts: NewtonOptions,
           timings: Timings, null_space=None,
           blocks: bool = True) -> tuple[np.ndarray, NewtonStats]:
    """Minimize ``system.energy(u, s)`` over ``u[free]``.

    ``system`` provides ``evaluate(u, s, tangent) -> (energy, gradient, K)``,
    ``energy(u, s) -> float`` and ``load_norm(s, free) -> float``.
    """
    u = np.array(u, dtype=float)
    stats = NewtonStats()
    f_ref = system.load_norm(s, free)
    B = None if null_space is None else null_space(free)
    for it in range(opts.max_iterations + 1):
        t0 = time.perf_counter()
        E, g, K = system.evaluate(u, s, tangent=True)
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
        Kff = K[free][:, free]
        du, info = solve_linear(Kff, -gf, opts.linear_solver, near_null=B,
                                rtol=opts.linear_rtol, blocks=blocks, accept=1e-3)
        timings.amg_setup += info.setup_time
        timings.solve += info.solve_time
        stats.linear_iterations.append(info.iterations)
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
