"""Implicit dynamics with lumped mass (REFERENCES 2.1 d for the free fall)."""

import numpy as np
import pytest

import cutfem
from cutfem.fem import Dynamics, LinearElastic, NeoHookean, Problem, solve_dynamic

G = np.array([0.0, -9.81, 0.0])


def _box(order, mat=None, cells=(2, 2, 2)):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 0.5, 0.5), cells, perturb=0.1, seed=5))
    return Problem(emb, mat or LinearElastic.from_E_nu(1e3, 0.3, density=2.0), order=order)


@pytest.mark.parametrize("order", [1, 2])
def test_lumped_mass_total(order):
    prob = _box(order)
    m = prob.lumped_mass()
    assert np.all(m > 0)
    assert m.reshape(-1, 3).sum(axis=0) == pytest.approx([0.5] * 3, rel=1e-12)   # 2 * 0.25


@pytest.mark.parametrize("cls", [LinearElastic, NeoHookean])
@pytest.mark.parametrize("order", [1, 2])
def test_free_fall_newmark_is_exact(order, cls):
    prob = _box(order, cls.from_E_nu(1e3, 0.3, density=2.0))
    prob.add_gravity(G)
    times = []
    dyn = solve_dynamic(prob, t_end=0.3, dt=0.1, callback=lambda s: times.append(s.t))
    assert times == pytest.approx([0.1, 0.2, 0.3])
    t = dyn.state.t
    u = dyn.state.u.reshape(-1, 3)
    np.testing.assert_allclose(u, np.tile(0.5 * G * t * t, (len(u), 1)), atol=1e-10)
    np.testing.assert_allclose(dyn.state.v.reshape(-1, 3), np.tile(G * t, (len(u), 1)),
                               atol=1e-10)
    assert abs(prob.elastic.energy(dyn.state.u)) < 1e-12


def test_backward_euler_velocity():
    prob = _box(1)
    prob.add_gravity(G)
    dyn = Dynamics(prob, scheme="backward-euler")
    dyn.run(0.2, 0.05)
    np.testing.assert_allclose(dyn.state.v.reshape(-1, 3)[0], G * 0.2, atol=1e-10)


def test_newmark_conserves_energy():
    prob = _box(1, cells=(4, 2, 2))
    prob.add_dirichlet("x-")
    v0 = np.zeros(prob.n_dofs)
    x = prob.disc.doflocs
    v0.reshape(-1, 3)[:, 1] = x[:, 0] ** 2
    dyn = Dynamics(prob, v0=v0)
    E0 = dyn.kinetic_energy()
    energies = []
    dyn.run(0.05, 0.005, callback=lambda s: energies.append(
        dyn.kinetic_energy() + prob.energy(s.u)))
    np.testing.assert_allclose(energies, E0, rtol=1e-9)
    assert prob.energy(dyn.state.u) > 1e-3 * E0        # the bar did deform


def test_free_piece_is_fine_in_dynamics():
    a = cutfem.box_mesh((1.0, 1.0, 1.0), (1, 1, 1))
    b = cutfem.box_mesh((1.0, 1.0, 1.0), (1, 1, 1), origin=(2.0, 0.0, 0.0))
    emb = cutfem.EmbeddedMesh((np.vstack([a.p.T, b.p.T]), np.vstack([a.t.T, b.t.T + 8])))
    prob = Problem(emb, LinearElastic.from_E_nu(1e3, 0.3))
    prob.add_dirichlet("x-")
    prob.add_gravity(G)
    dyn = solve_dynamic(prob, 0.1, 0.05)
    xb = prob.disc.doflocs[:, 0] > 1.5
    np.testing.assert_allclose(dyn.state.u.reshape(-1, 3)[xb, 1], 0.5 * G[1] * 0.01,
                               atol=1e-10)
