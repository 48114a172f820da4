"""Linear solvers, quadrature, the CSR pattern and Newton's error reporting."""

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp
import skfem
from skfem.models.elasticity import linear_elasticity

import cutfem
from cutfem.fem import (
    Discretization,
    LinearElastic,
    NeoHookean,
    Problem,
    fragment_quadrature,
    solve_linear,
    stiffness_quadrature,
)

L, H, B = 10.0, 1.0, 1.0


def _cantilever(cells, order=1, mat=None):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((L, H, B), cells))
    prob = Problem(emb, mat or LinearElastic.from_E_nu(1000.0, 0.3), order=order)
    prob.add_dirichlet("x-")
    prob.add_traction("x+", (0.0, -1.0, 0.0))
    return prob


@pytest.mark.parametrize("order", [1, 2])
def test_stiffness_matches_scikit_fem(order):
    mesh = cutfem.box_mesh((1, 1, 1), (2, 2, 2), perturb=0.1, seed=2)
    emb = cutfem.EmbeddedMesh(mesh)
    prob = Problem(emb, LinearElastic.from_E_nu(3.0, 0.25), order=order)
    _, _, K = prob.evaluate(np.zeros(prob.n_dofs))
    el = skfem.ElementVector(skfem.ElementTetP1() if order == 1 else skfem.ElementTetP2())
    basis = skfem.Basis(emb.mesh, el)          # emb.mesh may renumber the nodes
    K2 = skfem.asm(linear_elasticity(prob.material.lam, prob.material.mu), basis)
    assert abs(K - K2).max() < 1e-12 * abs(K2).max()
    np.testing.assert_allclose(basis.doflocs.T[::3], prob.disc.doflocs)
    np.testing.assert_array_equal(basis.element_dofs.T, prob.disc.vector_dofs)


def test_pattern_is_fixed():
    """The CSR pattern comes from the connectivity: zero fractions keep their entries."""
    prob = _cantilever((4, 1, 1))
    _, _, K1 = prob.evaluate(np.zeros(prob.n_dofs))
    pat = prob.disc.pattern
    assert K1.nnz == pat.nnz
    A = sp.csr_matrix((np.ones(pat.nnz), pat.indices, pat.indptr), shape=K1.shape)
    A.sum_duplicates()
    assert A.nnz == pat.nnz and A.has_canonical_format


@pytest.mark.parametrize("order", [1, 2])
def test_amg_equals_direct(order):
    prob = _cantilever((20, 2, 2), order)
    a = prob.solve(solver="amg")
    d = prob.solve(solver="direct")
    assert a.linear_iterations[0] > 0
    assert np.abs(a.u - d.u).max() < 1e-6 * np.abs(d.u).max()
    assert a.residuals[-1] < 1e-7 * a.residuals[0]


def test_amg_iterations_flat_under_refinement():
    its = []
    for cells in [(20, 4, 4), (40, 8, 8)]:
        res = _cantilever(cells).solve(solver="amg")
        its.append(res.linear_iterations[0])
    print("CG iterations", its)
    assert its[0] > 3 and its[-1] < 1.6 * its[0] and its[-1] < 60


def test_gmres_and_minres_paths():
    prob = _cantilever((10, 2, 2))
    d = prob.solve(solver="direct").u
    for s in ("gmres", "minres", "cg"):
        u = prob.solve(solver=s).u
        assert np.abs(u - d).max() < 1e-5 * np.abs(d).max(), s


def test_indefinite_matrix_falls_back_and_checks_residual():
    n = 300
    main = 2.0 * np.ones(n)
    A = sp.diags([-np.ones(n - 1), main, -np.ones(n - 1)], [-1, 0, 1], format="csr")
    A = (A - 1.0 * sp.eye(n)).tocsr()                   # eigenvalues in (-1, 3): indefinite
    b = np.random.default_rng(0).standard_normal(n)
    x, info = solve_linear(A, b, "minres", rtol=1e-10, blocks=False)
    assert np.linalg.norm(A @ x - b) / np.linalg.norm(b) < 1e-6
    with pytest.raises(cutfem.SolverError):
        solve_linear(A, b * np.nan, "amg")


def test_singular_direct_is_caught():
    A = sp.csr_matrix(np.array([[1.0, 1.0], [1.0, 1.0]]))
    with pytest.raises(cutfem.SolverError):
        solve_linear(A, np.array([1.0, 0.0]), "direct")


