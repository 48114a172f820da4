"""Implicit dynamics with lumped mass: Newmark (average acceleration) or backward Euler.

Each step minimizes the incremental potential

    Pi(u) + 1 / (2 beta dt^2) (u - u_pred)^T M (u - u_pred)

with Newton (Newmark: ``u_pred = u + dt v + dt^2 (1/2 - beta) a``, beta = 1/4, gamma = 1/2;
backward Euler: ``u_pred = u + dt v`` with beta = 1 in the formula). The mass keeps every piece
well posed, so no support check is made. With ``lumped_gravity`` (the default) gravity is
``M g``, so a free piece falls rigidly (exactly, for Newmark) also with P2's HRZ mass.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import CutfemError
from .assembly import Evaluation
from .loads import Gravity, LoadTerm, component_vector
from .newton import NewtonOptions, Timings, newton
from .pieces import piece_labels
from .problem import Problem


@dataclass
class DynamicState:
    """Time, displacement, velocity and acceleration DOFs."""

    t: float
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray


@dataclass
class DynamicsLog:
    """Per-step record: times, Newton iterations, residual histories, timings, and the
    whole :class:`~cutfem.fem.newton.NewtonStats` of every step."""

    times: list = field(default_factory=list)
    iterations: list = field(default_factory=list)
    residuals: list = field(default_factory=list)
    timings: Timings = field(default_factory=Timings)
    stats: list = field(default_factory=list)


class _StepSystem:
    """The incremental potential of one time step, in the protocol of
    :func:`~cutfem.fem.newton.newton`."""

    def __init__(self, dyn: Dynamics, u_pred: np.ndarray, c: float):
        self.dyn, self.u_pred, self.c = dyn, u_pred, c
        self.is_linear = dyn.problem.is_linear

    def evaluation(self, u, s=1.0, tangent=False) -> Evaluation:
        ev = self.dyn.problem.evaluation(u, 1.0, tangent=tangent)
        if not np.isfinite(ev.energy):
            return ev
        corr = self.dyn._gravity_correction
        d = u - self.u_pred
        md = self.dyn.mass * d
        ev.energy += 0.5 * self.c * float(np.dot(md, d)) - float(corr @ u)
        ev.gradient = ev.gradient + self.c * md - corr
        # d = u - u_pred is rounded at the size of u and u_pred: the mass term's round-off
        size = np.abs(u) + np.abs(self.u_pred)
        ev.energy_scale += (0.5 * self.c * float(np.dot(np.abs(md), np.abs(d)))
                            + self.c * float(np.dot(np.abs(md), size))
                            + float(np.linalg.norm(corr) * np.linalg.norm(u)))
        ev.gradient_scale += (self.c * float(np.linalg.norm(self.dyn.mass * size))
                              + float(np.linalg.norm(corr)))
        if tangent:
            ev.tangent = ev.tangent + self.dyn._mass_matrix(self.c)
        return ev

    def evaluate(self, u, s=1.0, tangent=True):
        ev = self.evaluation(u, s, tangent=tangent)
        return ev.energy, ev.gradient, ev.tangent

    def tangent(self, u, s=1.0):
        return self.dyn.problem.tangent(u, 1.0) + self.dyn._mass_matrix(self.c)

    def energy(self, u, s=1.0):
        E = self.dyn.problem.energy(u, 1.0)
        d = u - self.u_pred
        return E + self.dyn._extra_energy(u) + 0.5 * self.c * float(np.dot(self.dyn.mass * d, d))

    #: The reference force of the step does not include the residual at Newton's start: that
    #: depends on which start was taken (the previous displacement leaves the whole inertial
    #: change of the step in it), and the tolerance must not.
    reference_includes_start = False

    def load_norm(self, s, free):
        """The forces of the step: the external load and the inertia ``M a`` at its start."""
        load = (self.dyn.problem.load_vector(1.0) - self.dyn._extra_gradient())[free]
        inertia = (self.dyn.mass * self.dyn.state.a)[free]
        return max(float(np.linalg.norm(load)), float(np.linalg.norm(inertia)))


class Dynamics:
    """Implicit time integration of a :class:`Problem`.

    Parameters
    ----------
    problem : Problem
        Material, effects and Dirichlet conditions (prescribed values are held constant).
    scheme : ``"newmark"`` or ``"backward-euler"``
    u0, v0 : ndarray (n_dofs,), optional
        Initial displacement and velocity (default zero).
    lumped_gravity : bool
        Replace the consistent gravity load by ``M g``.
    solver : linear solver name (see :func:`cutfem.fem.linsolve.solve_linear`)
    """

    def __init__(self, problem: Problem, scheme: str = "newmark", u0=None, v0=None,
                 lumped_gravity: bool = True, solver: str = "auto", rtol: float = 1e-8,
                 max_iterations: int = 30):
        if scheme not in ("newmark", "backward-euler"):
            raise CutfemError(f"scheme must be 'newmark' or 'backward-euler', got {scheme!r}")
        self.problem = problem
        self.scheme = scheme
        self.opts = NewtonOptions(rtol=rtol, linear_solver=solver,
                                  max_iterations=max_iterations)
        n = problem.n_dofs
        self.mass = problem.lumped_mass()
        fixed, values = problem.constraints()
        self.fixed, self.values = fixed, values
        is_free = np.ones(n, dtype=bool)
        is_free[fixed] = False
        self.free = np.flatnonzero(is_free)
        self.blocks = problem.block_size(is_free)
        # gravity: consistent (in problem.terms) or lumped (M g, replacing it)
        self._gravity_correction = np.zeros(n)
        if lumped_gravity:
            for eff, term in zip(problem.effects, problem.terms, strict=True):
                if isinstance(eff, Gravity) and isinstance(term, LoadTerm):
                    m = problem.disc.components
                    g = component_vector(eff.acceleration, m, "gravity: acceleration")
                    rho = problem.material.density if eff.density is None else eff.density
                    lumped = self.mass * np.tile(g, n // m) * (rho / problem.material.density
                                                               if problem.material.density
                                                               else 1.0)
                    self._gravity_correction += lumped - term.f
        u = np.zeros(n) if u0 is None else np.array(u0, float)
        u[fixed] = values
        v = np.zeros(n) if v0 is None else np.array(v0, float)
        v[fixed] = 0.0
        self.state = DynamicState(0.0, u, v, np.zeros(n))
        self.log = DynamicsLog()
        self._piece_of_dof = self._labels = None
        self._n_pieces = 0
        if scheme == "newmark":
            _, g, _ = problem.evaluate(u, 1.0, tangent=False)
            g = g + self._extra_gradient()
            a = np.zeros(n)
            pos = self.mass > 0
            a[pos] = -g[pos] / self.mass[pos]
            a[fixed] = 0.0
            self.state.a = a

    def _extra_energy(self, u):
        return -float(self._gravity_correction @ u)

    def _extra_gradient(self):
        return -self._gravity_correction

    def _mass_matrix(self, c):
        return sp.diags(c * self.mass, format="csr")

    def step(self, dt: float) -> DynamicState:
        """Advance by ``dt``; returns the new state."""
        if not dt > 0:
            raise CutfemError(f"dt must be > 0, got {dt}")
        st = self.state
        if self.scheme == "newmark":
            beta, gamma = 0.25, 0.5
            u_pred = st.u + dt * st.v + dt * dt * (0.5 - beta) * st.a
        else:
            beta = 1.0
            u_pred = st.u + dt * st.v
        c = 1.0 / (beta * dt * dt)
        system = _StepSystem(self, u_pred, c)
        u0 = self._start(system, st.u, u_pred)
        p = self.problem
        u, stats = newton(system, u0, self.free, 1.0, self.opts, self.log.timings,
                          null_space=p.null_space, blocks=self.blocks)
        if self.scheme == "newmark":
            a = c * (u - u_pred)
            v = st.v + dt * ((1 - gamma) * st.a + gamma * a)
        else:
            v = (u - st.u) / dt
            a = (v - st.v) / dt
        a[self.fixed] = 0.0
        v[self.fixed] = 0.0
        self.state = DynamicState(st.t + dt, u, v, a)
        self.log.times.append(self.state.t)
        self.log.iterations.append(stats.iterations)
        self.log.residuals.append(stats.residuals)
        self.log.stats.append(stats)
        return self.state

    def _start(self, system: _StepSystem, u_prev: np.ndarray, u_pred: np.ndarray
               ) -> np.ndarray:
        """Newton's starting point: per piece, the previous displacement or the predictor,
        whichever gives the piece the lower incremental potential (the one closer to the
        solution in the energy norm of the step, where ``Pi(u) - Pi(u*) ~ |u - u*|^2 / 2``).

        The predictor extrapolates the last acceleration over the step. In a stiff, light
        part (a time step far above the periods of its highest modes, as with steel or
        aluminium under gravity) that acceleration is the start-up transient of a few surface
        nodes, and the extrapolation strains them by percent where the solution moves by
        microstrains: from the previous displacement Newton converges in one or two
        iterations instead of six to eight. A piece in free flight is met exactly by the
        predictor. The choice is made per piece because both occur in one cut body; with
        terms that couple pieces (springs) it is made for the whole body.
        """
        cands = []
        for cand in (u_prev, u_pred):
            u0 = cand.copy()
            u0[self.fixed] = self.values
            cands.append(u0)
        dof_piece = self._dof_piece()
        if dof_piece is None:
            energies = [system.energy(u0, 1.0) for u0 in cands]
            return cands[int(np.argmin(energies))]
        per_piece = np.array([self._piece_potential(system, u0) for u0 in cands])
        take_pred = per_piece[1] < per_piece[0]                    # ties keep u_prev
        out = cands[0].copy()
        pick = take_pred[dof_piece]
        out[pick] = cands[1][pick]
        return out

    def _dof_piece(self) -> np.ndarray | None:
        """Piece of every vector DOF, or None when a term couples pieces."""
        p = self.problem
        if any(not isinstance(t, LoadTerm) for t in p.terms):
            return None
        if self._piece_of_dof is None:
            self._labels = labels = piece_labels(p.emb)
            scalar = np.zeros(p.disc.n_scalar, dtype=np.int64)
            scalar[p.disc.element_dofs] = labels[:, None]
            self._piece_of_dof = np.repeat(scalar, p.disc.components)
            self._n_pieces = int(labels.max()) + 1 if len(labels) else 0
        return self._piece_of_dof

    def _piece_potential(self, system: _StepSystem, u: np.ndarray) -> np.ndarray:
        """The incremental potential of the step split over the pieces (``inf`` for a piece
        with an inadmissible element)."""
        p = self.problem
        n = self._n_pieces
        elastic = np.bincount(self._labels, weights=p.elastic.element_energies(u), minlength=n)
        f = p.load_vector(1.0) + self._gravity_correction
        d = u - system.u_pred
        per_dof = 0.5 * system.c * self.mass * d * d - f * u
        return elastic + np.bincount(self._piece_of_dof, weights=per_dof, minlength=n)

    def run(self, t_end: float, dt: float,
            callback: Callable[[DynamicState], None] | None = None) -> DynamicState:
        """Step until ``t_end`` (the last step is shortened to land on it)."""
        t0 = time.perf_counter()
        while self.state.t < t_end - 1e-12 * max(1.0, abs(t_end)):
            h = min(dt, t_end - self.state.t)
            self.step(h)
            if callback is not None:
                callback(self.state)
        self.log.timings.total += time.perf_counter() - t0
        return self.state

    def kinetic_energy(self) -> float:
        v = self.state.v
        return 0.5 * float(np.dot(self.mass * v, v))


def solve_dynamic(problem: Problem, t_end: float, dt: float, scheme: str = "newmark",
                  callback: Callable[[DynamicState], None] | None = None,
                  **kwargs) -> Dynamics:
    """Run a :class:`Dynamics` of ``problem`` to ``t_end``; returns the integrator."""
    dyn = Dynamics(problem, scheme=scheme, **kwargs)
    dyn.run(t_end, dt, callback)
    return dyn
