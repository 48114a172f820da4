"""Running a scene: mesh, cuts, the problem with the scene's effects, solve, outputs.

:class:`Scene` is the Python entry point (``cutfem run`` uses it)::

    scene = Scene.from_toml("docs/examples/fig4_sticks.toml")
    result = scene.run(out="results/fig4", progress="quiet")
    result.summary["counts"]["pieces"]          # 289

A run does only what the scene names (see :mod:`cutfem.scene.build`): no ``[time]`` is a
static solve without a mass matrix, a linear material with dead loads is one linear solve (no
Newton loop), and so on; ``summary.json`` lists what was built. ``[[cut]]`` entries with a
``time`` are applied during a dynamic run in the current deformed configuration, and the
displacement, velocity and acceleration are carried to the new mesh (paper, Figs. 3 and 8).
Everything is written into ``out`` atomically (``cutfem.io.atomic_output_dir``): a run that fails
leaves no half-written directory.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import (
    ConvergenceError,
    CutfemError,
    CutfemWarning,
    ResourceError,
    SceneError,
    SingularSystemError,
    SolverError,
)
from ..fem import transfer_dofs
from ..fem.newton import Timings
from ..fem.stepping import solver_timings
from ..io import atomic_output_dir, write_summary
from ..progress import Progress, as_progress
from .build import BuildLog, build_mesh, build_problem, cut_surface
from .diagnose import (
    explain_convergence,
    explain_singular,
    explain_solver_failure,
    idle_boundary_warnings,
)
from .frames import FrameWriter
from .schema import load_scene, validate_scene_dict
from .specs import SceneSpec
from .summary import run_summary

STAGES = ("mesh", "cut", "assemble", "solve", "output")


@dataclass
class SceneResult:
    """The outcome of :meth:`Scene.run`.

    Attributes
    ----------
    spec : SceneSpec
        The scene that was run.
    emb : EmbeddedMesh
        The final simulation mesh (after every cut, including progressive ones).
    problem : cutfem.fem.Problem
        The final problem (on ``emb``).
    u : ndarray (n_dofs,)
        Final displacement DOFs.
    v : ndarray (n_dofs,) or None
        Final velocity DOFs (dynamics only).
    displacement : ndarray (n_nodes, 3)
        Final displacement of the simulation nodes.
    fields : dict
        Final element fields (``stress``, ``von_mises``, ``strain_energy_density``).
    summary : dict
        The contents of ``summary.json``.
    out : Path or None
        The output directory (None when the run wrote no files).
    """

    spec: SceneSpec
    emb: Any
    problem: Any
    u: np.ndarray
    v: np.ndarray | None
    displacement: np.ndarray
    fields: dict
    summary: dict
    out: Path | None = None

    @property
    def effects(self) -> list[str]:
        """Names of the effects that were built."""
        return list(self.summary["effects"]["built"])


class Scene:
    """A simulation described by a scene (``docs/scene.md``).

    Parameters
    ----------
    spec : SceneSpec or mapping
        A validated scene, or the scene as nested dicts (validated here).
    base_dir : path, optional
        Directory against which relative file names of a dict scene are resolved (default:
        the current directory).

    Examples
    --------
    >>> from cutfem import Scene
    >>> scene = Scene({"mesh": {"box": {"size": [1, 1, 1], "cells": [1, 1, 1]}},
    ...                "material": {"E": 1.0, "nu": 0.3},
    ...                "boundary": [{"region": {"side": "x-"}}],
    ...                "load": [{"kind": "traction", "region": {"side": "x+"},
    ...                          "traction": [0.01, 0, 0]}]})
    >>> result = scene.run(progress="quiet")
    >>> result.effects
    ['elasticity', 'dirichlet', 'traction']
    """

    def __init__(self, spec: SceneSpec | Mapping[str, Any],
                 base_dir: str | os.PathLike | None = None):
        if isinstance(spec, SceneSpec):
            self.spec = spec
        elif isinstance(spec, Mapping):
            self.spec = validate_scene_dict(spec, base_dir=base_dir)
        else:
            raise SceneError(f"a Scene needs a SceneSpec or a dict, got {type(spec).__name__}")
        self.path: Path | None = None

    @classmethod
    def from_toml(cls, path: str | os.PathLike) -> Scene:
        """Load and validate a TOML scene file."""
        scene = cls(load_scene(path))
        scene.path = Path(path).resolve()
        return scene

    def run(self, out: str | os.PathLike | None = None,
            progress: Progress | str | bool | None = None) -> SceneResult:
        """Run the scene.

        Parameters
        ----------
        out : path, optional
            Output directory (``docs/outputs.md``), written atomically; its parent must exist.
            None: write no files (the summary is still returned).
        progress : Progress, ``"quiet"``, ``"normal"``, ``"verbose"`` or bool
            Progress bars (on a terminal only) and stage messages.

        Returns
        -------
        SceneResult

        Raises
        ------
        SceneError
            A region selects nothing, a surface file is malformed, a point is outside the mesh.
        CutfemError
            Any other failure (singular static system, Newton divergence...).
        """
        return _Run(self.spec, as_progress(progress), self.path).execute(out)


# --------------------------------------------------------------------------- the run


class _Stages:
    """Wall-clock seconds per stage."""

    def __init__(self):
        self.seconds = dict.fromkeys(STAGES, 0.0)

    @contextlib.contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] += time.perf_counter() - t0


class _Run:
    def __init__(self, spec: SceneSpec, progress: Progress, path: Path | None):
        self.spec = spec
        self.progress = progress
        self.path = path
        self.stages = _Stages()
        self.log = BuildLog()
        self.newton: list[dict] = []
        self.cuts: list[dict] = []
        self.probe_history: dict[str, list] = {p.name: [] for p in spec.probe}
        self.dropped: list[int] = []
        self.solver_timings: dict[str, float] = {}
        self.frames: FrameWriter | None = None
        self.history: list[tuple] = []              # (cut index, mesh before, mesh after)
        self.dyn = None
        self.dyn_timings = Timings()                # solver timings of every integrator
        self.setup_seconds = 0.0                    # problem setups of a dynamic run
        self.step_seconds = 0.0                     # wall clock of its time steps
        self.warnings: list[str] = []
        self.idle: list[str] = []                   # [[boundary]] entries that hold nothing
        self._probe_op = None

    # ------------------------------------------------------------------ driver
    def execute(self, out) -> SceneResult:
        t_start = time.perf_counter()
        ctx = atomic_output_dir(out) if out is not None else contextlib.nullcontext(None)
        with ctx as tmp:
            self.frames = None if tmp is None else FrameWriter(self.spec.output, Path(tmp))
            self._prepare()
            if self.spec.dynamic:
                self._dynamic()
            else:
                self._static()
            if self.frames is not None:
                with self.stages("output"):
                    self.frames.write_series()
            self.progress.message(f"effects built: {', '.join(self.log.built)}")
            summary = run_summary(self, time.perf_counter() - t_start)
            if tmp is not None:
                write_summary(Path(tmp) / "summary.json", summary)
        self.result.summary = summary
        self.result.out = None if out is None else Path(out)
        return self.result

    def _prepare(self) -> None:
        spec = self.spec
        msg = self.progress.message
        with self.stages("mesh"):
            from ..cutting.embedded import EmbeddedMesh

            mesh = build_mesh(spec)
            self.base_mesh = mesh
            emb = EmbeddedMesh(mesh)
        msg(f"mesh: {emb.n_elements} {'triangles' if emb.dim == 2 else 'tetrahedra'}, "
            f"{emb.n_nodes} nodes")
        self.bounds = (mesh.p.min(axis=1), mesh.p.max(axis=1))
        initial = [i for i, c in enumerate(spec.cut) if c.time is None]
        self.pending = sorted((i for i, c in enumerate(spec.cut) if c.time is not None),
                              key=lambda i: spec.cut[i].time)
        if initial:
            with self.progress.bar(len(initial), "cutting", unit="cut") as bar:
                for i in initial:
                    emb = self._apply_cut(emb, i, None, 0.0)
                    bar.update()
        self.emb = emb
        with self.stages("assemble"):
            self.problem = build_problem(spec, emb, self.log)
        msg(f"problem: {self.problem.n_dofs} DOFs, built {', '.join(self.log.built)}")
        if spec.probe:
            self._probes(self.problem)                 # a probe outside fails before the solve
            self.log.add("probe", len(spec.probe))
            msg(f"built probe ({len(spec.probe)} point(s))")
        self.idle = idle_boundary_warnings(spec, self.problem, self.bounds)

    def _warn(self, text: str) -> None:
        """A warning of the run: in the output (unless quiet) and in ``summary.json``."""
        self.warnings.append(text)
        self.progress.warning(text)

    def _apply_cut(self, emb, i: int, positions, t: float):
        spec = self.spec
        c = spec.cut[i]
        with self.stages("cut"):
            t0 = time.perf_counter()
            pts, tris = cut_surface(spec, i, self.bounds)
            try:
                if c.carve:
                    new = emb.carve((pts, tris))
                else:
                    new = emb.cut((pts, tris), positions=positions)
            except (SceneError, ResourceError):
                raise
            except CutfemError as exc:
                raise SceneError(f"{spec.source}: cut[{i}]: {exc}") from None
            elapsed = time.perf_counter() - t0
        kind = "carve" if c.carve else ("progressive_cut" if c.time is not None else "cut")
        self.log.add(kind)
        self.history.append((i, emb, new))
        self.cuts.append({"index": i, "kind": kind, "time": c.time, "applied_at": float(t),
                          "deformed": positions is not None, "triangles": int(len(tris)),
                          "seconds": elapsed, "elements": int(new.n_elements),
                          "nodes": int(new.n_nodes), "pieces": int(new.n_pieces)})
        self.progress.message(f"cut[{i}] ({kind}, {len(tris)} triangles): {new.n_elements} "
                              f"elements, {new.n_pieces} pieces, {elapsed:.2f} s")
        return new

    # ------------------------------------------------------------------ static
    def _static(self) -> None:
        """The load steps of :meth:`Problem.load_steps`, one frame per step."""
        spec, prob = self.spec, self.problem
        sv = spec.solver
        try:
            with self.stages("solve"), warnings.catch_warnings():
                warnings.simplefilter("ignore", CutfemWarning)   # said below, with the entry
                steps = prob.load_steps(sv.load_steps, solver=sv.linear,
                                        free_pieces=sv.free_pieces, rtol=sv.newton_tol,
                                        max_iterations=sv.max_newton, linear_rtol=sv.rtol)
        except SingularSystemError as exc:
            raise SingularSystemError(explain_singular(spec, exc, prob, self.history,
                                                       self.bounds),
                                      pieces=exc.pieces, free_modes=exc.free_modes,
                                      idle_conditions=exc.idle_conditions) from None
        for text in self.idle:
            self._warn(text)
        self.dropped = steps.dropped_pieces
        if steps.linear:
            self.progress.message("solve: linear (one linear solve, no Newton loop)")
        else:
            self.log.add("newton")
            self.progress.message(f"built newton ({steps.count} load step(s))")
        with self.progress.bar(steps.count, "load steps", unit="step") as bar:
            for step in self._timed_steps(steps):
                st = step.stats
                self._record_newton(step.index, step.load_factor, st, linear=step.linear)
                bar.update()
                bar.set_postfix_str(f"newton {st.iterations}")
                what = ("linear solve, " if step.linear else
                        f"{st.iterations} Newton iterations, ")
                self.progress.message(f"load step {step.index}/{step.count}: {what}"
                                      f"{sum(st.linear_iterations)} linear iterations, "
                                      f"residual {st.residuals[-1]:.3e}")
                self._frame(step.load_factor, step.u, None, last=step.last, step=step.index)
        self.solver_timings = steps.solver_timings
        u = steps.u
        self.result = SceneResult(spec, self.emb, prob, u, None, prob.disc.node_displacements(
            u).copy(), self._fields(prob, u), {})

    def _timed_steps(self, steps) -> Iterator:
        """The steps, each solved inside the ``solve`` stage; failures in the scene's terms."""
        it = iter(steps)
        while True:
            try:
                with self.stages("solve"):
                    step = next(it, None)
            except ConvergenceError as exc:
                raise ConvergenceError(explain_convergence(self.spec, exc, dynamic=False),
                                       history=exc.history) from None
            except SolverError as exc:
                raise SolverError(explain_solver_failure(self.spec, exc, dynamic=False)) \
                    from None
            if step is None:
                return
            yield step

    def _record_newton(self, step: int, t: float, st, linear: bool = False) -> None:
        self.newton.append({"step": step, "time": float(t), "iterations": int(st.iterations),
                            "residuals": [float(r) for r in st.residuals],
                            "converged": bool(st.converged), "linear": linear})

    # ------------------------------------------------------------------ dynamics
    def _dynamic(self) -> None:
        spec = self.spec
        ts = spec.time
        n_est = max(1, math.ceil(ts.t_end / ts.dt - 1e-9))
        for text in self.idle:
            self._warn(text)
        self.dyn = self._make_dynamics(self.problem, None, None, None, 0.0)
        eps = 1e-9 * ts.dt
        k = 0
        with self.progress.bar(n_est, "time steps", unit="step") as bar:
            while self.dyn.state.t < ts.t_end - eps:
                self._progressive_cuts(self.dyn.state.t + eps)
                t = self.dyn.state.t
                # steps on the grid k dt, landing also on t_end and on the cut times
                grid = (math.floor((t + eps) / ts.dt) + 1) * ts.dt        # the k dt grid
                targets = [ts.t_end, grid] + [spec.cut[i].time for i in self.pending
                                              if spec.cut[i].time > t + eps]
                dt = min(targets) - t
                if ts.t_end - (t + dt) <= eps:
                    dt = ts.t_end - t
                k += 1
                st = self._time_step(k, t, dt)
                res = self.dyn.log.residuals[-1]
                its = self.dyn.log.iterations[-1]
                self.newton.append({"step": k, "time": float(st.t), "iterations": int(its),
                                    "residuals": [float(r) for r in res], "converged": True,
                                    "linear": False})
                bar.update()
                bar.set_postfix_str(f"t={st.t:.4g} newton {its}")
                self.progress.message(f"time step {k}: t = {st.t:.6g}, dt = {dt:.4g}, {its} "
                                      "Newton iterations")
                last = st.t >= ts.t_end - eps
                if last:
                    self._progressive_cuts(ts.t_end + eps)        # cuts at t_end
                self._frame(self.dyn.state.t, self.dyn.state.u, self.dyn.state.v,
                            last=last, step=k)
        st = self.dyn.state
        self._add_dynamics_timings()
        t = solver_timings(self.dyn_timings, spec.solver.linear)
        t["setup"] = self.setup_seconds
        t["total"] = self.setup_seconds + self.step_seconds
        self.solver_timings = t
        self.result = SceneResult(spec, self.emb, self.problem, st.u, st.v,
                                  self.problem.disc.node_displacements(st.u).copy(),
                                  self._fields(self.problem, st.u), {})

    def _time_step(self, k: int, t: float, dt: float):
        """One time step of the current integrator, timed and with failures explained."""
        t0 = time.perf_counter()
        try:
            with self.stages("solve"):
                return self.dyn.step(dt)
        except ConvergenceError as exc:
            text = explain_convergence(self.spec, f"time step {k} (t = {t + dt:g}): {exc}",
                                       dynamic=True)
            raise ConvergenceError(text, history=exc.history) from None
        except SolverError as exc:
            raise SolverError(explain_solver_failure(self.spec, f"time step {k} (t = "
                                                     f"{t + dt:g}): {exc}", dynamic=True)) \
                from None
        finally:
            self.step_seconds += time.perf_counter() - t0

    def _add_dynamics_timings(self) -> None:
        """Add the solver timings of the current integrator to the run's (one per mesh)."""
        for key, value in self.dyn.log.timings.as_dict().items():
            setattr(self.dyn_timings, key, getattr(self.dyn_timings, key) + value)

    def _make_dynamics(self, prob, u0, v0, a0, t: float):
        from ..fem import Dynamics

        sv = self.spec.solver
        if self.dyn is not None:
            self._add_dynamics_timings()
        with self.stages("assemble"):
            dyn = Dynamics(prob, scheme=self.spec.time.scheme, u0=u0, v0=v0,
                           solver=sv.linear, rtol=sv.newton_tol, max_iterations=sv.max_newton)
        dyn.opts.linear_rtol = sv.rtol
        self.setup_seconds += prob.setup_time
        self.log.add("mass")
        self.progress.message(f"built mass (lumped, {prob.n_dofs} DOFs) and newton "
                              f"({self.spec.time.scheme} time steps)")
        self.log.counts["newton"] = 1
        if a0 is not None:
            a = np.array(a0, float)
            a[dyn.fixed] = 0.0
            dyn.state.a = a
        dyn.state.t = float(t)
        return dyn

    def _progressive_cuts(self, t_now: float) -> None:
        due = [i for i in self.pending if self.spec.cut[i].time <= t_now]
        if not due:
            return
        st = self.dyn.state
        emb, order = self.emb, self.problem.disc.order
        disp = self.problem.disc.node_displacements(st.u)
        moved = np.any(disp) and disp.shape[1] == emb.mesh.p.shape[0]  # a sheet is cut at rest
        positions = emb.mesh.p.T + disp if moved else None
        fields = [st.u, st.v, st.a]
        for i in due:
            self.pending.remove(i)
            new = self._apply_cut(emb, i, positions, st.t)
            fields = [transfer_dofs(emb, new, f, order) for f in fields]
            if positions is not None:
                positions = new.transfer(positions)
            emb = new
        self.emb = emb
        with self.stages("assemble"):
            self.problem = build_problem(self.spec, emb, BuildLog())
        self.dyn = self._make_dynamics(self.problem, fields[0], fields[1], fields[2], st.t)
        self._probe_op = None

    # ------------------------------------------------------------------ output
    def _fields(self, prob, u) -> dict:
        from ..fem.postprocess import element_fields

        return element_fields(prob, u)

    def _frame(self, t: float, u, v, last: bool, step: int) -> None:
        """Record probes and (if due) write one frame."""
        prob = self.problem
        due = last or step % self.spec.output.every == 0
        if self.spec.probe:
            d = (self._probes(prob) @ u).reshape(-1, prob.disc.components)
            for p, di in zip(self.spec.probe, d, strict=True):
                self.probe_history[p.name].append([float(t), *map(float, di)])
        if not due or self.frames is None:
            return
        with self.stages("output"):
            self.frames.write(t, self.emb, prob, u, v, self._fields(prob, u))

    def _probes(self, prob):
        if self._probe_op is None:
            for i, p in enumerate(self.spec.probe):
                try:
                    self.emb.locate([p.point])
                except CutfemError:
                    raise SceneError(f"{self.spec.source}: probe[{i}].point: {list(p.point)} "
                                     "lies outside the mesh") from None
            el, bary = self.emb.locate([p.point for p in self.spec.probe])
            self._probe_op = prob.disc.point_operator(el, bary)
        return self._probe_op
