"""Point location in an embedded mesh: the copy whose material holds a rest point, exactly.

The one implementation behind :meth:`cutfem.EmbeddedMesh.locate` and :func:`cutfem.locate`,
used by probes, point loads and springs.

Rule for points on a boundary. A point belongs to the **lowest-numbered copy whose closed
material cell contains it**. Closed means a cell includes its boundary, so a point on a cut, on a
face or edge between tetrahedra, or on a mesh node belongs to every cell around it, and the rule
picks one of them deterministically. Copies are numbered tetrahedron by tetrahedron (the copies of
tetrahedron ``t`` come before those of ``t + 1``) and, within a tetrahedron, by cell, so the rule
reads: the lowest original tetrahedron whose closed material holds the point, and in it the lowest
material cell. A point in no material (outside the mesh, or in carved-away space) is an error.

Every inside/outside decision is exact: the float k-d tree and bounding boxes only narrow the
candidates (a superset), the closed-tetrahedron test uses the exact :func:`orient3d`, and a cut
tetrahedron's pieces are tested against their exact facet planes. A 2D mesh is located the same
way with triangles, :func:`~cutfem.geometry.polygon.orient2d` and the pieces' edge lines.
"""

from __future__ import annotations

import numpy as np

from ..errors import CutError
from ..geometry.exact import homogeneous_from_floats, orient3d
from ..geometry.polygon import orient2d


def locate(emb, points) -> tuple[np.ndarray, np.ndarray]:
    """The copy whose material holds each rest-space point, and the point's barycentrics.

    Parameters
    ----------
    emb : EmbeddedMesh
    points : array_like (n, 3) or (3,)
        Rest-space points ((n, 2) for a 2D mesh).

    Returns
    -------
    elements : ndarray (n,)
        The lowest copy whose closed material cell contains each point (see the module notes).
    bary : ndarray (n, 4)
        ``x = sum_i bary[i] * x[mesh.t[i, element]]`` ((n, 3) for a 2D mesh).

    Raises
    ------
    CutError
        For points that are not finite or lie in no material.
    """
    top = emb.topology
    dim = top.X.shape[1]
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    if pts.ndim != 2 or pts.shape[1] != dim or not np.all(np.isfinite(pts)):
        raise CutError(f"locate: points must be finite with shape (n, {dim}), got {pts.shape}")
    point, tet = _tets_holding(top, pts)
    elements = np.full(len(pts), -1, dtype=np.int64)
    tets = np.full(len(pts), -1, dtype=np.int64)
    plain = ~emb.cut_mask()[tet]
    # the lowest uncut tetrahedron holding each point (its one copy is all material)
    first_plain = np.full(len(pts), np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(first_plain, point[plain], tet[plain])
    # cut tetrahedra below it are decided exactly, lowest first (pairs are sorted)
    for n, t in zip(point[~plain].tolist(), tet[~plain].tolist(), strict=True):
        if tets[n] >= 0 or t > first_plain[n]:
            continue
        cell = _lowest_cell_holding(emb.states[t], homogeneous_from_floats(pts[n]))
        if cell is not None:
            tets[n], elements[n] = t, emb.copy_of(t, cell)
    rest = (tets < 0) & (first_plain < np.iinfo(np.int64).max)
    tets[rest] = first_plain[rest]
    elements[rest] = emb.copy_offset[first_plain[rest]]
    missing = np.flatnonzero(tets < 0)
    if len(missing):
        n = int(missing[0])
        raise CutError(f"locate: point {n} {pts[n].tolist()} lies in no material")
    X = top.XT[tets]                                          # (n, dim + 1, dim)
    A = np.concatenate([np.swapaxes(X, 1, 2), np.ones((len(pts), 1, dim + 1))], axis=1)
    b = np.concatenate([pts, np.ones((len(pts), 1))], axis=1)
    return elements, np.linalg.solve(A, b[:, :, None])[:, :, 0]


def _tets_holding(top, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(point, tetrahedron) pairs where the closed rest tetrahedron contains the point, sorted
    by point then tetrahedron."""
    point, tet = top.index.near_points(pts)
    p = pts[point]
    box = np.all(top.lo[tet] <= p, axis=1) & np.all(top.hi[tet] >= p, axis=1)
    point, tet, p = point[box], tet[box], p[box]
    V = top.XT[tet]                                     # (k, dim + 1, dim), positively oriented
    k = V.shape[1]
    orient = orient3d if k == 4 else orient2d
    inside = np.ones(len(tet), dtype=bool)
    for i in range(k):
        corners = [p if j == i else V[:, j] for j in range(k)]
        inside &= orient(*corners) >= 0
    return point[inside], tet[inside]


def _lowest_cell_holding(state, h: tuple) -> int | None:
    """The lowest material cell of a tetrahedron's state whose closed pieces hold ``h``."""
    best = None
    for pc, cell in zip(state.pieces, state.piece_cell, strict=True):
        if not state.cell_material[cell] or (best is not None and cell >= best):
            continue
        # the piece's closed half-spaces (or half-planes): each facet's integer form at h
        if all(f.side * sum(a * b for a, b in zip(k, h, strict=True)) >= 0
               for k, f in pc.facets.items()):
            best = cell
    return best
