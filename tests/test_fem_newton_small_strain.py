"""Newton in the ordinary regime: stiff parts in physical units, strains far below 1e-3.

Each case here failed before the materials were written in the displacement gradient and the
line search learned to see round-off (issue 21): steel in SI under its own weight, an
aluminium bar in mm-MPa-t, Newmark on that bar with P1 and with P2 and AMG.
"""

import numpy as np
import pytest

import cutfem
from cutfem.fem import Dynamics, LinearElastic, NeoHookean, Problem, StVenantKirchhoff
from cutfem.fem.newton import NewtonOptions, Timings, newton


def _steel_cantilever(cls, order=1):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 0.1, 0.1), (20, 2, 2), "6tet"))
    prob = Problem(emb, cls.from_E_nu(2.1e11, 0.3, density=7850.0), order=order)
    prob.add_dirichlet("x-")
    prob.add_gravity((0.0, -9.81, 0.0))
    return prob


def _aluminium_bar(cls, order=1):
    """The bar of docs/scene.md's complete example, uncut: clamped at both ends, gravity
    and a small traction on top (mm, MPa, t/mm^3)."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((200.0, 20.0, 10.0), (40, 4, 2), "6tet"))
    prob = Problem(emb, cls.from_E_nu(70000.0, 0.3, density=2.7e-9), order=order)
    prob.add_dirichlet("x-")
    prob.add_dirichlet("x+")
    prob.add_gravity((0.0, -9810.0, 0.0))
    prob.add_traction("y+", traction=(0.0, -0.01, 0.0))
    return prob


@pytest.mark.parametrize("cls", [StVenantKirchhoff, NeoHookean])
@pytest.mark.parametrize("order", [1, 2])
def test_steel_under_its_own_weight_converges_quadratically(cls, order):
    res = _steel_cantilever(cls, order).solve()                # default rtol 1e-8
    lin = _steel_cantilever(LinearElastic, order).solve(rtol=1e-12, linear_rtol=1e-12)
    assert res.converged and res.iterations <= 2
    r = res.steps[0].residuals
    assert r[-1] <= 1e-8 * res.steps[0].reference
    # strains of 1e-5: the nonlinear and the linear deflections agree to that order
    tip = np.argmin(res.displacement[:, 1])
    assert res.displacement[tip, 1] == pytest.approx(lin.displacement[tip, 1], rel=1e-4)


def test_aluminium_bar_neo_hookean_static_to_1e_10():
    res = _aluminium_bar(NeoHookean).solve(rtol=1e-10)
    assert res.converged and res.iterations <= 3
    assert res.residuals[-1] <= 1e-10 * res.steps[0].reference


@pytest.mark.parametrize("scheme", ["newmark", "backward-euler"])
def test_dynamics_on_the_bar_takes_at_most_three_iterations_per_step(scheme):
    dyn = Dynamics(_aluminium_bar(NeoHookean), scheme=scheme, rtol=1e-9)
    for _ in range(4):
        dyn.step(1e-3)
    assert max(dyn.log.iterations) <= 3
    for st in dyn.log.stats:
        assert st.converged and st.residuals[-1] <= 1e-9 * st.reference


def test_newmark_p2_with_amg_on_the_bar():
    dyn = Dynamics(_aluminium_bar(NeoHookean, order=2), scheme="newmark", rtol=1e-9,
                   solver="amg")
    for _ in range(2):
        dyn.step(1e-3)
    assert max(dyn.log.iterations) <= 3


def test_newmark_linear_material_one_iteration_per_step():
    dyn = Dynamics(_aluminium_bar(LinearElastic), scheme="newmark", rtol=1e-10)
    for _ in range(3):
        dyn.step(1e-3)
    assert dyn.log.iterations == [1, 1, 1]


def test_newmark_neo_hookean_matches_linear_at_small_strain():
    """Same start, same steps: at microstrains the two materials give the same motion (to
    the order of the strain), so the predictor choice did not change the dynamics."""
    a = Dynamics(_aluminium_bar(NeoHookean), scheme="newmark", rtol=1e-10)
    b = Dynamics(_aluminium_bar(LinearElastic), scheme="newmark", rtol=1e-10)
    for _ in range(3):
        a.step(1e-3)
        b.step(1e-3)
    scale = np.abs(b.state.u).max()
    assert np.abs(a.state.u - b.state.u).max() <= 1e-3 * scale


class _Altered:
    """A problem as Newton sees it (evaluation, tangent, load norm), each call passed on to
    ``prob``; a subclass alters one of them."""

    def __init__(self, prob):
        self.prob = prob

    def evaluation(self, u, s):
        return self.prob.evaluation(u, s)

    def tangent(self, u, s):
        return self.prob.tangent(u, s)

    def load_norm(self, s, free):
        return self.prob.load_norm(s, free)


class _NoisyEnergy(_Altered):
    """A problem whose energy carries noise far above the decrease Newton's last steps
    predict, but within the round-off level it reports: the line search must decide on the
    residual there, and still converge."""

    def __init__(self, prob, amplitude):
        super().__init__(prob)
        self.amplitude = amplitude
        self.rng = np.random.default_rng(0)
        self.is_linear = False

    def evaluation(self, u, s):
        ev = self.prob.evaluation(u, s)
        ev.energy_scale = max(ev.energy_scale, self.amplitude / 1e-14)
        ev.energy += self.amplitude * self.rng.uniform(-1, 1)
        return ev


def test_line_search_decides_on_the_residual_below_the_energy_noise():
    prob = _aluminium_bar(NeoHookean)
    fixed, _ = prob.constraints()
    free = np.setdiff1d(np.arange(prob.n_dofs), fixed)
    u0 = np.zeros(prob.n_dofs)
    system = _NoisyEnergy(prob, amplitude=1e-6 * abs(prob.solve().energy))
    u, stats = newton(system, u0, free, 1.0, NewtonOptions(rtol=1e-10), Timings())
    assert stats.converged and len(stats.steps) <= 4
    assert all(a == 1.0 for a in stats.steps)


def test_an_unreachable_tolerance_ends_at_the_round_off_floor():
    prob = _steel_cantilever(NeoHookean)
    res = prob.solve(rtol=1e-30)
    st = res.steps[0]
    assert st.converged and st.at_floor
    assert st.residuals[-1] <= st.floors[-1]
    # steel in SI: the floor is the residual's sensitivity to the rounding of u (2e-11 of the
    # load here), far below any tolerance one asks for in practice
    assert st.floors[-1] <= 1e-10 * st.reference


def test_non_convergence_is_reported_with_its_history():
    prob = _steel_cantilever(NeoHookean)
    with pytest.raises(cutfem.ConvergenceError) as err:
        prob.solve(rtol=1e-12, max_iterations=1)
    assert len(err.value.history) == 2
    assert "round-off floor" in str(err.value)


def _complete_example() -> dict:
    import tomllib
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "scene.md").read_text()
    block = text.split("## Complete example", 1)[1].split("```toml", 1)[1].split("```", 1)[0]
    return tomllib.loads(block)


@pytest.mark.slow
def test_docs_complete_example_runs_and_both_cantilevers_sag_alike():
    """docs/scene.md's complete example, as written (P2 Neo-Hookean aluminium in mm-MPa-t,
    backward Euler, Newton tolerance 1e-9): it runs to its end, and until the second cut
    (t = 0.02) the two cantilevers the first cut makes sag alike (mirror images: tips within
    1e-6 mm) by the static deflection of a clamped beam (backward Euler with dt far above the
    beam's first period, 0.6 ms, damps it to the static state)."""
    scene = _complete_example()
    res = cutfem.Scene(scene).run(out=None, progress="quiet")
    probes = res.summary["probes"]
    left = np.array(probes["left-tip"]["history"])          # rows: t, ux, uy, uz
    right = np.array(probes["right-tip"]["history"])
    assert left[-1, 0] == pytest.approx(scene["time"]["t_end"])
    before = left[:, 0] <= 0.02 + 1e-12
    assert np.abs(left[before, 2] - right[before, 2]).max() <= 1e-6
    assert np.abs(left[before, 1] + right[before, 1]).max() <= 1e-6
    # Timoshenko cantilever of length 100 under a uniform load, deflection 99 from the clamp
    L, b, h, x = 100.0, 10.0, 20.0, 99.0
    E, nu, rho = (scene["material"][k] for k in ("E", "nu", "density"))
    q = rho * 9810.0 * b * h + 0.01 * b
    EI, kGA = E * b * h**3 / 12, 5 / 6 * E / (2 * (1 + nu)) * b * h
    w = q * x**2 * (6 * L**2 - 4 * L * x + x**2) / (24 * EI) + q * (L * x - x**2 / 2) / kGA
    sag = -left[before, 2]
    assert np.all(sag > 0)
    assert sag[-1] == pytest.approx(w, rel=0.05)


class _OvershootingTangent(_Altered):
    """The problem with its tangent scaled by 0.3: every full Newton step is 3.3 times too
    long, so plain Newton diverges (the error is multiplied by -2.3 each step)."""

    def tangent(self, u, s):
        return 0.3 * self.prob.tangent(u, s)


def test_watchdog_falls_back_to_the_line_search_where_full_steps_diverge():
    prob = _steel_cantilever(NeoHookean)
    fixed, _ = prob.constraints()
    free = np.setdiff1d(np.arange(prob.n_dofs), fixed)
    system = _OvershootingTangent(prob)
    u, stats = newton(system, np.zeros(prob.n_dofs), free, 1.0,
                      NewtonOptions(rtol=1e-8, max_iterations=200), Timings())
    assert stats.converged
    assert any(a < 1.0 for a in stats.steps)                   # the line search took over
    exact = prob.solve().u
    assert np.abs(u - exact).max() <= 1e-6 * np.abs(exact).max()
    # the same direction with full steps only grows the error
    from cutfem.fem.newton import evaluation, full_step

    v, opts = np.zeros(prob.n_dofs), NewtonOptions()
    r0 = np.linalg.norm(evaluation(system, v, 1.0).gradient[free])
    for _ in range(4):
        from cutfem.fem.linsolve import solve_linear

        g = evaluation(system, v, 1.0).gradient[free]
        K = system.tangent(v, 1.0).tocsr()[free][:, free]
        du, _ = solve_linear(K, -g, "direct")
        v, _, _ = full_step(system, v, free, du, 1.0, opts)
    assert np.linalg.norm(evaluation(system, v, 1.0).gradient[free]) > 10 * r0
