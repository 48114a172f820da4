"""Quadrature on the embedded mesh: whole elements, or the material fragment of each copy.

Tetrahedra and, for the 2D problems, triangles: the functions dispatch on the mesh (or on the
width of the reference coordinates), so the assembly is written once. Triangle local numbering
is scikit-fem's ``ElementTriP1`` / ``ElementTriP2``: the vertices, then the edges 01, 12, 02.

A quadrature is kept as a flat list of points sorted by element (:class:`QuadratureSet`):
``element[q]``, reference coordinates ``X[q]`` in the parent (copy) element, and physical weight
``w[q]`` (so that ``sum w f(x_q)`` approximates the integral over the physical region). The
padded form that scikit-fem's ``Basis(mesh, elem, quadrature=(X, W), elements=...)`` accepts is
available from :meth:`QuadratureSet.padded`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import skfem
from skfem.quadrature import get_quadrature
from skfem.refdom import RefTet, RefTri

from ..errors import CutfemError


def reference_rule(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Tetrahedron rule exact to ``degree`` with positive weights: ``(X (n, 3), w (n,))``.

    Weights sum to 1/6 (the reference tetrahedron's volume). Degrees 3 and 4 are raised to 5
    because scikit-fem's rules of those orders have negative weights.
    """
    if degree <= 1:
        return np.array([[0.25, 0.25, 0.25]]), np.array([1.0 / 6.0])
    if degree in (3, 4):
        degree = 5
    X, W = get_quadrature(RefTet, degree)
    return X.T.copy(), W.copy()


def scalar_element(order: int) -> skfem.Element:
    """The scalar scikit-fem element of ``order`` (1 or 2)."""
    if order == 1:
        return skfem.ElementTetP1()
    if order == 2:
        return skfem.ElementTetP2()
    raise CutfemError(f"order must be 1 or 2, got {order}")


