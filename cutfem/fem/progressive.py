"""Runs whose mesh is cut while they go: blades and fracture between time or load steps.

:func:`run_dynamic` advances a :class:`~cutfem.fem.Dynamics`; :func:`run_static` takes static
load steps. After every step the blades cut what they swept during it (in the deformed
configuration) and the fracture criterion is evaluated on the solved state (its cracks are cut in
the rest configuration). When the mesh changed, the problem is rebuilt on the new mesh by the
caller's ``make_problem(emb)`` (so every effect, boundary condition and material is re-applied to
the new elements) and the displacement (dynamics: also velocity and acceleration) is carried to
it node by node.

What happens after a crack
--------------------------
* **Static runs re-solve.** After a fracture evaluation cracked something, the same load step
  is solved again on the cracked mesh and the criterion evaluated again, until nothing more
  cracks (or ``max_rounds``). A quasi-static crack must be in equilibrium with the load that made
  it: stopping after one evaluation would let the result depend on the load-step size (a bar
  pulled in ten steps would take ten steps to break where it breaks at once).
* **Dynamic runs carry on.** The next time step starts from the cut state (u, v, a carried over)
  without re-solving the step the crack appeared in. The crack appeared at the end of the step;
  the stress waves it sends out and the energy it releases are the next steps' dynamics, and
  re-integrating the step with a crack that did not exist during it would be neither. How fast a
  crack can run is then bounded by the time step: at most ``max_cracks_per_step`` tetrahedra per
  step (choose ``dt`` so that ``h / dt`` is not below the crack speed you expect).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..cutting.blade import Blade, BladeTrack
from ..errors import ConvergenceError, CutfemError, SingularSystemError, SolverError
from .dynamics import Dynamics
from .fracture import SLIVER, Fracture
from .newton import NewtonOptions, Timings, newton


@dataclass
class StepRecord:
    """The state after one time or load step, handed to a run's callback (before the cuts
    that follow the step).

    Attributes
    ----------
    index : int
        Step number, from 1.
    time : float
        Time (dynamics) or load factor (static) at the end of the step.
    emb, problem
        The mesh and problem the step was solved on.
    u, v, a : ndarray
        Displacement, velocity and acceleration DOFs (v, a None in a static run).
    mass : ndarray or None
        Lumped mass per DOF (dynamics).
    round : int
        Static runs: 0 for the load step's first solve, k for its re-solve after k fracture
        rounds.
    """

    index: int
    time: float
    emb: object
    problem: object
    u: np.ndarray
    v: np.ndarray | None = None
    a: np.ndarray | None = None
    mass: np.ndarray | None = None
    round: int = 0


@dataclass
class ProgressiveResult:
    """Outcome of :func:`run_dynamic` or :func:`run_static`.

    Attributes
    ----------
    emb, problem
        Final mesh and problem.
    u, v, a : ndarray
        Final DOFs (v, a None for a static run).
    time : float
        Final time (dynamics) or load factor (static).
    blade_steps : list of (step, BladeStep)
    fracture_steps : list of (step, FractureStep)
        Only the evaluations that cracked something.
    seconds : dict
        ``blade`` (sweeping and cutting), ``fracture`` (criterion and cuts), ``stress`` (the
        criterion alone), ``rebuild`` (problems rebuilt after cuts), ``solve``.
    """

    emb: object
    problem: object
    u: np.ndarray
    v: np.ndarray | None
    a: np.ndarray | None
    time: float
    blade_steps: list = field(default_factory=list)
    fracture_steps: list = field(default_factory=list)
    seconds: dict = field(default_factory=lambda: dict.fromkeys(
        ("blade", "fracture", "stress", "rebuild", "solve"), 0.0))

    @property
    def counts(self) -> dict:
        """Blade steps, triangles swept, fracture events and evaluations that cracked."""
        return {"blade_steps": len(self.blade_steps),
                "triangles_swept": int(sum(b.triangles for _, b in self.blade_steps)),
                "fracture_events": int(sum(len(f.events) for _, f in self.fracture_steps)),
                "fracture_steps": len(self.fracture_steps)}


class _Cutter:
    """The cuts after a step: fracture on the solved state, then the blades' sweeps."""

    def __init__(self, blades: Sequence[Blade], fracture: Fracture | None,
                 result: ProgressiveResult):
        self.tracks = [BladeTrack(b) for b in blades]
        self.fracture = fracture
        self.result = result

    def after_step(self, step: int, emb, problem, u, t0: float, t1: float, blades: bool = True,
                   solve=None, load_factor: float = 1.0):
        """Apply the cuts; returns ``(new_emb, node_origin)`` with ``node_origin`` into
        ``emb``'s nodes, and the accepted solved state of an energy-release-rate trial."""
        res = self.result
        new, origin, solved = emb, np.arange(emb.n_nodes), None
        if self.fracture is not None:
            c0 = time.perf_counter()
            new, rec = self.fracture.step(emb, problem, u, solve=solve, load_factor=load_factor)
            res.seconds["fracture"] += time.perf_counter() - c0
            res.seconds["stress"] += rec.stress_seconds
            if rec.cracked:
                res.fracture_steps.append((step, rec))
                origin = new.node_origin
                solved = rec.solved
        if blades and self.tracks:
            x = problem.node_positions(u)[origin]
            moved = bool(np.any(problem.disc.node_displacements(u)))
            for track in self.tracks:
                c0 = time.perf_counter()
                cut, rec = track.step(new, t0, t1, positions=x if moved else None)
                res.seconds["blade"] += time.perf_counter() - c0
                res.blade_steps.append((step, rec))
                if cut is not new:
                    origin = origin[cut.node_origin]
                    x = x[cut.node_origin]
                    new, solved = cut, None
        return new, origin, solved


