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
from ..cutting.checks import check_invariants
from ..errors import ConvergenceError, CutError, CutfemError, SingularSystemError, SolverError
from .dynamics import Dynamics
from .fracture import SLIVER, Fracture
from .transfer import transfer_dofs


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
    final : bool
        Static runs: True for the load step's last solve (after it nothing more cracked, or
        the rounds ran out); dynamics: always True.
    stats : NewtonStats or None
        Static runs: the solve's Newton history.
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
    final: bool = True
    stats: object = None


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
        criterion alone), ``rebuild`` (problems rebuilt after cuts), ``solve``, ``check`` (the
        invariant checks).
    checks : dict
        How many meshes cut by ``fracture`` and by a ``blade`` had their exact invariants
        checked (``check=True``; every one passed, or the run stopped).
    dropped_pieces : list
        Static runs: pieces of the final mesh fixed at zero for lack of support.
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
        ("blade", "fracture", "stress", "rebuild", "solve", "check"), 0.0))
    checks: dict = field(default_factory=lambda: {"fracture": 0, "blade": 0})
    dropped_pieces: list = field(default_factory=list)

    @property
    def counts(self) -> dict:
        """Blade steps, triangles swept, fracture events and evaluations that cracked."""
        return {"blade_steps": len(self.blade_steps),
                "triangles_swept": int(sum(b.triangles for _, b in self.blade_steps)),
                "fracture_events": int(sum(len(f.events) for _, f in self.fracture_steps)),
                "fracture_steps": len(self.fracture_steps)}


class StepCuts:
    """The cuts after a step: fracture on the solved state, then the blades' sweeps.

    The one implementation of what happens between two steps, shared by :func:`run_dynamic`,
    :func:`run_static` and the scene runner; ``result`` collects the records and timings.
    With ``check_fracture`` / ``check_blades`` every mesh the fracture / a blade cut is checked
    with :func:`cutfem.cutting.checks.check_invariants` (exact, a pass over the whole mesh) and
    a violation stops the run with a :class:`~cutfem.errors.CutError` naming the step.
    """

    def __init__(self, blades: Sequence[Blade], fracture: Fracture | None,
                 result: ProgressiveResult, stitch: float | None = None,
                 check_fracture: bool = False, check_blades: bool = False):
        self.tracks = [BladeTrack(b, stitch=stitch) for b in blades]
        self.fracture = fracture
        self.result = result
        self.check = {"fracture": bool(check_fracture), "blade": bool(check_blades)}

    def _checked(self, step: int, emb, what: str):
        """``emb`` after the exact invariants were checked (when asked for ``what``)."""
        if not self.check[what]:
            return emb
        c0 = time.perf_counter()
        problems = check_invariants(emb)
        self.result.seconds["check"] += time.perf_counter() - c0
        self.result.checks[what] += 1
        if problems:
            raise CutError(f"step {step}: the mesh the {what} cut breaks its exact invariants "
                           f"({len(problems)} violations): {'; '.join(problems[:3])}")
        return emb

    def after_step(self, step: int, emb, problem, u, t0: float, t1: float, blades: bool = True,
                   solve=None, load_factor: float = 1.0):
        """Apply the cuts. Returns the meshes made, each cut from the one before (``emb``
        first; just ``[emb]`` when nothing was cut), and the accepted solved state of an
        energy-release-rate trial (or None)."""
        res = self.result
        chain, solved = [emb], None
        if self.fracture is not None:
            c0 = time.perf_counter()
            new, rec = self.fracture.step(emb, problem, u, solve=solve, load_factor=load_factor)
            res.seconds["fracture"] += time.perf_counter() - c0
            res.seconds["stress"] += rec.stress_seconds
            if rec.cracked:
                res.fracture_steps.append((step, rec))
                chain.append(self._checked(step, new, "fracture"))
                solved = rec.solved
        if blades and self.tracks:
            x = problem.node_positions(u)
            for b in chain[1:]:
                x = x[b.node_origin]
            moved = bool(np.any(problem.disc.node_displacements(u)))
            for track in self.tracks:
                c0 = time.perf_counter()
                cut, rec = track.step(chain[-1], t0, t1, positions=x if moved else None)
                res.seconds["blade"] += time.perf_counter() - c0
                res.blade_steps.append((step, rec))
                if cut is not chain[-1]:
                    x = x[cut.node_origin]
                    chain.append(self._checked(step, cut, "blade"))
                    solved = None
        return chain, solved


