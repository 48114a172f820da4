"""Locating rest-space points in the embedded mesh as (element, barycentric coordinates)."""

from __future__ import annotations

import numpy as np

from ..errors import CutfemError


def barycentric(mesh, elements: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Barycentric coordinates (n, 4) of points x (n, 3) in elements (n,) of a MeshTet."""
    p = mesh.p.T
    t = mesh.t.T[np.asarray(elements)]
    x0 = p[t[:, 0]]
    J = np.stack([p[t[:, 1]] - x0, p[t[:, 2]] - x0, p[t[:, 3]] - x0], axis=2)
    lam = np.linalg.solve(J, (np.asarray(x, float) - x0)[..., None])[..., 0]
    return np.column_stack([1.0 - lam.sum(axis=1), lam])


def locate(emb, points, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Element and barycentric coordinates of rest points.

    Parameters
    ----------
    emb : EmbeddedMesh
    points : array (n, 3)
    tol : float
        Points up to ``tol`` (in barycentric units) outside an element still count as inside.

    Returns
    -------
    elements : ndarray (n,)
    bary : ndarray (n, 4)

    Notes
    -----
    On a cut mesh the copy whose material cell contains the point is chosen exactly by
    :meth:`cutfem.EmbeddedMesh.locate`. On an uncut mesh, where several elements contain a point
    (a shared face or vertex), the one the point is deepest inside wins.

    Raises
    ------
    CutfemError
        If a point lies in no element.
    """
    if hasattr(emb, "locate") and emb.cut_tetrahedra():
        return emb.locate(points)          # exact: the copy whose material holds the point
    mesh = emb.mesh
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    if pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
        raise CutfemError(f"locate: points must be finite with shape (n, 3), got {pts.shape}")
    p = mesh.p.T
    t = mesh.t.T
    corners = p[t]                                        # (m, 4, 3)
    lo, hi = corners.min(axis=1), corners.max(axis=1)
    pad = 1e-9 * (hi - lo).max(axis=1, keepdims=True) + 1e-300
    frac = np.asarray(emb.material_fraction, dtype=float)
    elements = np.empty(len(pts), dtype=np.int64)
    bary = np.empty((len(pts), 4))
    for i, x in enumerate(pts):
        cand = np.flatnonzero(np.all((x >= lo - pad) & (x <= hi + pad), axis=1))
        if len(cand):
            b = barycentric(mesh, cand, np.broadcast_to(x, (len(cand), 3)))
            depth = b.min(axis=1)
            inside = depth >= -tol
            cand, b, depth = cand[inside], b[inside], depth[inside]
        if len(cand) == 0:
            raise CutfemError(f"locate: point {i} at {x.tolist()} lies in no element")
        best = np.lexsort((-depth, -frac[cand]))[0]
        elements[i] = cand[best]
        bary[i] = b[best]
    return elements, bary
