"""Shared helpers for the cutting tests."""

from __future__ import annotations

import numpy as np


def square(axis: int, x: float, lo: float = -1.0, hi: float = 3.0):
    """Two triangles spanning the plane ``coord[axis] = x`` over [lo, hi]^2."""
    q = np.array([[lo, lo], [hi, lo], [hi, hi], [lo, hi]], float)
    return np.insert(q, axis, x, axis=1), np.array([[0, 1, 2], [0, 2, 3]])


def merge(*surfaces):
    """One triangle soup from several."""
    pts, tris, n = [], [], 0
    for p, t in surfaces:
        pts.append(np.asarray(p, float))
        tris.append(np.asarray(t) + n)
        n += len(p)
    return np.vstack(pts), np.vstack(tris)


def octahedron(c, r):
    """Closed, outward oriented octahedron of centre c and radius r."""
    c = np.asarray(c, float)
    p = np.array([[r, 0, 0], [-r, 0, 0], [0, r, 0], [0, -r, 0], [0, 0, r], [0, 0, -r]]) + c
    t = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                  [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return p, t