def test_convergence_error_carries_history():
    prob = _cantilever((10, 1, 1), mat=NeoHookean.from_E_nu(1000.0, 0.3))
    with pytest.raises(cutfem.ConvergenceError) as err:
        prob.solve(max_iterations=1)
    assert len(err.value.history) == 2


def test_nonlinear_result_fields():
    prob = _cantilever((10, 1, 1), mat=NeoHookean.from_E_nu(1000.0, 0.3))
    res = prob.solve(load_steps=2)
    assert res.converged and len(res.steps) == 2
    assert res.iterations == sum(len(s.linear_iterations) for s in res.steps)
    assert set(res.timings) >= {"assembly", "amg_setup", "solve", "total"}
    assert res.residuals[-1] <= 1e-8 * res.steps[-1].reference


def test_newton_assembles_the_tangent_only_where_it_solves():
    """One tangent per linear solve: none at the converged iterate, and it equals evaluate's."""
    prob = _cantilever((10, 1, 1), mat=NeoHookean.from_E_nu(1000.0, 0.3))
    calls = []
    tangent = prob.tangent

    def counted(u, s=1.0):
        calls.append(s)
        return tangent(u, s)

    prob.tangent = counted
    res = prob.solve(load_steps=2)
    assert res.converged and len(calls) == res.iterations == sum(
        len(st.residuals) - 1 for st in res.steps)
    u = np.random.default_rng(0).normal(scale=1e-3, size=prob.n_dofs)
    K = tangent(u)
    _, _, K_full = prob.evaluate(u)
    assert abs(K - K_full).max() <= 1e-12 * abs(K_full).max()


def test_fragment_quadrature_for_scikit_fem():
    """The padded (X, W) form works in scikit-fem's Basis and integrates material exactly."""
    mesh = cutfem.box_mesh((4.0, 1.0, 1.0), (8, 2, 2))
    plane = (np.array([[1.7, -1, -1], [1.7, 2, -1], [1.7, 2, 2], [1.7, -1, 2.0]]),
             np.array([[0, 1, 2], [0, 2, 3]]))
    emb = cutfem.EmbeddedMesh(mesh).cut(plane)
    q = fragment_quadrature(emb, 2)
    np.testing.assert_allclose(q.element_volume(), emb.material_volume, atol=1e-14)
    elements, X, W = q.padded(emb.mesh)
    basis = skfem.Basis(emb.mesh, skfem.ElementTetP2(), quadrature=(X, W), elements=elements)

    @skfem.Functional
    def moments(w):
        return 1.0 + w.x[0] + w.x[0] ** 2

    total = moments.assemble(basis)
    # exact: over [0,4]x[0,1]^2 the integral of 1 + x + x^2
    assert total == pytest.approx(4 + 8 + 64 / 3, rel=1e-12)


def test_min_fraction_floor():
    mesh = cutfem.box_mesh((1, 1, 1), (1, 1, 1))
    emb = cutfem.EmbeddedMesh(mesh)
    vol = emb.material_volume.copy()
    fake = SimpleNamespace(mesh=mesh, material_volume=vol * np.r_[1e-6, 0.5, 1, 1, 1, 1],
                           fragment_tets=emb.fragment_tets)
    q = stiffness_quadrature(fake, 1, "fragment", 1e-3)
    np.testing.assert_allclose(q.w, vol * np.r_[1e-3, 0.5, 1, 1, 1, 1])
    q = stiffness_quadrature(fake, 1, "element", 1e-3)
    np.testing.assert_allclose(q.w, vol)


def test_discretization_point_operator():
    mesh = cutfem.box_mesh((1, 1, 1), (2, 2, 2), perturb=0.1, seed=0)
    d = Discretization(mesh, 2)
    G = np.array([[0.1, 0.2, 0.0], [0.0, 0.3, -0.1], [0.2, 0.0, 0.1]])
    u = (d.doflocs ** 2 @ G.T).ravel()                  # quadratic: P2 interpolates exactly
    bary = np.array([[0.1, 0.2, 0.3, 0.4]])
    x = bary @ mesh.p.T[mesh.t.T[5]]
    np.testing.assert_allclose(d.point_operator([5], bary) @ u, (x**2 @ G.T).ravel(),
                               atol=1e-14)
