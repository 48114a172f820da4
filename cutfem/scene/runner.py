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
from ..fem.newton import Timings
from ..io import atomic_output_dir, write_summary
from ..progress import Progress, as_progress
from .adapt import run_levels
from .build import (
    BuildLog,
    build_blades,
    build_fracture,
    build_mesh,
    build_problem,
    cut_surface,
)
from .cut_run import CutRun
from .diagnose import (
    explain_convergence,
    explain_singular,
    explain_solver_failure,
    idle_boundary_warnings,
)
from .dynamic_run import DynamicRun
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


class _Run(DynamicRun, CutRun):
    """One run of a scene: its state between the stages, and the static and adaptive solves
    (dynamic runs: :class:`cutfem.scene.dynamic_run.DynamicRun`)."""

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
        self.cut_runs = None                 # blades and fracture: a ProgressiveResult
        self.seeds: list = []
        self._blade_done = 0                 # blade steps already written to blade frames
        self.estimate, self.adapt_levels, self._estimated = None, [], None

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
        with self.stages("cut"):
            self.blades = build_blades(spec, self.log)
            self.fracture, emb, self.seeds = build_fracture(spec, emb, self.log)
        if self.seeds:
            msg(f"fracture: {sum(len(s.events) for s in self.seeds)} tetrahedra cracked by "
                "the initial cracks")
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
        if self.spec.adapt is not None:
            return self._adaptive()
        if self.fracture is not None:
            return self._static_fracture()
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
        self.result = SceneResult(spec, self.emb, prob, u, None,
                                  prob.disc.node_displacements(u).copy(),
                                  self._fields(prob, u), {})

    def _timed_steps(self, steps) -> Iterator:
        """The steps of ``steps``, each solved inside the ``solve`` stage; failures named in
        the scene's terms."""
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

    def _adaptive(self) -> None:
        """``[adapt]``: levels of refined embedding meshes, each cut again with the scene's
        cuts (:mod:`cutfem.scene.adapt`); the last level's solution is the result (one frame)."""
        from ..cutting.embedded import EmbeddedMesh

        spec = self.spec

        def embed(mesh):                      # the cuts in order; the log of the last level
            self.log, self.cuts = BuildLog(), []
            emb = EmbeddedMesh(mesh)
            for i in (i for i, c in enumerate(spec.cut) if c.time is None):
                emb = self._apply_cut(emb, i, None, 0.0)
            return emb

        with self.stages("solve"):
            levels, self.adapt_levels = run_levels(
                spec, self.base_mesh, self.bounds, embed,
                lambda emb: build_problem(spec, emb, self.log))
        last, res = levels[-1], levels[-1].result
        for name, n in (("refinement", len(levels) - 1), ("error_estimate", len(levels)),
                        ("probe", len(spec.probe)), ("newton", not last.problem.is_linear)):
            if n:
                self.log.add(name, n)
        self.emb, self.problem, self.estimate = last.emb, last.problem, last.estimate
        self.base_mesh, self._probe_op, self.dropped = last.background, None, res.dropped_pieces
        for k, st in enumerate(res.steps, start=1):
            self._record_newton(k, k / len(res.steps), st, linear=self.problem.is_linear)
        self.solver_timings = dict(res.timings)
        self._frame(1.0, res.u, None, last=True, step=1)
        self.result = SceneResult(spec, self.emb, self.problem, res.u, None,
                                  res.displacement, self._fields(self.problem, res.u), {})

    def _record_newton(self, step: int, t: float, st, linear: bool = False) -> None:
        self.newton.append({"step": step, "time": float(t), "iterations": int(st.iterations),
                            "residuals": [float(r) for r in st.residuals],
                            "converged": bool(st.converged), "linear": linear})

    def _result(self, u, v) -> SceneResult:
        """The result of the run on the current mesh and problem."""
        return SceneResult(self.spec, self.emb, self.problem, u, v,
                           self.problem.disc.node_displacements(u).copy(),
                           self._fields(self.problem, u), {})

    # ------------------------------------------------------------------ output
    def _fields(self, prob, u) -> dict:
        from ..fem.postprocess import element_fields

        fields = element_fields(prob, u)
        if "error_estimate" in self.spec.output.fields:      # on demand: a recovery pass
            from ..fem import estimate_error
            if self.spec.adapt is None and self._estimated != (id(prob), id(u)):
                self._estimated, self.estimate = (id(prob), id(u)), estimate_error(prob, u)
                self.log.add("error_estimate")
            fields["error_estimate"] = self.estimate.element
        return fields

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
            if self.blades:
                self._blade_frame(t)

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