def carry(chain: list, values: np.ndarray, order: int) -> np.ndarray:
    """A DOF vector of a problem on ``chain[0]`` carried along a chain of cut meshes (each cut
    from the one before) to ``chain[-1]`` (:func:`cutfem.fem.transfer.transfer_dofs`)."""
    out = np.asarray(values, float)
    for old, new in zip(chain, chain[1:], strict=False):
        out = transfer_dofs(old, new, out, order)
    return out


def _check_finite(u, what: str, step: int) -> None:
    if not np.all(np.isfinite(u)):
        raise SolverError(f"step {step}: the {what} is not finite")


# --------------------------------------------------------------------------- dynamics


def run_dynamic(emb, make_problem: Callable, t_end: float, dt: float, scheme: str = "newmark",
                blades: Sequence[Blade] = (), fracture: Fracture | None = None,
                u0=None, v0=None, dynamics_options: dict | None = None,
                callback: Callable[[StepRecord], None] | None = None,
                stitch: float | None = None, check: bool = False) -> ProgressiveResult:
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
    stitch : float, optional
        Width of the stitch that joins the strips of two steps on a moving body, relative to
        the element size (:class:`~cutfem.cutting.blade.BladeTrack`), for every blade; None:
        each blade's own (``Blade.stitch``, default :data:`~cutfem.cutting.blade.STITCH`).
    check : bool
        Check the exact invariants of every mesh cut between steps (:class:`StepCuts`); a
        violation raises :class:`~cutfem.errors.CutError`. A pass over the whole mesh each time.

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
    cutter = StepCuts(blades, fracture, res, stitch=stitch, check_fracture=check,
                      check_blades=check)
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
        chain, _ = cutter.after_step(k, emb, problem, st.u, t_prev, st.t)
        if len(chain) == 1:
            continue
        c0 = time.perf_counter()
        order, new = problem.disc.order, chain[-1]
        u, v, a = (carry(chain, f, order) for f in (st.u, st.v, st.a))
        emb, problem = new, make_problem(new)
        dyn = Dynamics(problem, scheme=scheme, u0=u, v0=v, **opts)
        dyn.state.a = start_acceleration(dyn, a, new, scheme)
        dyn.state.t = st.t
        res.seconds["rebuild"] += time.perf_counter() - c0
    st = dyn.state
    res.emb, res.problem, res.u, res.v, res.a, res.time = emb, problem, st.u, st.v, st.a, st.t
    return res


def start_acceleration(dyn, carried: np.ndarray, emb, scheme: str) -> np.ndarray:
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


def _load_steps(problem, n: int, u, opts: dict):
    """``problem.load_steps`` from ``u``; a piece without support is an error unless it is a
    sliver (below ``SLIVER`` of the material volume: cut off by the rounding of crack
    vertices), which is held in place."""
    try:
        return problem.load_steps(n, u0=u, **opts)
    except SingularSystemError as exc:
        emb = problem.emb
        vol = np.bincount(emb.pieces, weights=emb.material_volume, minlength=emb.n_pieces)
        if not exc.pieces or any(vol[p] >= SLIVER * vol.sum() for p in exc.pieces):
            raise
        return problem.load_steps(n, u0=u, **{**opts, "free_pieces": "drop"})


def _advance(steps, s_prev: float, s: float, index: int, halvings: int = 6) -> np.ndarray:
    """Equilibrium at load factor ``s`` from ``steps.u`` (at ``s_prev``); returns the
    :class:`~cutfem.fem.stepping.LoadStep`. A step that does not converge is cut back: the
    increment is halved (at most ``halvings`` times) and taken in two."""
    start = steps.u.copy()
    try:
        return steps.solve_step(s, s_prev, index)
    except (ConvergenceError, SolverError) as exc:
        if halvings == 0 or s == s_prev or steps.linear:
            raise ConvergenceError(f"{exc}; cutting the step back (to {s - s_prev:.3g} of the "
                                   "load) did not help",
                                   history=getattr(exc, "history", [])) from None
        steps.u = start
        mid = 0.5 * (s_prev + s)
        _advance(steps, s_prev, mid, index, halvings - 1)
        return _advance(steps, mid, s, index, halvings - 1)


