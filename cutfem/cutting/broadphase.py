"""Broad phase: which tetrahedra (or copies) a cutting triangle may touch.

A float filter, vectorised over all elements: bounding boxes, then the side of the triangle's
plane with a margin far above any rounding error. It may keep too many candidates, never too
few; the exact tests in :mod:`cutfem.cutting.cells` decide.
"""

from __future__ import annotations

import numpy as np


def candidates(lo: np.ndarray, hi: np.ndarray, verts: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """Indices of elements that may meet a triangle.

    Parameters
    ----------
    lo, hi : ndarray (m, 3)
        Element bounding boxes (exact: computed from float vertices).
    verts : ndarray (m, 4, 3)
        Element vertices.
    tri : ndarray (3, 3)
        Triangle vertices (floats, exact).
    """
    tlo, thi = tri.min(axis=0), tri.max(axis=0)
    near = np.flatnonzero(np.all(lo <= thi, axis=1) & np.all(hi >= tlo, axis=1))
    if len(near) == 0:
        return near
    a = tri[0]
    u, v = tri[1] - a, tri[2] - a
    n = np.cross(u, v)
    rel = verts[near] - a                                   # (k, 4, 3)
    s = rel @ n
    # |error| <= c * eps * |u| |v| |x - a|; 1e-9 is many orders above that
    margin = 1e-9 * np.linalg.norm(u) * np.linalg.norm(v) * np.abs(rel).sum(axis=2)
    keep = np.any(s <= margin, axis=1) & np.any(s >= -margin, axis=1)
    return near[keep]
