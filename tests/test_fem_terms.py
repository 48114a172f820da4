"""Every energy term: gradient and tangent against central finite differences."""

import numpy as np
import pytest

import cutfem
from cutfem.fem import LinearElastic, NeoHookean, Problem, StVenantKirchhoff

H = 1e-6


@pytest.fixture(scope="module")
def emb():
    return cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 0.8, 0.6), (2, 2, 2), perturb=0.1, seed=1))


def _check(term_energy, term_grad, term_tangent, n, seed=0, scale=0.02):
    rng = np.random.default_rng(seed)
    u = scale * rng.standard_normal(n)
    v = rng.standard_normal(n)
    g = term_grad(u)
    fd = (term_energy(u + H * v) - term_energy(u - H * v)) / (2 * H)
    assert fd == pytest.approx(g @ v, rel=1e-6, abs=1e-9 * np.abs(g).max())
    K = term_tangent(u)
    Kv = np.zeros(n) if K is None else K @ v
    fd = (term_grad(u + H * v) - term_grad(u - H * v)) / (2 * H)
    np.testing.assert_allclose(fd, Kv, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(Kv).max()))


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("cls", [LinearElastic, StVenantKirchhoff, NeoHookean])
def test_elastic_term(emb, cls, order):
    prob = Problem(emb, cls.from_E_nu(3.0, 0.3), order=order)
    el = prob.elastic
    _check(el.energy, lambda u: el.assemble(u, tangent=False)[1],
           lambda u: el.assemble(u)[2], prob.n_dofs, scale=0.02 if order == 1 else 0.004)


def _term_problem(emb, order, add):
    prob = Problem(emb, LinearElastic.from_E_nu(1.0, 0.3, density=2.0), order=order)
    add(prob)
    (term,) = prob.terms
    return prob, term


ADDERS = {
    "gravity": lambda p: p.add_gravity((0.0, -9.81, 1.0)),
    "traction": lambda p: p.add_traction("x+", (0.3, -1.0, 0.2),
                                         gradient=[[0, 1, 0], [0, 0, 2], [1, 0, 0]]),
    "point": lambda p: p.add_point_load([[0.4, 0.3, 0.2], [0.9, 0.1, 0.5]],
                                        [[1.0, -2.0, 0.5], [0.0, 1.0, 3.0]]),
    "spring": lambda p: p.add_spring([[0.1, 0.1, 0.1], [0.3, 0.7, 0.5]],
                                     [[0.9, 0.7, 0.5], [0.6, 0.2, 0.1]], [10.0, 3.0]),
}


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("kind", list(ADDERS))
def test_effect_term(emb, kind, order):
    prob, term = _term_problem(emb, order, ADDERS[kind])
    _check(lambda u: term.energy(u, 0.7), lambda u: term.gradient(u, 0.7), term.tangent,
           prob.n_dofs)


@pytest.mark.parametrize("order", [1, 2])
def test_total_energy(emb, order):
    prob = Problem(emb, NeoHookean.from_E_nu(3.0, 0.3, density=2.0), order=order)
    for add in ADDERS.values():
        add(prob)
    _check(lambda u: prob.energy(u, 0.5), lambda u: prob.evaluate(u, 0.5, tangent=False)[1],
           lambda u: prob.evaluate(u, 0.5)[2], prob.n_dofs, scale=0.004)


@pytest.mark.parametrize("order", [1, 2])
def test_load_totals(emb, order):
    """Gravity totals rho g V; traction totals t A; point load totals the force."""
    prob = Problem(emb, LinearElastic.from_E_nu(1.0, 0.3, density=2.0), order=order)
    prob.add_gravity((0.0, -9.81, 0.0))
    prob.add_traction("x+", (0.0, 0.0, -3.0))
    prob.add_point_load([0.5, 0.4, 0.3], [1.0, 2.0, 3.0])
    g, t, p = (term.f.reshape(-1, 3).sum(axis=0) for term in prob.terms)
    V, A = 1.0 * 0.8 * 0.6, 0.8 * 0.6
    np.testing.assert_allclose(g, [0, -9.81 * 2.0 * V, 0], atol=1e-12)
    np.testing.assert_allclose(t, [0, 0, -3.0 * A], atol=1e-12)
    np.testing.assert_allclose(p, [1, 2, 3], atol=1e-12)
    # first moment: the traction's moment about the x axis (t = -3 e_z on x+ face)
    x = prob.disc.doflocs
    f = prob.terms[1].f.reshape(-1, 3)
    assert np.sum(x[:, 1] * f[:, 2]) == pytest.approx(-3.0 * A * 0.4, rel=1e-12)
