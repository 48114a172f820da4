"""The dynamic part of a scene run: time steps on the k dt grid, cuts that arrive during the
run (applied in the deformed configuration, the state carried to the new mesh: paper, Figs. 3
and 8), the cuts of blades and fracture after every step (:mod:`cutfem.scene.cut_run`), one
integrator per mesh with its solver timings summed.

:class:`DynamicRun` is a part of :class:`cutfem.scene.runner._Run` (the run's state, the cuts,
the frames and the probes live there).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import ConvergenceError, SolverError
from ..fem.stepping import solver_timings
from .build import BuildLog, build_problem
from .diagnose import explain_convergence, explain_solver_failure


class DynamicRun:
    """Time stepping of a scene run (mixed into the run)."""

    def _dynamic(self) -> None:
        spec = self.spec
        ts = spec.time
        n_est = max(1, math.ceil(ts.t_end / ts.dt - 1e-9))
        for text in self.idle:
            self._warn(text)
        self.dyn = self._make_dynamics(self.problem, None, None, None, 0.0)
        eps = 1e-9 * ts.dt
        k = 0
        cuts = self._step_cuts()                     # blades and fracture (or None)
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
                if cuts is not None:
                    with self.stages("cut"):
                        chain, _ = cuts.after_step(k, self.emb, self.problem, st.u, t, st.t)
                    if len(chain) > 1:
                        self._replace_mesh(chain)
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
        self.result = self._result(st.u, st.v)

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
        chain = [self.emb]
        disp = self.problem.disc.node_displacements(st.u)
        # a sheet in space (more components than coordinates) is cut in its rest coordinates
        moved = np.any(disp) and disp.shape[1] == self.emb.mesh.p.shape[0]
        positions = self.emb.mesh.p.T + disp if moved else None
        for i in due:
            self.pending.remove(i)
            chain.append(self._apply_cut(chain[-1], i, positions, st.t))
            if positions is not None:
                positions = chain[-1].transfer(positions)
        self._replace_mesh(chain)

    def _replace_mesh(self, chain: list) -> None:
        """Continue the dynamics on ``chain[-1]`` (cut from ``self.emb`` through ``chain``):
        u and v carried node by node, the problem rebuilt, and the acceleration of
        :func:`cutfem.fem.progressive.start_acceleration`."""
        from ..fem.progressive import carry, start_acceleration

        st, order = self.dyn.state, self.problem.disc.order
        u, v, a = (carry(chain, f, order) for f in (st.u, st.v, st.a))
        self.emb = chain[-1]
        with self.stages("assemble"):
            self.problem = build_problem(self.spec, self.emb, BuildLog())
        self.dyn = self._make_dynamics(self.problem, u, v, None, st.t)
        self.dyn.state.a = start_acceleration(self.dyn, a, self.emb, self.spec.time.scheme)
        self._probe_op = None
