"""Material points of a cut mesh seen at node positions: where a world point is in the rest
configuration, and where a rest point is now (used by :class:`cutfem.cutting.blade.BladeTrack` to
convect the front of an incision with the material)."""

from __future__ import annotations

import numpy as np

from ..errors import CutError
from .distribution import copies_meeting_box


def material_points(emb, points: np.ndarray, positions: np.ndarray | None) -> np.ndarray:
    """Rest positions of the material points at world ``points`` (rows of NaN outside the
    material), for node ``positions`` (None: at rest).

    Float barycentric coordinates in the deformed tetrahedra of the copies; where copies
    overlap (both sides of a cut), the copy whose material holds the rest point is taken
    (decided exactly by :meth:`EmbeddedMesh.locate`).
    """
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    if positions is None:
        return _in_material(emb, pts)
    X = emb.mesh.p.T
    near = copies_meeting_box(emb.copy_nodes, positions, pts.min(axis=0), pts.max(axis=0))
    nodes = np.asarray(emb.copy_nodes)[near]
    cur = positions[nodes]                                   # (n_near, 4, 3)
    lo, hi = cur.min(axis=1), cur.max(axis=1)
    out = np.full((len(pts), 3), np.nan)
    for k, p in enumerate(pts):
        cand = np.flatnonzero(np.all((lo <= p) & (hi >= p), axis=1))
        for j in cand.tolist():
            c = int(near[j])
            lam = _barycentric(cur[j], p)
            if lam is None or lam.min() < -1e-12:
                continue
            rest = lam @ X[nodes[j]]
            try:
                found, _ = emb.locate(rest)
            except CutError:
                continue
            if int(found[0]) == c:
                out[k] = rest
                break
    return out


def _in_material(emb, pts: np.ndarray) -> np.ndarray:
    out = np.full((len(pts), 3), np.nan)
    for k, p in enumerate(pts):
        try:
            emb.locate(p)
        except CutError:
            continue
        out[k] = p
    return out


def current_positions(emb, rest: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """World positions of material points given at rest (every row in the material)."""
    elements, bary = emb.locate(rest)
    return np.einsum("nk,nkd->nd", bary, positions[np.asarray(emb.copy_nodes)[elements]])


def _barycentric(tet: np.ndarray, p: np.ndarray) -> np.ndarray | None:
    A = np.vstack([tet.T, np.ones(4)])
    try:
        return np.linalg.solve(A, np.append(p, 1.0))
    except np.linalg.LinAlgError:
        return None


__all__ = ["current_positions", "material_points"]
