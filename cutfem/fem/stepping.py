"""Load stepping of a static problem: the one loop that :meth:`Problem.solve` and a scene run use.

:meth:`Problem.load_steps <cutfem.fem.Problem.load_steps>` returns a :class:`LoadSteps`: the
support of every piece is checked when it is made (a :class:`~cutfem.errors.SingularSystemError`
names the pieces), and iterating over it yields one :class:`LoadStep` per load increment. A
linear problem (linear material, dead loads, zero-rest-length springs) is one linear solve, so
it yields one step at load factor 1 whatever the number asked for; otherwise loads and
prescribed displacements are scaled by ``k / n`` and each step is a Newton solve, started from a
linearized predictor when prescribed values move::

    steps = prob.load_steps(4, solver="direct")
    for step in steps:
        print(step.index, step.load_factor, step.stats.iterations)
    step.u, steps.timings, steps.dropped_pieces
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConvergenceError, CutfemError, SolverError
from .linsolve import AUTO_DIRECT_LIMIT, solve_linear
from .newton import (
    NewtonOptions,
    NewtonStats,
    Timings,
    newton,
    residual_floor,
    rounding_sensitivity,
)

#: The keys of :func:`solver_timings`, in order.
TIMING_KEYS = ("assembly", "amg_setup", "factorization", "solve", "line_search", "setup",
               "total")


def solver_timings(timings: Timings, method: str, n_free: int = 0) -> dict:
    """Seconds per solver stage, with the direct solver's factorization apart from AMG setup.

    The Newton loop adds every linear solve's setup to ``amg_setup``; with ``method``
    ``"direct"`` (or ``"auto"`` below the direct limit, for ``n_free`` unknowns) that setup is
    the LU factorization and is reported as ``factorization``. Keys: :data:`TIMING_KEYS`:
    ``assembly`` (energy, residual and tangent evaluations), ``amg_setup``, ``factorization``,
    ``solve`` (Krylov iterations or triangular solves), ``line_search``, ``setup`` (building the
    problem: quadrature and element kernels) and ``total`` (``setup`` plus the wall-clock time
    of the steps; the other stages are parts of it).
    """
    t = timings.as_dict()
    direct = method == "direct" or (method == "auto" and n_free < AUTO_DIRECT_LIMIT)
    out = {k: float(t.get(k, 0.0)) for k in TIMING_KEYS}
    if direct:
        out["factorization"], out["amg_setup"] = out["amg_setup"], 0.0
    return out


def free_block_size(is_free: np.ndarray, components: int) -> int:
    """The AMG block size for a free-DOF mask: the components when every scalar DOF is free
    or fixed as a whole, else 0 (no blocks)."""
    per = is_free.reshape(-1, components)
    return components if bool(np.all(per.all(axis=1) == per.any(axis=1))) else 0


@dataclass
class DofPartition:
    """The constrained and free vector DOFs of a static solve.

    Attributes
    ----------
    fixed : ndarray of int
        Constrained DOFs (Dirichlet, and every DOF of a dropped piece), sorted.
    values : ndarray
        Their prescribed values at load factor 1.
    free : ndarray of int
        The other DOFs, sorted.
    blocks : int
        The AMG block size: the number of components when every node has all or none of them
        free, else 0.
    dropped_pieces : list[int]
        Pieces without support fixed at zero (``free_pieces="drop"``).
    idle_conditions : list[int]
        Dirichlet conditions (indices into ``Problem.dirichlet``) that hold no material.
    """

    fixed: np.ndarray
    values: np.ndarray
    free: np.ndarray
    blocks: int
    dropped_pieces: list = field(default_factory=list)
    idle_conditions: list = field(default_factory=list)


@dataclass
class LoadStep:
    """One load increment of a static solve.

    Attributes
    ----------
    index : int
        Step number, from 1.
    count : int
        Number of steps of the solve (1 for a linear problem).
    load_factor : float
        ``index / count``: the fraction of the loads and prescribed displacements applied.
    u : ndarray (n_dofs,)
        Displacement DOFs at the end of the step.
    stats : NewtonStats
        Residual history and linear iterations of the step.
    linear : bool
        True for the single linear solve of a linear problem.
    """

    index: int
    count: int
    load_factor: float
    u: np.ndarray
    stats: NewtonStats
    linear: bool

    @property
    def last(self) -> bool:
        """True for the final step."""
        return self.index == self.count


class LoadSteps:
    """The load steps of a static solve (made by :meth:`Problem.load_steps`; iterate over it).

    Attributes
    ----------
    problem : Problem
    partition : DofPartition
    count : int
        Number of steps that iteration yields.
    linear : bool
        True when the problem takes one linear solve.
    options : NewtonOptions
    timings : Timings
        Seconds per solver stage, accumulated over the steps taken so far, as the Newton loop
        records them (``setup`` is the problem's setup, ``total`` the setup plus the time from
        the creation of this object to the end of the last step taken);
        :attr:`solver_timings` is the same with the factorization reported apart.
    u : ndarray
        The current displacement (the start value before the first step).
    """

    def __init__(self, problem, n: int = 1, solver: str = "auto", free_pieces: str = "error",
                 rtol: float = 1e-8, max_iterations: int = 30, linear_rtol: float = 1e-8,
                 u0: np.ndarray | None = None, reuse_amg: bool = True):
        self._start = time.perf_counter()
        self.problem = problem
        self.timings = Timings(setup=problem.setup_time)
        self.partition = problem.partition(free_pieces)
        self.u = np.zeros(problem.n_dofs) if u0 is None else np.array(u0, dtype=float)
        self.options = NewtonOptions(rtol=rtol, max_iterations=max_iterations,
                                     linear_solver=solver, linear_rtol=linear_rtol,
                                     reuse_amg=reuse_amg)
        self.linear = problem.is_linear
        if not self.linear and int(n) < 1:
            raise CutfemError(f"load_steps must be >= 1, got {n}")
        self.count = 1 if self.linear else int(n)

    @property
    def solver_timings(self) -> dict:
        """:attr:`timings` as :func:`solver_timings` reports them."""
        return solver_timings(self.timings, self.options.linear_solver,
                              len(self.partition.free))

    @property
    def dropped_pieces(self) -> list:
        """Pieces without support fixed at zero (``free_pieces="drop"``)."""
        return list(self.partition.dropped_pieces)

    def __iter__(self) -> Iterator[LoadStep]:
        if self.linear:
            yield self._finish(LoadStep(1, 1, 1.0, *self._linear_solve(), linear=True))
            return
        s_prev = 0.0
        for k in range(1, self.count + 1):
            s = k / self.count
            yield self.solve_step(s, s_prev, k)
            s_prev = s

    def solve_step(self, s: float, s_prev: float, index: int = 1) -> LoadStep:
        """Equilibrium at load factor ``s`` from the current ``u`` (which holds load factor
        ``s_prev``): the step :meth:`__iter__` takes, for a caller that chooses the load
        factors itself (for example one that solves a load step again on a cut mesh, with
        ``s_prev == s``). A linear problem takes its one linear solve at ``s``.

        Raises
        ------
        ConvergenceError
            Naming the step (``index`` of ``count``).
        """
        if self.linear:
            return self._finish(LoadStep(index, self.count, s, *self._linear_solve(s),
                                         linear=True))
        try:
            u = self._predict(self.u, s_prev, s)
            u, st = newton(self.problem, u, self.partition.free, s, self.options,
                           self.timings, null_space=self.problem.null_space,
                           blocks=self.partition.blocks)
        except ConvergenceError as exc:
            raise ConvergenceError(f"load step {index}/{self.count}: {exc}",
                                   history=exc.history) from None
        self.u = u
        return self._finish(LoadStep(index, self.count, s, u, st, linear=False))

    def _finish(self, step: LoadStep) -> LoadStep:
        self.timings.total = time.perf_counter() - self._start + self.timings.setup
        return step

    def _linear_solve(self, s: float = 1.0) -> tuple[np.ndarray, NewtonStats]:
        prob, part, timings = self.problem, self.partition, self.timings
        opts = self.options
        u, free = self.u.copy(), part.free
        u[part.fixed] = s * part.values
        t0 = time.perf_counter()
        ev = prob.evaluation(u, s, tangent=True)
        timings.assembly += time.perf_counter() - t0
        g = ev.gradient
        r0 = float(np.linalg.norm(g[free]))
        reference = max(prob.load_norm(s, free), r0)
        # the one solve is the whole Newton iteration: it runs to the Newton tolerance
        rtol = min(opts.linear_rtol, opts.rtol * reference / r0) if r0 > 0 else opts.linear_rtol
        du, info = solve_linear(ev.tangent[free][:, free], -g[free], opts.linear_solver,
                                near_null=prob.null_space(free), rtol=rtol, blocks=part.blocks)
        timings.amg_setup += info.setup_time
        timings.solve += info.solve_time
        u[free] += du
        t0 = time.perf_counter()
        ev2 = prob.evaluation(u, s)
        timings.assembly += time.perf_counter() - t0
        st = NewtonStats(residuals=[r0, float(np.linalg.norm(ev2.gradient[free]))],
                         steps=[1.0], linear_iterations=[info.iterations],
                         reference=reference, converged=True,
                         floors=[residual_floor(ev, 0.0), residual_floor(
                             ev2, rounding_sensitivity(ev.tangent, u, free))],
                         decrements=[float(np.sqrt(abs(g[free] @ du)))])
        self.u = u
        return u, st

    def _predict(self, u: np.ndarray, s_prev: float, s: float) -> np.ndarray:
        """Start of a load step: move the constrained DOFs, with a linearized predictor for the
        free DOFs when prescribed values change (keeps J > 0 near moving boundaries)."""
        prob, part, opts, timings = self.problem, self.partition, self.options, self.timings
        fixed, values, free = part.fixed, part.values, part.free
        du_c = (s - s_prev) * values
        if not np.any(du_c):
            u = u.copy()
            u[fixed] = s * values
            return u
        t0 = time.perf_counter()
        _, g, K = prob.evaluate(u, s, tangent=True)
        timings.assembly += time.perf_counter() - t0
        rhs = -(g[free] + K[free][:, fixed] @ du_c)
        dx, info = solve_linear(K[free][:, free], rhs, opts.linear_solver,
                                near_null=prob.null_space(free), rtol=opts.linear_rtol,
                                blocks=part.blocks, accept=1e-3, cache=opts.amg_cache)
        timings.amg_setup += info.setup_time
        timings.solve += info.solve_time
        trial = u.copy()
        trial[fixed] = s * values
        for _ in range(30):
            cand = trial.copy()
            cand[free] = u[free] + dx
            if np.isfinite(prob.energy(cand, s)):
                return cand
            dx = 0.5 * dx
        if np.isfinite(prob.energy(trial, s)):
            return trial
        raise SolverError("load step moves prescribed DOFs so far that elements invert; "
                          "use more load steps")