def run_static(emb, make_problem: Callable, load_steps: int, fracture: Fracture | None = None,
               blades: Sequence[Blade] = (), solver: str = "auto", rtol: float = 1e-8,
               max_iterations: int = 30, linear_rtol: float = 1e-8, max_rounds: int = 100,
               callback: Callable[[StepRecord], None] | None = None,
               problem=None, free_pieces: str = "error",
               stitch: float | None = None, check: bool = False) -> ProgressiveResult:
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
        Fracture evaluations per load step (each that cracks something is followed by a
        re-solve).
    callback : callable, optional
        Called with a :class:`StepRecord` after every solve and the fracture evaluation that
        follows it (``round`` counts the re-solves; ``final`` marks a load step's last state).
    problem : Problem, optional
        ``make_problem(emb)`` when the caller has built it already.
    free_pieces : ``"error"`` or ``"drop"``
        A piece without support (see :meth:`Problem.solve`); slivers cut off by the rounding of
        crack vertices are held in place either way.
    stitch : float, optional
        The blades' stitch (see :func:`run_dynamic`).
    check : bool
        Check the invariants of every cut mesh (see :func:`run_dynamic`).

    Returns
    -------
    ProgressiveResult
    """
    n = int(load_steps)
    if n < 1:
        raise CutfemError(f"run_static: load_steps must be >= 1, got {load_steps}")
    res = ProgressiveResult(emb, None, None, None, None, 0.0)
    cutter = StepCuts(blades, fracture, res, stitch=stitch, check_fracture=check,
                      check_blades=check)
    opts = dict(solver=solver, rtol=rtol, max_iterations=max_iterations,
                linear_rtol=linear_rtol, free_pieces=free_pieces)
    c0 = time.perf_counter()
    problem = make_problem(emb) if problem is None else problem
    steps = _load_steps(problem, n, None, opts)
    res.seconds["rebuild"] += time.perf_counter() - c0
    u = steps.u
    s_prev = 0.0
    for k in range(1, n + 1):
        s = k / n
        c0 = time.perf_counter()
        step = _advance(steps, s_prev, s, k)
        u = step.u
        res.seconds["solve"] += time.perf_counter() - c0
        _check_finite(u, "displacement", k)
        for rnd in range(max_rounds + 1):
            if rnd == max_rounds:
                if callback is not None:
                    callback(StepRecord(k, s, emb, problem, u, round=rnd, stats=step.stats))
                break

            def solve(trial_emb, s=s, u=u, emb=emb, problem=problem, k=k):
                p2 = make_problem(trial_emb)
                st2 = _load_steps(p2, n, carry([emb, trial_emb], u, problem.disc.order), opts)
                return p2, _advance(st2, s, s, k)

            chain, solved = cutter.after_step(k, emb, problem, u, s_prev, s, blades=rnd == 0,
                                              solve=solve, load_factor=s)
            if callback is not None:
                callback(StepRecord(k, s, emb, problem, u, round=rnd, final=len(chain) == 1,
                                    stats=step.stats))
            if len(chain) == 1:
                break
            c0 = time.perf_counter()
            if solved is not None:
                problem, step = solved
                steps = _load_steps(problem, n, step.u, opts)
            else:
                problem = make_problem(chain[-1])
                steps = _load_steps(problem, n, carry(chain, u, problem.disc.order), opts)
                res.seconds["rebuild"] += time.perf_counter() - c0
                c0 = time.perf_counter()
                step = _advance(steps, s, s, k)
                res.seconds["solve"] += time.perf_counter() - c0
            u = step.u
            emb = chain[-1]
            _check_finite(u, "displacement", k)
        s_prev = s
    res.emb, res.problem, res.u, res.time = emb, problem, u, 1.0
    res.dropped_pieces = steps.dropped_pieces
    return res


__all__ = ["MASS_SHARE", "ProgressiveResult", "StepCuts", "StepRecord", "carry", "run_dynamic",
           "run_static", "start_acceleration"]
