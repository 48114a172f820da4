"""Triangle rules, shape functions and fragment quadrature against exact integrals."""

from fractions import Fraction
from math import factorial

import numpy as np
import pytest
import skfem
from conftest2d import embed, soup, square_mesh

from cutfem.fem.quadrature import (
    element_quadrature_tri,
    fragment_quadrature_tri,
    reference_rule_tri,
    segment_rule,
    shape_functions_tri,
)


@pytest.mark.parametrize("degree", range(0, 7))
def test_reference_rules_integrate_monomials_exactly(degree):
    X, w = reference_rule_tri(degree)
    assert np.all(w > 0)
    for a in range(degree + 1):
        for b in range(degree + 1 - a):
            # int_T x^a y^b = a! b! / (a + b + 2)!
            exact = factorial(a) * factorial(b) / factorial(a + b + 2)
            assert np.dot(w, X[:, 0] ** a * X[:, 1] ** b) == pytest.approx(exact, rel=1e-12)


@pytest.mark.parametrize("order", [1, 2])
def test_shape_functions_match_scikit_fem(order):
    elem = skfem.ElementTriP1() if order == 1 else skfem.ElementTriP2()
    X = np.array([[0.2, 0.3], [0.6, 0.1], [0.05, 0.9]])
    phi, grad = shape_functions_tri(order, X)
    for i in range(phi.shape[1]):
        ref = elem.lbasis(X.T, i)
        assert np.allclose(phi[:, i], ref[0])
        assert np.allclose(grad[:, i].T, ref[1])
    assert np.allclose(phi.sum(axis=1), 1.0)


def test_fragment_quadrature_integrates_over_the_material_only():
    emb = embed(square_mesh(4, "2tri-alt")).cut(soup(((-1, 0.3), (2, 0.7))))
    q = fragment_quadrature_tri(emb, 2)
    assert np.allclose(q.element_volume(), emb.material_volume, rtol=1e-12, atol=1e-15)
    # int x y over the whole square = 1/4, from the fragments of all copies
    from cutfem.fem.quadrature import element_geometry_tri

    x0, J, _ = element_geometry_tri(emb.mesh)
    x = x0[q.element] + np.einsum("qij,qj->qi", J[q.element], q.X)
    assert np.dot(q.w, x[:, 0] * x[:, 1]) == pytest.approx(0.25, rel=1e-12)
    whole = element_quadrature_tri(emb.mesh, 2)
    assert whole.w.sum() == pytest.approx(float(sum(
        (emb.topology.exact_volume(t) for t in emb.element_parent.tolist()), Fraction(0))))


def test_segment_rule():
    for degree in range(8):
        s, w = segment_rule(degree)
        for k in range(degree + 1):
            assert np.dot(w, s ** k) == pytest.approx(1 / (k + 1), rel=1e-12)
