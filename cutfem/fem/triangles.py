"""Triangles for the 2D problems: reference rules, P1/P2 shape functions, element maps, and the
quadratures of whole elements and of the material fragments of a cut 2D mesh.

The triangle counterparts of the tetrahedral functions of :mod:`cutfem.fem.quadrature`, with
the same :class:`~cutfem.fem.quadrature.QuadratureSet` as result. Local numbering is
scikit-fem's ``ElementTriP1`` / ``ElementTriP2``: the vertices, then the edges 01, 12, 02.
"""

from __future__ import annotations

import numpy as np
import skfem
from skfem.quadrature import get_quadrature
from skfem.refdom import RefTri

from ..errors import CutfemError
from .quadrature import QuadratureSet

#: Local vertex pairs of the P2 edge functions, in scikit-fem's order.
P2_EDGES = ((0, 1), (1, 2), (0, 2))


def reference_rule_tri(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Triangle rule exact to ``degree`` with positive weights: ``(X (n, 2), w (n,))``.

    Weights sum to 1/2 (the reference triangle's area). Degree 3 is raised to 4 because
    scikit-fem's rule of that order has a negative weight.
    """
    if degree <= 1:
        return np.array([[1 / 3, 1 / 3]]), np.array([0.5])
    if degree == 3:
        degree = 4
    X, W = get_quadrature(RefTri, degree)
    return X.T.copy(), W.copy()


def scalar_element_tri(order: int) -> skfem.Element:
    """The scalar scikit-fem triangle element of ``order`` (1 or 2)."""
    if order == 1:
        return skfem.ElementTriP1()
    if order == 2:
        return skfem.ElementTriP2()
    raise CutfemError(f"order must be 1 or 2, got {order}")


def shape_functions_tri(order: int, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scalar shape functions at reference points X (n, 2): values (n, nloc), grads (n, nloc, 2)."""
    X = np.atleast_2d(np.asarray(X, dtype=float))
    x, y = X[:, 0], X[:, 1]
    l0 = 1.0 - x - y
    if order == 1:
        g = np.array([[-1, -1], [1, 0], [0, 1]], dtype=float)
        return np.stack([l0, x, y], axis=1), np.broadcast_to(g, (len(X), 3, 2)).copy()
    if order != 2:
        raise CutfemError(f"order must be 1 or 2, got {order}")
    one, zero = np.ones_like(x), np.zeros_like(x)
    lam = [l0, x, y]
    glam = [np.stack([-one, -one], 1), np.stack([one, zero], 1), np.stack([zero, one], 1)]
    phi, grad = [], []
    for i in range(3):
        phi.append(lam[i] * (2 * lam[i] - 1))
        grad.append((4 * lam[i] - 1)[:, None] * glam[i])
    for i, j in P2_EDGES:
        phi.append(4 * lam[i] * lam[j])
        grad.append(4 * (lam[j][:, None] * glam[i] + lam[i][:, None] * glam[j]))
    return np.stack(phi, axis=1), np.stack(grad, axis=1)


def element_geometry_tri(mesh: skfem.MeshTri) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Affine maps of the triangles: origin (m, 2), Jacobian (m, 2, 2), signed area (m,)."""
    p = mesh.p.T
    t = mesh.t.T
    x0 = p[t[:, 0]]
    J = np.stack([p[t[:, 1]] - x0, p[t[:, 2]] - x0], axis=2)
    area = 0.5 * (J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0])
    return x0, J, area


def element_quadrature_tri(mesh: skfem.MeshTri, degree: int) -> QuadratureSet:
    """Rule of ``degree`` on every whole triangle."""
    Xr, wr = reference_rule_tri(degree)
    _, _, area = element_geometry_tri(mesh)
    m = mesh.t.shape[1]
    element = np.repeat(np.arange(m), len(wr))
    w = (2.0 * np.abs(area))[:, None] * wr[None, :]
    return QuadratureSet(element, np.tile(Xr, (m, 1)), w.ravel(), m)


def fragment_quadrature_tri(emb, degree: int) -> QuadratureSet:
    """Rule of ``degree`` mapped onto every sub-triangle of ``emb.fragment_triangles()``:
    exact (to ``degree``) over the material of each copy; copies without material get no
    points."""
    mesh = emb.mesh
    elements, verts = emb.fragment_triangles()
    elements = np.asarray(elements, dtype=np.int64)
    verts = np.asarray(verts, dtype=float)
    if len(elements) == 0:
        raise CutfemError("the embedded mesh has no material")
    Xr, wr = reference_rule_tri(degree)
    order = np.argsort(elements, kind="stable")
    elements, verts = elements[order], verts[order]
    v0 = verts[:, 0]
    Js = np.stack([verts[:, 1] - v0, verts[:, 2] - v0], axis=2)                 # (k, 2, 2)
    dets = np.abs(Js[:, 0, 0] * Js[:, 1, 1] - Js[:, 0, 1] * Js[:, 1, 0])
    x = v0[:, None, :] + np.einsum("kij,qj->kqi", Js, Xr)                       # (k, nq, 2)
    w = dets[:, None] * wr[None, :]
    x0, J, _ = element_geometry_tri(mesh)
    Ji = np.linalg.inv(J[elements])
    X = np.einsum("kij,kqj->kqi", Ji, x - x0[elements][:, None, :])
    nq = len(wr)
    keep = w.ravel() > 0
    return QuadratureSet(np.repeat(elements, nq)[keep], X.reshape(-1, 2)[keep],
                         w.ravel()[keep], mesh.t.shape[1])


def segment_rule(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre rule on [0, 1] exact to ``degree``: ``(s (n,), w (n,))``, weights sum 1."""
    n = max(1, (degree + 2) // 2)
    s, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (s + 1), 0.5 * w
