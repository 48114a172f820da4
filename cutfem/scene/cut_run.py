"""The cuts a scene run makes itself: ``[fracture]`` in static load steps, ``[[blade]]`` and
``[fracture]`` between time steps, and the ``blade.pvd`` series of the swept triangles.

:class:`CutRun` is a part of :class:`cutfem.scene.runner._Run` (the run's state, the frames and
the probes live there). The cutting itself is :mod:`cutfem.fem.progressive`'s: ``run_static``
for a static fracture run (each load step solved again after every evaluation that cracked
something), :class:`~cutfem.fem.progressive.StepCuts` after every time step (the next step
starts from the cut state).

``check = true`` in ``[fracture]`` or a ``[[blade]]`` checks the exact invariants
(:func:`cutfem.cutting.checks.check_invariants`) of the mesh after the seeding and after every
step that section cut; a violation stops the run naming the step. The check is a pass over the
whole mesh (exact volumes, faces and the closed material surface), so it is off by default.
"""

from __future__ import annotations

import warnings

from ..errors import ConvergenceError, CutError, CutfemWarning, SingularSystemError, SolverError
from .build import BuildLog, build_problem
from .diagnose import explain_convergence, explain_solver_failure


class CutRun:
    """Blades and fracture in a scene run (mixed into the run)."""

    def _static_fracture(self) -> None:
        """Load steps with fracture (:func:`cutfem.fem.progressive.run_static`): every load
        step is solved again after each evaluation that cracked something; one frame per load
        step, of its final state."""
        from ..fem.progressive import run_static

        spec, sv = self.spec, self.spec.solver

        def make_problem(emb):
            with self.stages("assemble"):
                return build_problem(spec, emb, BuildLog())

        def record(r):
            self._record_newton(r.index, r.time, r.stats, linear=r.problem.is_linear)
            if not r.problem.is_linear:
                self.log.counts["newton"] = 1
            if r.final:
                self.emb, self.problem = r.emb, r.problem
                self._probe_op = None
                self._frame(r.time, r.u, None, last=r.index == sv.load_steps, step=r.index)

        for text in self.idle:
            self._warn(text)
        checks = self._check_seeded()
        try:
            with self.stages("solve"), warnings.catch_warnings():
                warnings.simplefilter("ignore", CutfemWarning)   # said above, with the entry
                res = run_static(self.emb, make_problem, sv.load_steps, fracture=self.fracture,
                                 solver=sv.linear, rtol=sv.newton_tol,
                                 max_iterations=sv.max_newton, linear_rtol=sv.rtol,
                                 max_rounds=spec.fracture.max_rounds, callback=record,
                                 problem=self.problem, free_pieces=sv.free_pieces,
                                 check=spec.fracture.check)
        except ConvergenceError as exc:
            raise ConvergenceError(explain_convergence(spec, exc, dynamic=False),
                                   history=exc.history) from None
        except SingularSystemError:
            raise                       # explained by the fracture driver (pieces, modes)
        except SolverError as exc:
            raise SolverError(explain_solver_failure(spec, exc, dynamic=False)) from None
        res.checks["fracture"] += checks
        self.cut_runs = res
        self.dropped = list(res.dropped_pieces)
        self.emb, self.problem = res.emb, res.problem
        self.result = self._result(res.u, None)

    def _step_cuts(self):
        """The cuts after every time step (None without blades and fracture); their record is
        ``self.cut_runs``."""
        if not self.blades and self.fracture is None:
            return None
        from ..fem.progressive import ProgressiveResult, StepCuts

        self.cut_runs = ProgressiveResult(self.emb, None, None, None, None, 0.0)
        self.cut_runs.checks["fracture"] += self._check_seeded()
        spec = self.spec
        return StepCuts(self.blades, self.fracture, self.cut_runs,
                        check_fracture=spec.fracture is not None and spec.fracture.check,
                        check_blades=any(b.check for b in spec.blade))

    def _check_seeded(self) -> int:
        """Check the invariants of the mesh the seeded cracks cut (``[fracture] check``);
        returns the checks made (0 or 1)."""
        from ..cutting.checks import check_invariants

        f = self.spec.fracture
        if f is None or not f.check or not self.seeds:
            return 0
        problems = check_invariants(self.emb)
        if problems:
            raise CutError(f"[fracture] initial: the seeded cracks leave a mesh that breaks its "
                           f"exact invariants ({len(problems)} violations): "
                           f"{'; '.join(problems[:3])}")
        return 1

    def _blade_frame(self, t: float) -> None:
        """The blade triangles swept since the previous frame (``blade.pvd``)."""
        steps = [] if self.cut_runs is None else self.cut_runs.blade_steps
        done, n = self._blade_done, len(self.blades)
        strips = [(j % n, k, rec) for j, (k, rec) in enumerate(steps[done:], start=done)
                  if len(rec.tris)]
        self._blade_done = len(steps)
        self.frames.write_blades(t, strips)
