"""Exact winding number of a closed triangulated surface around a point."""

from __future__ import annotations

import numpy as np

from .exact import homogeneous_from_floats


def _o2(a, b, c):
    # orientation of homogeneous 2D points (y, z, w)
    det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
           + a[2] * (b[0] * c[1] - b[1] * c[0]))
    return (det > 0) - (det < 0)


def _o2_perturbed(a, b, q):
    """Sign of orient2d(a, b, q + (eps, eps^2)) in (y, z): the point is moved symbolically."""
    s = _o2(a, b, q)
    if s:
        return s
    # d/d(qy) of orient2d(a, b, q) is -(bz - az); d/d(qz) is (by - ay)  (a, b with w > 0)
    dz = b[1] * a[2] - a[1] * b[2]
    if dz:
        return -1 if dz > 0 else 1
    dy = b[0] * a[2] - a[0] * b[2]
    return (dy > 0) - (dy < 0)


def _o3(a, b, c, d):
    rows = [a, b, c, d]
    m = [[r[k] for k in range(4)] for r in rows]
    total = 0
    for col in range(4):
        minor = [[m[r][k] for k in range(4) if k != col] for r in range(1, 4)]
        d3 = (minor[0][0] * (minor[1][1] * minor[2][2] - minor[1][2] * minor[2][1])
              - minor[0][1] * (minor[1][0] * minor[2][2] - minor[1][2] * minor[2][0])
              + minor[0][2] * (minor[1][0] * minor[2][1] - minor[1][1] * minor[2][0]))
        total += (-1) ** col * m[0][col] * d3
    # det4 of rows (x, y, z, w) is minus det[b - a, c - a, d - a] times the w's
    return -((total > 0) - (total < 0))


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
        o = _o2(a2, b2, c2)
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