def shape_functions(order: int, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scalar shape functions at reference points X (n, 3): values (n, nloc), grads (n, nloc, 3).

    The local numbering is scikit-fem's (vertices, then edges 01, 12, 02, 03, 13, 23 for P2).
    Points of width 2 are in the reference triangle (:func:`shape_functions_tri`).
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if X.shape[1] == 2:
        return shape_functions_tri(order, X)
    x, y, z = X[:, 0], X[:, 1], X[:, 2]
    l0 = 1.0 - x - y - z
    one, zero = np.ones_like(x), np.zeros_like(x)
    if order == 1:
        phi = np.stack([l0, x, y, z], axis=1)
        g = np.array([[-1, -1, -1], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
        return phi, np.broadcast_to(g, (len(X), 4, 3)).copy()
    if order != 2:
        raise CutfemError(f"order must be 1 or 2, got {order}")
    lam = [l0, x, y, z]
    glam = [np.stack([-one, -one, -one], 1), np.stack([one, zero, zero], 1),
            np.stack([zero, one, zero], 1), np.stack([zero, zero, one], 1)]
    phi, grad = [], []
    for i in range(4):
        phi.append(lam[i] * (2 * lam[i] - 1))
        grad.append((4 * lam[i] - 1)[:, None] * glam[i])
    for i, j in ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)):
        phi.append(4 * lam[i] * lam[j])
        grad.append(4 * (lam[j][:, None] * glam[i] + lam[i][:, None] * glam[j]))
    return np.stack(phi, axis=1), np.stack(grad, axis=1)


def element_geometry(mesh: skfem.MeshTet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Affine maps of the elements: origin (m, 3), Jacobian (m, 3, 3), signed volume (m,).

    ``x = origin + J @ X`` maps reference to physical coordinates. A triangle mesh gives
    origin (m, 2), Jacobian (m, 2, 2) and the signed areas.
    """
    if isinstance(mesh, skfem.MeshTri):
        return element_geometry_tri(mesh)
    p = mesh.p.T
    t = mesh.t.T
    x0 = p[t[:, 0]]
    J = np.stack([p[t[:, 1]] - x0, p[t[:, 2]] - x0, p[t[:, 3]] - x0], axis=2)
    vol = np.linalg.det(J) / 6.0
    return x0, J, vol


@dataclass
class QuadratureSet:
    """Flat quadrature over a set of elements, sorted by element.

    Attributes
    ----------
    element : ndarray (nq,)
        Element of each point (non-decreasing).
    X : ndarray (nq, 3)
        Reference coordinates in that element.
    w : ndarray (nq,)
        Physical weights.
    n_elements : int
        Number of elements of the mesh.
    """

    element: np.ndarray
    X: np.ndarray
    w: np.ndarray
    n_elements: int

    @property
    def starts(self) -> np.ndarray:
        """Index of the first point of each element (``n_elements + 1`` entries)."""
        return np.searchsorted(self.element, np.arange(self.n_elements + 1))

    def element_volume(self) -> np.ndarray:
        """Sum of the weights of each element."""
        return np.bincount(self.element, weights=self.w, minlength=self.n_elements)

    def scaled(self, factor: np.ndarray) -> QuadratureSet:
        """Weights multiplied by a per-element ``factor``."""
        return QuadratureSet(self.element, self.X, self.w * factor[self.element],
                             self.n_elements)

    def padded(self, mesh: skfem.MeshTet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(elements, X (3, n, nqp), W (n, nqp))`` for scikit-fem's ``Basis(quadrature=...)``.

        Weights are reference weights (physical weight divided by ``|det DF|``), padded with
        zero weights to a common number of points.
        """
        elements = np.unique(self.element)
        _, J, vol = element_geometry(mesh)
        ref = 2.0 if isinstance(mesh, skfem.MeshTri) else 6.0     # 1 / reference measure
        starts = self.starts
        counts = starts[1:] - starts[:-1]
        nqp = int(counts.max())
        local = np.arange(len(self.element)) - starts[self.element]
        row = np.searchsorted(elements, self.element)
        X = np.tile(self.X[:1].T[:, :, None], (1, len(elements), nqp))
        W = np.zeros((len(elements), nqp))
        X[:, row, local] = self.X.T
        W[row, local] = self.w / np.abs(ref * vol[self.element])
        return elements, X, W


def element_quadrature(mesh: skfem.MeshTet, degree: int) -> QuadratureSet:
    """Rule of ``degree`` on every whole element (tetrahedra or triangles)."""
    if isinstance(mesh, skfem.MeshTri):
        return element_quadrature_tri(mesh, degree)
    Xr, wr = reference_rule(degree)
    _, _, vol = element_geometry(mesh)
    m = mesh.t.shape[1]
    nq = len(wr)
    element = np.repeat(np.arange(m), nq)
    X = np.tile(Xr, (m, 1))
    w = (6.0 * np.abs(vol))[:, None] * wr[None, :]
    return QuadratureSet(element, X, w.ravel(), m)


def _simplex_pieces_rule(elements, verts, Xr, wr, geometry, m: int) -> QuadratureSet:
    """The reference rule ``(Xr, wr)`` mapped onto simplices ``verts`` (k, d + 1, d) lying in
    the elements ``elements``, as points in those elements' reference coordinates
    (``geometry``: ``(x0, J, _)`` of the mesh's affine maps); points of zero weight dropped."""
    d = verts.shape[2]
    order = np.argsort(elements, kind="stable")
    elements, verts = elements[order], verts[order]
    v0 = verts[:, 0]
    Js = np.stack([verts[:, i + 1] - v0 for i in range(d)], axis=2)              # (k, d, d)
    if d == 2:
        dets = np.abs(Js[:, 0, 0] * Js[:, 1, 1] - Js[:, 0, 1] * Js[:, 1, 0])
    else:
        dets = np.abs(np.linalg.det(Js))
    x = v0[:, None, :] + np.einsum("kij,qj->kqi", Js, Xr)                        # (k, nq, d)
    w = dets[:, None] * wr[None, :]
    x0, J, _ = geometry
    Ji = np.linalg.inv(J[elements])
    X = np.einsum("kij,kqj->kqi", Ji, x - x0[elements][:, None, :])
    keep = w.ravel() > 0
    return QuadratureSet(np.repeat(elements, len(wr))[keep], X.reshape(-1, d)[keep],
                         w.ravel()[keep], m)


def fragment_quadrature(emb, degree: int) -> QuadratureSet:
    """Rule of ``degree`` mapped onto every sub-tetrahedron of ``emb.fragment_tets()``.

    Integrates exactly (to ``degree``) over the material of each copy; elements without material
    get no points. A 2D mesh is integrated over its sub-triangles
    (:func:`fragment_quadrature_tri`).
    """
    if emb.dim == 2:
        return fragment_quadrature_tri(emb, degree)
    mesh = emb.mesh
    elements, verts = emb.fragment_tets()
    elements = np.asarray(elements, dtype=np.int64)
    verts = np.asarray(verts, dtype=float)
    m = mesh.t.shape[1]
    if len(elements) == 0:
        raise CutfemError("the embedded mesh has no material")
    return _simplex_pieces_rule(elements, verts, *reference_rule(degree),
                                element_geometry(mesh), m)


def material_quadrature(emb, degree: int, min_fraction: float = 0.0) -> QuadratureSet:
    """Rule of ``degree`` on the material of every copy, with a floor on its integrated volume.

    The fragment rule of :func:`fragment_quadrature`; a copy whose material volume lies below
    ``min_fraction`` times the volume of its tetrahedron has its weights scaled up to that
    floor, and a copy without sub-tetrahedra (material volume below the float range) gets the
    element rule at the floor. With ``min_fraction = 0`` this is the fragment rule itself.
    """
    mesh = emb.mesh
    _, _, vol = element_geometry(mesh)
    vol = np.abs(vol)
    floor = min_fraction * vol
    q = fragment_quadrature(emb, degree)
    empty = np.setdiff1d(np.arange(len(vol)), q.element)
    if len(empty):  # copies without sub-tetrahedra: the element rule at the floor
        e = element_quadrature(mesh, degree)
        sel = np.isin(e.element, empty)
        el = np.concatenate([q.element, e.element[sel]])
        srt = np.argsort(el, kind="stable")
        q = QuadratureSet(el[srt], np.concatenate([q.X, e.X[sel]])[srt],
                          np.concatenate([q.w, e.w[sel] * min_fraction])[srt], len(vol))
    material = q.element_volume()
    factor = np.where(material < floor, floor / np.maximum(material, 1e-300), 1.0)
    return q.scaled(factor)


def stiffness_quadrature(emb, order: int, integration: str,
                         min_fraction: float) -> QuadratureSet:
    """The quadrature of the elastic energy.

    ``integration="element"``: each copy integrates its whole tetrahedron (degree ``2(order-1)``,
    exact for the linear stiffness). ``"fragment"``: the material only (P1: one point with the
    material volume as weight, exact because F is constant; P2: the fragment rule). In fragment
    mode the weights of a copy are scaled up so that its integrated volume is at least
    ``min_fraction`` times the volume of its tetrahedron (:func:`material_quadrature`).
    """
    mesh = emb.mesh
    degree = 1 if order == 1 else 2
    if integration == "element":
        return element_quadrature(mesh, degree)
    if integration != "fragment":
        raise CutfemError(f"integration must be 'element' or 'fragment', got {integration!r}")
    if order == 1:
        _, _, vol = element_geometry(mesh)
        q = element_quadrature(mesh, 1)
        q.w = np.maximum(np.asarray(emb.material_volume, dtype=float),
                         min_fraction * np.abs(vol))
        return q
    return material_quadrature(emb, degree, min_fraction)


# ------------------------------------------------------------------ triangles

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
    return _simplex_pieces_rule(elements, verts, *reference_rule_tri(degree),
                                element_geometry_tri(mesh), mesh.t.shape[1])


def segment_rule(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre rule on [0, 1] exact to ``degree``: ``(s (n,), w (n,))``, weights sum 1."""
    n = max(1, (degree + 2) // 2)
    s, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (s + 1), 0.5 * w