def carry(old, new, origin: np.ndarray, values: np.ndarray, order: int) -> np.ndarray:
    """A DOF vector of a problem on ``old`` carried to ``new``, whose node ``i`` came from node
    ``origin[i]`` of ``old`` (through one or several cuts). A P2 edge DOF takes the value of the
    old edge between the origins of its end nodes, or the mean of its two vertex values."""
    vals = np.asarray(values, float).reshape(-1, 3)
    nodes = vals[: old.n_nodes][origin]
    if order == 1:
        return nodes.ravel()
    n_old = old.n_nodes
    old_edges = np.sort(old.mesh.edges.T, axis=1)
    new_edges = np.sort(origin[new.mesh.edges.T], axis=1)
    key_old = old_edges[:, 0] * n_old + old_edges[:, 1]
    key_new = new_edges[:, 0] * n_old + new_edges[:, 1]
    order_old = np.argsort(key_old)
    pos = np.clip(np.searchsorted(key_old[order_old], key_new), 0, len(key_old) - 1)
    hit = key_old[order_old][pos] == key_new
    ne = len(new_edges)
    edge_vals = 0.5 * (nodes[new.mesh.edges[0]] + nodes[new.mesh.edges[1]])
    edge_vals[hit] = vals[n_old + order_old[pos[hit]]]
    return np.vstack([nodes, edge_vals.reshape(ne, 3)]).ravel()


def _check_finite(u, what: str, step: int) -> None:
    if not np.all(np.isfinite(u)):
        raise SolverError(f"step {step}: the {what} is not finite")


# --------------------------------------------------------------------------- dynamics


def run_dynamic(emb, make_problem: Callable, t_end: float, dt: float, scheme: str = "newmark",
                blades: Sequence[Blade] = (), fracture: Fracture | None = None,
                u0=None, v0=None, dynamics_options: dict | None = None,
                callback: Callable[[StepRecord], None] | None = None) -> ProgressiveResult:
    """Implicit dynamics with blades and fracture cutting the mesh between time steps.

    Parameters
    ----------
    emb : EmbeddedMesh
        The mesh at t = 0.
    make_problem : callable
        ``make_problem(emb) -> Problem``: the problem (material, effects, Dirichlet conditions)
        on a mesh; called at the start and after every step that changed the mesh.
    t_end, dt : float
        End time and time step (the last step is shortened to land on ``t_end``).
    scheme : ``"newmark"`` or ``"backward-euler"``
    blades : sequence of Blade
        Each cuts, after every step, the surface it swept during the step, placed against the
        deformed configuration at the end of the step.
    fracture : Fracture, optional
        Evaluated after every step (max-principal-stress only: the energy-release-rate
        criterion needs static re-solves).
    u0, v0 : ndarray, optional
        Initial displacement and velocity.
    dynamics_options : dict, optional
        Keyword arguments of :class:`Dynamics` (solver, rtol, max_iterations, ...).
    callback : callable, optional
        Called with a :class:`StepRecord` after every step.

    Returns
    -------
    ProgressiveResult
    """
    if not (dt > 0 and t_end > 0):
        raise CutfemError(f"run_dynamic: dt and t_end must be > 0, got {dt}, {t_end}")
    if fracture is not None and fracture.needs_solve:
        raise CutfemError("run_dynamic: the energy-release-rate criterion needs static load "
                          "steps (run_static); use max-principal-stress in dynamics")
    opts = dict(dynamics_options or {})
    res = ProgressiveResult(emb, None, None, None, None, 0.0)
    cutter = _Cutter(blades, fracture, res)
    t0 = time.perf_counter()
    problem = make_problem(emb)
    dyn = Dynamics(problem, scheme=scheme, u0=u0, v0=v0, **opts)
    res.seconds["rebuild"] += time.perf_counter() - t0
    eps = 1e-12 * max(1.0, abs(t_end))
    k = 0
    while dyn.state.t < t_end - eps:
        t_prev = dyn.state.t
        h = min(dt, t_end - t_prev)
        k += 1
        c0 = time.perf_counter()
        try:
            st = dyn.step(h)
        except ConvergenceError as exc:
            raise ConvergenceError(f"time step {k} (t = {t_prev + h:g}): {exc}",
                                   history=exc.history) from None
        res.seconds["solve"] += time.perf_counter() - c0
        _check_finite(st.u, "displacement", k)
        if callback is not None:
            callback(StepRecord(k, st.t, emb, problem, st.u, st.v, st.a, dyn.mass))
        new, origin, _ = cutter.after_step(k, emb, problem, st.u, t_prev, st.t)
        if new is emb:
            continue
        c0 = time.perf_counter()
        order = problem.disc.order
        u, v, a = (carry(emb, new, origin, f, order) for f in (st.u, st.v, st.a))
        emb, problem = new, make_problem(new)
        dyn = Dynamics(problem, scheme=scheme, u0=u, v0=v, **opts)
        dyn.state.a = _start_acceleration(dyn, a, new, scheme)
        dyn.state.t = st.t
        res.seconds["rebuild"] += time.perf_counter() - c0
    st = dyn.state
    res.emb, res.problem, res.u, res.v, res.a, res.time = emb, problem, st.u, st.v, st.a, st.t
    return res


