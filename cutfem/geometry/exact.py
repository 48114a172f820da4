"""Exact conversion of floats to rationals and exact, filtered orientation predicates.

A float is a dyadic rational, so every input coordinate has an exact rational value. Points are
held as canonical integer homogeneous coordinates ``(X, Y, Z, W)`` with ``W > 0`` and
``gcd(X, Y, Z, W) == 1``: equal points have equal tuples, which makes them usable as keys.
"""

from __future__ import annotations

from fractions import Fraction
from math import gcd

import numpy as np

# Shewchuk's static error bound for the 3x3 orientation determinant in float64.
_ORIENT3D_BOUND = 7.771561172376103e-16


def float_to_fraction(x: float) -> Fraction:
    """Exact rational value of a finite float."""
    return Fraction(*float(x).as_integer_ratio())


def canonical(h: tuple[int, ...]) -> tuple[int, ...]:
    """Divide an integer homogeneous tuple by the gcd of its entries (W keeps its sign)."""
    g = gcd(*h)
    if g > 1:
        return tuple(v // g for v in h)
    return tuple(h)


def homogeneous_from_fractions(xyz) -> tuple[int, int, int, int]:
    """Canonical ``(X, Y, Z, W)`` of a point given by three rationals (or ints/floats)."""
    fr = [x if isinstance(x, Fraction) else Fraction(x) for x in xyz]
    w = 1
    for f in fr:
        w = w * f.denominator // gcd(w, f.denominator)
    return canonical(tuple(f.numerator * (w // f.denominator) for f in fr) + (w,))


def homogeneous_from_floats(p) -> tuple[int, int, int, int]:
    """Canonical homogeneous coordinates of a float point, exactly.

    :func:`homogeneous_from_fractions` of the floats, without fractions: every float is
    ``n / 2^k`` in lowest terms, so the least common denominator is the largest ``2^k``, and
    the tuple is canonical (gcd 1) as it stands: its ``W`` is that power of two and the
    coordinate that has it keeps an odd numerator (or ``W = 1``).
    """
    r = [float(x).as_integer_ratio() for x in p]
    w = max(d for _, d in r)
    return tuple(n * (w // d) for n, d in r) + (w,)






def _orient3d_exact(a, b, c, d) -> int:
    fa = [float_to_fraction(v) for v in a]
    fb = [float_to_fraction(v) for v in b]
    fc = [float_to_fraction(v) for v in c]
    fd = [float_to_fraction(v) for v in d]
    u = [fb[i] - fa[i] for i in range(3)]
    v = [fc[i] - fa[i] for i in range(3)]
    w = [fd[i] - fa[i] for i in range(3)]
    det = (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
           + u[2] * (v[0] * w[1] - v[1] * w[0]))
    return (det > 0) - (det < 0)


def orient3d(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Exact sign of ``det[b-a, c-a, d-a]`` for arrays of points of shape (n, 3).

    Positive when ``d`` lies on the side of plane ``abc`` that makes ``abcd`` a positively
    oriented tetrahedron. Decided in float64 where Shewchuk's static error bound allows and
    exactly in rational arithmetic elsewhere, so the answer is always exact.
    """
    a, b, c, d = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (a, b, c, d))
    u, v, w = b - a, c - a, d - a
    t1 = v[:, 1] * w[:, 2] - v[:, 2] * w[:, 1]
    t2 = v[:, 0] * w[:, 2] - v[:, 2] * w[:, 0]
    t3 = v[:, 0] * w[:, 1] - v[:, 1] * w[:, 0]
    det = u[:, 0] * t1 - u[:, 1] * t2 + u[:, 2] * t3
    perm = (np.abs(u[:, 0]) * (np.abs(v[:, 1] * w[:, 2]) + np.abs(v[:, 2] * w[:, 1]))
            + np.abs(u[:, 1]) * (np.abs(v[:, 0] * w[:, 2]) + np.abs(v[:, 2] * w[:, 0]))
            + np.abs(u[:, 2]) * (np.abs(v[:, 0] * w[:, 1]) + np.abs(v[:, 1] * w[:, 0])))
    # Shewchuk's bound already covers the rounding of the differences b - a, c - a, d - a.
    sign = np.sign(det).astype(np.int64)
    uncertain = (~np.isfinite(det)) | (np.abs(det) <= _ORIENT3D_BOUND * perm)
    for i in np.flatnonzero(uncertain):
        sign[i] = _orient3d_exact(a[i], b[i], c[i], d[i])
    return sign


def plane_through(a, b, c) -> tuple[int, int, int, int] | None:
    """Integer plane ``(p0, p1, p2, p3)`` through three homogeneous points, or None if collinear.

    ``p0 X + p1 Y + p2 Z + p3 W`` vanishes at the three points; the coefficients are the signed
    3x3 minors of the 3x4 matrix of the points, divided by their gcd. The sign is that of the
    right-handed normal ``(b - a) x (c - a)``.
    """
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    cx, cy, cz, cw = c
    # 2x2 minors of rows b, c, then each 3x3 minor along row a
    xy, xz, xw = bx * cy - by * cx, bx * cz - bz * cx, bx * cw - bw * cx
    yz, yw, zw = by * cz - bz * cy, by * cw - bw * cy, bz * cw - bw * cz
    coef = (ay * zw - az * yw + aw * yz, -(ax * zw - az * xw + aw * xz),
            ax * yw - ay * xw + aw * xy, -(ax * yz - ay * xz + az * xy))
    if coef[0] == 0 and coef[1] == 0 and coef[2] == 0:
        return None
    return canonical(tuple(coef))


def plane_key(plane) -> tuple[int, int, int, int]:
    """Orientation-free identity of a plane: canonical, first nonzero normal entry positive."""
    for v in plane[:3]:
        if v != 0:
            return tuple(plane) if v > 0 else tuple(-x for x in plane)
    raise ValueError("degenerate plane")
