"""Patch test: an affine displacement on the boundary of a distorted mesh is reproduced exactly.

A homogeneous deformation has constant stress and is an equilibrium of every material, so the
FE solution must equal the affine field to round-off (P1 and P2, element and fragment
integration). The nonlinear materials are run at small strain and, for Neo-Hookean and SVK, at
a moderate finite strain too.
"""

import numpy as np
import pytest

import cutfem
from cutfem.fem import LinearElastic, NeoHookean, Problem, StVenantKirchhoff

G_SMALL = 1e-3 * np.array([[1.0, 0.4, -0.2], [0.3, -0.5, 0.6], [-0.1, 0.2, 0.8]])
SIDES = ["x-", "x+", "y-", "y+", "z-", "z+"]


@pytest.fixture(scope="module")
def emb():
    return cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 1.2, 0.9), (3, 3, 3), perturb=0.15,
                                               seed=3))


@pytest.mark.parametrize("integration", ["element", "fragment"])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("cls", [LinearElastic, StVenantKirchhoff, NeoHookean])
def test_patch(emb, cls, order, integration):
    prob = Problem(emb, cls.from_E_nu(100.0, 0.3), order=order, integration=integration)
    c = np.array([1e-3, -2e-3, 5e-4])
    prob.add_dirichlet(SIDES, value=c, gradient=G_SMALL)
    res = prob.solve(solver="direct", rtol=1e-12)
    exact = c + prob.disc.doflocs @ G_SMALL.T
    err = np.abs(res.u.reshape(-1, 3) - exact).max()
    assert err < 1e-12 * 1e3, err
    if cls is LinearElastic:
        assert res.iterations == 1


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("cls", [StVenantKirchhoff, NeoHookean])
def test_patch_finite_strain(emb, cls, order):
    G = 100 * G_SMALL                                  # 10 % strains
    prob = Problem(emb, cls.from_E_nu(100.0, 0.3), order=order)
    prob.add_dirichlet(SIDES, gradient=G)
    res = prob.solve(solver="direct", load_steps=2, rtol=1e-12)
    exact = prob.disc.doflocs @ G.T
    assert np.abs(res.u.reshape(-1, 3) - exact).max() < 1e-10