def _start_acceleration(dyn, carried: np.ndarray, emb, scheme: str) -> np.ndarray:
    """The acceleration a time step starts from after a cut.

    Newmark conserves energy only from an acceleration in equilibrium with the state
    (``M a = f(u)``), which :class:`Dynamics` computes on the new mesh; the old mesh's
    acceleration carried over is not (the cut faces no longer transmit the forces it balanced),
    and starting from it loses a few percent of the energy at every crack. Where a cut leaves a
    node almost no mass (a sliver of material: below ``MASS_SHARE`` of the mass of all the nodes
    split from the same original node) the equilibrium acceleration is huge and meaningless, and
    the carried value is kept. Backward Euler does not use the acceleration.
    """
    a = np.array(carried, dtype=float)
    if scheme == "newmark":
        m = dyn.mass.reshape(-1, 3)[:, 0]
        n = emb.n_nodes
        parent = np.asarray(emb.node_parent)
        total = np.bincount(parent, weights=m[:n], minlength=int(parent.max()) + 1)[parent]
        share = np.ones(len(m))
        share[:n] = m[:n] / np.where(total > 0, total, 1.0)
        ok = np.repeat(share >= MASS_SHARE, 3)
        a[ok] = dyn.state.a[ok]
    a[dyn.fixed] = 0.0
    return a


#: A node keeps its carried acceleration after a cut when its mass is below this fraction of the
#: mass of its original node (summed over all the nodes split from it).
MASS_SHARE = 1e-3


# --------------------------------------------------------------------------- static


@dataclass
class _Partition:
    fixed: np.ndarray
    values: np.ndarray
    free: np.ndarray
    blocks: bool


def _partition(problem) -> _Partition:
    """Constrained and free DOFs after the support check of the pieces; a piece without support
    is an error unless it is a sliver (below ``SLIVER`` of the material volume: cut off by the
    rounding of crack vertices), which is held in place."""
    fixed, values = problem.constraints()
    report = problem.support(fixed)
    if report.unsupported:
        emb = problem.emb
        vol = np.bincount(emb.pieces, weights=emb.material_volume, minlength=emb.n_pieces)
        big = [p for p in report.unsupported if vol[p] >= SLIVER * vol.sum()]
        if big:
            raise SingularSystemError(report.message(), pieces=report.unsupported)
        nodes = np.flatnonzero(np.isin(report.dof_piece, report.unsupported))
        allv = np.full(problem.n_dofs, np.nan)
        allv[fixed] = values
        allv[(3 * nodes[:, None] + np.arange(3)).ravel()] = 0.0
        fixed = np.flatnonzero(~np.isnan(allv))
        values = allv[fixed]
    is_free = np.ones(problem.n_dofs, dtype=bool)
    is_free[fixed] = False
    blocks = bool(np.all(is_free.reshape(-1, 3).all(axis=1)
                         == is_free.reshape(-1, 3).any(axis=1)))
    return _Partition(fixed, values, np.flatnonzero(is_free), blocks)


