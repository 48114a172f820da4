"""scikit-fem bases on the embedded mesh, for users' own forms (``skfem.asm``).

:func:`cell_basis` returns a :class:`skfem.CellBasis` on the simulation mesh ``emb.mesh``
(duplicated nodes across cuts, one element per copy) whose quadrature integrates either every
copy's whole tetrahedron (``integration="element"``) or only its material fragment
(``"fragment"``, exact to the rule's degree on the sub-tetrahedra of every copy, with the
``min_fraction`` floor of :func:`~cutfem.fem.quadrature.material_quadrature`).
:func:`surface_basis` returns a basis whose quadrature points lie on the material surface (or
the part of it in a region): integrals over the cut faces, the carved boundary and the
remaining box faces, with the outward unit normal available as ``w.n`` as in a
:class:`skfem.FacetBasis`. A form written for scikit-fem's own bases runs on both unchanged.

See ``docs/plugin.md``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import skfem
from skfem.element import DiscreteField
from skfem.quadrature import get_quadrature
from skfem.refdom import RefTri

from ..errors import CutfemError
from .problem import DEFAULT_MIN_FRACTION
from .quadrature import element_geometry, material_quadrature, scalar_element
from .regions import Everywhere, mesh_bounds, select_triangles


def _as_element(element) -> skfem.Element:
    if element is None:
        return scalar_element(1)
    if isinstance(element, (int, np.integer)):
        return scalar_element(int(element))
    if isinstance(element, skfem.Element):
        return element
    raise CutfemError(f"element must be a scikit-fem Element or an order (1, 2), got "
                      f"{element!r}")


def _check_tet_mesh(emb) -> skfem.MeshTet:
    mesh = emb.mesh
    if not isinstance(mesh, skfem.MeshTet):
        raise CutfemError(f"the plug-in bases need a tetrahedral embedded mesh, got "
                          f"{type(mesh).__name__}")
    return mesh


def _default_degree(elem: skfem.Element, degree: int | None) -> int:
    """scikit-fem's default (twice the element's polynomial degree) unless given."""
    if degree is None:
        return 2 * int(elem.maxdeg)
    degree = int(degree)
    if degree < 0:
        raise CutfemError(f"degree must be >= 0, got {degree}")
    return degree


def cell_basis(emb, element: skfem.Element | int | None = None, *,
               integration: str = "fragment", degree: int | None = None,
               min_fraction: float = DEFAULT_MIN_FRACTION) -> skfem.CellBasis:
    """A :class:`skfem.CellBasis` on ``emb.mesh`` that integrates the material.

    Parameters
    ----------
    emb : EmbeddedMesh
    element : skfem.Element or 1 or 2, optional
        Any scikit-fem tetrahedral element (``ElementVector(ElementTetP2())`` for elasticity);
        an integer is the scalar P1 / P2 element (default P1).
    integration : ``"fragment"`` or ``"element"``
        ``"fragment"``: only each copy's material (the rule of ``degree`` mapped onto the
        sub-tetrahedra of :meth:`~cutfem.EmbeddedMesh.fragment_tets`); ``"element"``: every copy
        integrates its whole tetrahedron (scikit-fem's rule of ``degree``).
    degree : int, optional
        Polynomial degree integrated exactly (default ``2 * element.maxdeg``, scikit-fem's
        default). Fragment degrees 3 and 4 are raised to 5 (positive weights).
    min_fraction : float
        Fragment integration: a copy's integrated volume is at least this fraction of its
        tetrahedron's (weights scaled up), as in :class:`~cutfem.fem.Problem`; 0 integrates the
        exact material. Default 1e-3.

    Returns
    -------
    skfem.CellBasis
        Over the copies that hold material (``basis.tind``), with the global DOF numbering of
        ``element`` on ``emb.mesh``: ``skfem.asm`` returns full-size matrices and vectors.
    """
    mesh = _check_tet_mesh(emb)
    elem = _as_element(element)
    deg = _default_degree(elem, degree)
    if integration == "element":
        return skfem.CellBasis(mesh, elem, intorder=deg)
    if integration != "fragment":
        raise CutfemError(f"integration must be 'element' or 'fragment', got {integration!r}")
    if not (0.0 <= min_fraction <= 1.0):
        raise CutfemError(f"min_fraction must lie in [0, 1], got {min_fraction}")
    q = material_quadrature(emb, deg, float(min_fraction))
    elements, X, W = q.padded(mesh)
    return skfem.CellBasis(mesh, elem, quadrature=(X, W), elements=elements)


class SurfaceBasis(skfem.CellBasis):
    """A cell basis whose quadrature points lie on material-surface triangles.

    Forms see ``w.x`` (points on the surface), ``w.n`` (outward unit normal of the material),
    ``w.h`` (size of the holding copy) and the values and gradients of the holding copy's basis
    functions: ``asm`` over it integrates over the selected surface, like a
    :class:`skfem.FacetBasis` does over mesh facets.

    Attributes
    ----------
    triangles : ndarray (m,)
        The material-surface triangles integrated over (indices into
        ``emb.material_surface().triangles``).
    area : float
        Their total rest area.
    """

    def __init__(self, mesh, elem, quadrature, elements, normals, triangles, area):
        super().__init__(mesh, elem, quadrature=quadrature, elements=elements)
        self.normals = DiscreteField(normals)
        self.triangles = triangles
        self.area = float(area)

    def default_parameters(self):
        """``x``, ``h`` as for a cell basis, and ``n``, the outward unit normal."""
        return {**super().default_parameters(), "n": self.normals}


def surface_basis(emb, element: skfem.Element | int | None = None, *, region=None,
                  normal: Sequence[float] | None = None,
                  degree: int | None = None) -> SurfaceBasis:
    """A basis for integrals over the material surface, or the part of it in ``region``.

    Parameters
    ----------
    emb : EmbeddedMesh
    element : skfem.Element or 1 or 2, optional
        As in :func:`cell_basis`; use the same element as the cell basis the forms are
        combined with, so the DOF numbering agrees.
    region : region, optional
        Surface triangles whose centroid lies in it: a :class:`~cutfem.fem.regions.Region`,
        ``"x-"``-style side of the mesh's bounding box, or the dictionary form
        (``{"box": ...}``, ``{"plane": ...}``); default the whole material surface (outer
        boundary, cut faces of both sides, carved boundary).
    normal : (3,), optional
        Keep only triangles with this outward normal (as for tractions).
    degree : int, optional
        Degree of the triangle rule (default ``2 * element.maxdeg``).

    Returns
    -------
    SurfaceBasis

    Raises
    ------
    RegionError
        When the region selects no surface triangle.
    """
    mesh = _check_tet_mesh(emb)
    elem = _as_element(element)
    deg = _default_degree(elem, degree)
    surf = emb.material_surface()
    pts = np.asarray(surf.points, float)
    if region is None and normal is None:
        tri_ids = np.arange(len(surf.triangles))
    else:
        tri_ids = select_triangles(surf, Everywhere() if region is None else region, normal,
                                   bounds=mesh_bounds(mesh.p.T))
    if region is None and normal is None and len(tri_ids) == 0:
        raise CutfemError("the embedded mesh has no material surface")
    tri = np.asarray(surf.triangles)[tri_ids]
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    cross = np.cross(b - a, c - a)
    area2 = np.linalg.norm(cross, axis=1)
    keep = area2 > 0
    tri_ids, cross, area2 = tri_ids[keep], cross[keep], area2[keep]
    n_tri = cross / area2[:, None]
    Xr, wr = get_quadrature(RefTri, deg)                            # (2, nq), sum 1/2
    xi = np.vstack([1 - Xr[0] - Xr[1], Xr[0], Xr[1]]).T             # (nq, 3)
    bary = np.asarray(surf.triangle_bary, float)[tri_ids]           # (m, 3, 4)
    X = np.einsum("qv,tvk->tqk", xi, bary[:, :, 1:]).reshape(-1, 3)  # parent reference coords
    el = np.repeat(np.asarray(surf.triangle_element, np.int64)[tri_ids], len(wr))
    w_phys = (area2[:, None] * wr[None, :]).ravel()
    nq = np.repeat(n_tri, len(wr), axis=0)
    order = np.argsort(el, kind="stable")
    el, X, w_phys, nq = el[order], X[order], w_phys[order], nq[order]
    elements, starts = np.unique(el, return_index=True)
    counts = np.diff(np.r_[starts, len(el)])
    npad = int(counts.max())
    row = np.repeat(np.arange(len(elements)), counts)
    local = np.arange(len(el)) - starts[row]
    _, _, vol = element_geometry(mesh)
    XX = np.repeat(X[starts].T[:, :, None], npad, axis=2)           # pads: a real point
    WW = np.zeros((len(elements), npad))
    NN = np.repeat(nq[starts].T[:, :, None], npad, axis=2)
    XX[:, row, local] = X.T
    WW[row, local] = w_phys / np.abs(6.0 * vol[el])
    NN[:, row, local] = nq.T
    return SurfaceBasis(mesh, elem, (XX, WW), elements, NN, tri_ids,
                        0.5 * float(area2.sum()))


__all__ = ["SurfaceBasis", "cell_basis", "surface_basis"]
