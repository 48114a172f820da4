"""Compressible Neo-Hookean block in uniaxial stress against the closed-form curve.

With psi = mu/2 (I1 - 3) - mu ln J + lam/2 (ln J)^2 and F = diag(l1, l2, l2), lateral stress zero
gives mu (l2^2 - 1) + lam ln(l1 l2^2) = 0 (solved here by brentq), and
P11 = mu (l1 - 1/l1) + lam ln(J) / l1.
"""

import numpy as np
import pytest
from scipy.optimize import brentq

import cutfem
from cutfem.fem import NeoHookean, Problem, StVenantKirchhoff


def nh_reference(l1, lam, mu):
    l2 = brentq(lambda x: mu * (x * x - 1) + lam * np.log(l1 * x * x), 1e-3, 10.0, xtol=1e-15)
    J = l1 * l2 * l2
    return l2, mu * (l1 - 1 / l1) + lam * np.log(J) / l1


def _block(mat, l1, order=1, steps=4, solver="direct"):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 1.0, 1.0), (2, 2, 2), perturb=0.1, seed=4))
    prob = Problem(emb, mat, order=order)
    prob.add_dirichlet("x-", components=[0])
    prob.add_dirichlet("y-", components=[1])
    prob.add_dirichlet("z-", components=[2])
    prob.add_dirichlet("x+", value=(l1 - 1.0, 0, 0), components=[0])
    res = prob.solve(load_steps=steps, solver=solver, rtol=1e-11)
    x = prob.disc.doflocs
    on_right = np.isclose(x[:, 0], 1.0)
    P11 = res.reactions.reshape(-1, 3)[on_right, 0].sum()          # area 1
    l2 = 1 + res.u.reshape(-1, 3)[np.isclose(x[:, 1], 1.0), 1].mean()
    return res, P11, l2, prob


@pytest.mark.parametrize("l1", [0.7, 1.2, 1.5, 2.0])
def test_neo_hookean_uniaxial_stress(l1):
    mat = NeoHookean.from_E_nu(1.0, 0.3)
    l2_ref, P_ref = nh_reference(l1, mat.lam, mat.mu)
    res, P11, l2, prob = _block(mat, l1)
    assert res.converged
    assert l2 == pytest.approx(l2_ref, abs=1e-9)
    assert P11 == pytest.approx(P_ref, abs=1e-9)
    # the whole field is homogeneous
    F = np.diag([l1, l2_ref, l2_ref])
    np.testing.assert_allclose(res.u.reshape(-1, 3), prob.disc.doflocs @ (F - np.eye(3)).T,
                               atol=1e-9)


def test_reference_table_values():
    """brentq reproduces the REFERENCES.md 3.1 table (E = 1, nu = 0.3)."""
    mat = NeoHookean.from_E_nu(1.0, 0.3)
    for l1, l2_tab, P_tab in [(0.5, 1.210767, -0.935352), (1.5, 0.880175, 0.378280),
                              (3.0, 0.688111, 1.093141)]:
        l2, P = nh_reference(l1, mat.lam, mat.mu)
        assert l2 == pytest.approx(l2_tab, abs=1e-6) and P == pytest.approx(P_tab, abs=1e-6)


def test_neo_hookean_uniaxial_p2_amg():
    mat = NeoHookean.from_E_nu(1.0, 0.3)
    l2_ref, P_ref = nh_reference(1.5, mat.lam, mat.mu)
    res, P11, l2, _ = _block(mat, 1.5, order=2, steps=3, solver="amg")
    assert P11 == pytest.approx(P_ref, abs=1e-8) and l2 == pytest.approx(l2_ref, abs=1e-8)


def test_svk_uniaxial_stress():
    mat = StVenantKirchhoff.from_E_nu(1.0, 0.3)
    res, P11, l2, _ = _block(mat, 1.5, steps=3)
    assert P11 == pytest.approx(1.0 * 1.5 * (1.5**2 - 1) / 2, abs=1e-9)      # 0.9375
    assert l2 == pytest.approx(np.sqrt(1 - 0.3 * (1.5**2 - 1)), abs=1e-9)