def _advance(problem, u, s_prev: float, s: float, opts: NewtonOptions, timings: Timings,
             step: int, halvings: int = 6) -> np.ndarray:
    """Equilibrium at load factor ``s`` from ``u`` (at ``s_prev``): the prescribed DOFs move to
    their values at ``s`` and Newton solves for the others. A failed step is cut back: the
    increment is halved (at most ``halvings`` times) and taken in two."""
    part = _partition(problem)
    try:
        trial = np.array(u, dtype=float)
        trial[part.fixed] = s * part.values
        out, _ = newton(problem, trial, part.free, s, opts, timings,
                        null_space=problem.null_space, blocks=part.blocks)
        return out
    except (ConvergenceError, SolverError) as exc:
        if halvings == 0 or s == s_prev:
            raise ConvergenceError(f"load step {step} (load factor {s:g}): {exc}; cutting the "
                                   "step back did not help", history=getattr(exc, "history",
                                                                             [])) from None
        mid = 0.5 * (s_prev + s)
        u_mid = _advance(problem, u, s_prev, mid, opts, timings, step, halvings - 1)
        return _advance(problem, u_mid, mid, s, opts, timings, step, halvings - 1)


def run_static(emb, make_problem: Callable, load_steps: int, fracture: Fracture | None = None,
               blades: Sequence[Blade] = (), solver: str = "auto", rtol: float = 1e-8,
               max_iterations: int = 30, linear_rtol: float = 1e-8, max_rounds: int = 100,
               callback: Callable[[StepRecord], None] | None = None) -> ProgressiveResult:
    """Static load steps with fracture (and blades, whose time is the load factor) cutting the
    mesh between them.

    Every load step ``k`` applies the fraction ``k / load_steps`` of the loads and prescribed
    displacements of ``make_problem(emb)``. After its solve the cuts are made; when something
    cracked, the step is solved again on the new mesh and the criterion evaluated again (at most
    ``max_rounds`` times: a crack still growing then is reported in the result's last fracture
    step and the run goes on with the next load step).

    Parameters
    ----------
    emb : EmbeddedMesh
    make_problem : callable
        ``make_problem(emb) -> Problem`` at the full load.
    load_steps : int
    fracture : Fracture, optional
    blades : sequence of Blade
        Swept from load factor ``(k - 1) / n`` to ``k / n`` in step ``k``.
    solver, rtol, max_iterations, linear_rtol
        Linear solver and Newton options (see :meth:`Problem.solve`).
    max_rounds : int
    callback : callable, optional
        Called with a :class:`StepRecord` after every solve (``round`` counts the re-solves).

    Returns
    -------
    ProgressiveResult
    """
    n = int(load_steps)
    if n < 1:
        raise CutfemError(f"run_static: load_steps must be >= 1, got {load_steps}")
    res = ProgressiveResult(emb, None, None, None, None, 0.0)
    cutter = _Cutter(blades, fracture, res)
    opts = NewtonOptions(rtol=rtol, max_iterations=max_iterations, linear_solver=solver,
                         linear_rtol=linear_rtol)
    timings = Timings()
    c0 = time.perf_counter()
    problem = make_problem(emb)
    res.seconds["rebuild"] += time.perf_counter() - c0
    u = np.zeros(problem.n_dofs)
    s_prev = 0.0
    for k in range(1, n + 1):
        s = k / n
        c0 = time.perf_counter()
        u = _advance(problem, u, s_prev, s, opts, timings, k)
        res.seconds["solve"] += time.perf_counter() - c0
        _check_finite(u, "displacement", k)
        for rnd in range(max_rounds + 1):
            if callback is not None:
                callback(StepRecord(k, s, emb, problem, u, round=rnd))
            if rnd == max_rounds:
                break

            def solve(trial_emb, s=s, u=u, emb=emb, problem=problem, k=k):
                p2 = make_problem(trial_emb)
                u2 = carry(emb, trial_emb, trial_emb.node_origin, u, problem.disc.order)
                return p2, _advance(p2, u2, s, s, opts, timings, k)

            new, origin, solved = cutter.after_step(k, emb, problem, u, s_prev, s,
                                                    blades=rnd == 0, solve=solve, load_factor=s)
            if new is emb:
                break
            c0 = time.perf_counter()
            if solved is not None:
                problem, u = solved
            else:
                u = carry(emb, new, origin, u, problem.disc.order)
                problem = make_problem(new)
                res.seconds["rebuild"] += time.perf_counter() - c0
                c0 = time.perf_counter()
                u = _advance(problem, u, s, s, opts, timings, k)
                res.seconds["solve"] += time.perf_counter() - c0
            emb = new
            _check_finite(u, "displacement", k)
        s_prev = s
    res.emb, res.problem, res.u, res.time = emb, problem, u, 1.0
    return res


__all__ = ["ProgressiveResult", "StepRecord", "carry", "run_dynamic", "run_static"]
