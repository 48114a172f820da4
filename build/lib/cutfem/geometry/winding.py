"""Exact winding number of a closed triangulated surface around a point."""

from __future__ import annotations

import numpy as np

from .exact import homogeneous_from_floats
from .planar import orient2d
from .polyhedron import det4


def _o2_perturbed(a, b, q):
    """Sign of orient2d(a, b, q + (eps, eps^2)) in (y, z): the point is moved symbolically."""
    s = orient2d(a, b, q)
    if s:
        return s
    # d/d(qy) of orient2d(a, b, q) is -(bz - az); d/d(qz) is (by - ay)  (a, b with w > 0)
    dz = b[1] * a[2] - a[1] * b[2]
    if dz:
        return -1 if dz > 0 else 1
    dy = b[0] * a[2] - a[0] * b[2]
    return (dy > 0) - (dy < 0)


def _o3(a, b, c, d) -> int:
    """Sign of det[b - a, c - a, d - a] for homogeneous points (W > 0)."""
    det = det4([a, b, c, d])
    return (det < 0) - (det > 0)      # det4 of rows (x, y, z, w) has the opposite sign


def winding_number(q, points: np.ndarray, tris: np.ndarray) -> int:
    """Winding number of the oriented closed surface ``(points, tris)`` around ``q``.

    ``q`` is a homogeneous point ``(X, Y, Z, W)`` that must not lie on the surface. A ray from
    ``q`` along +x is cast; ties where it meets an edge or a vertex are broken by symbolic
    perturbation of ``q``, so every decision is exact and consistent between neighbouring
    triangles.
    """
    qf = np.array([q[0] / q[3], q[1] / q[3], q[2] / q[3]])   # int / int: no overflow
    P = points[tris]                                     # (t, 3, 3)
    lo, hi = P.min(axis=1), P.max(axis=1)
    # widen generously: a candidate test may only keep too many, never too few
    cand = np.flatnonzero((lo[:, 1] <= np.nextafter(qf[1], np.inf) + abs(qf[1]) * 1e-9 + 1e-300)
                          & (hi[:, 1] >= qf[1] - abs(qf[1]) * 1e-9 - 1e-300)
                          & (lo[:, 2] <= qf[2] + abs(qf[2]) * 1e-9 + 1e-300)
                          & (hi[:, 2] >= qf[2] - abs(qf[2]) * 1e-9 - 1e-300)
                          & (hi[:, 0] >= qf[0] - abs(qf[0]) * 1e-9 - 1e-300))
    q2 = (q[1], q[2], q[3])
    total = 0
    cache = {}

    def hv(i):
        h = cache.get(i)
        if h is None:
            h = cache[i] = homogeneous_from_floats(points[i])
        return h

    for t in cand:
        a, b, c = (hv(i) for i in tris[t])
        a2, b2, c2 = (a[1], a[2], a[3]), (b[1], b[2], b[3]), (c[1], c[2], c[3])
        o = orient2d(a2, b2, c2)
        if o == 0:
            continue
        if (_o2_perturbed(a2, b2, q2) != o or _o2_perturbed(b2, c2, q2) != o
                or _o2_perturbed(c2, a2, q2) != o):
            continue
        s = _o3(a, b, c, q)
        if s == 0:
            raise ValueError("point lies on the surface")
        if s != o:       # the ray along +x meets the triangle in front of q
            total += o
    return total
