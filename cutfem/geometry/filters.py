"""Certified float64 filters for signs of small integer determinants, with the exact fallback.

Every topological decision of the compiled kernel (:mod:`cutfem.geometry.ckernel`, sources in
``src/ckernel/``) is the sign of a determinant of integer rows: plane coefficients
(``a, b, c, d``) or homogeneous points (``X, Y, Z, W``). The rows are held twice: exactly, as
Python integers, and as float64 rows scaled by a power of two (which changes no sign) so that
their largest entry lies in ``[0.5, 1]``. A sign is taken from the float evaluation when its
magnitude exceeds a certified bound on the rounding error, and from the exact integers
otherwise.

The bound. Each float entry is the correctly rounded scaled integer, so it carries a relative
error of at most ``u = 2^-53`` (entries that would leave the normal range are not filtered: a row
holding a nonzero entry below ``2^-900`` after scaling is marked unfilterable, and every sign
that involves it is computed exactly). A determinant of order ``k`` expanded as a sum of
``k!`` products of ``k`` entries is evaluated with at most ``k`` input roundings,
``2 (k - 1)`` rounded products and differences inside the minors and ``k! - 1`` rounded
additions of the products, so that for ``k <= 4`` every elementary product carries at most
``14`` factors ``(1 + d)``, ``|d| <= u``, and the computed value differs from the exact one by
at most ``gamma_14 * perm(|M|)``, ``gamma_14 = 14 u / (1 - 14 u)``, where ``perm(|M|)`` is the
permanent of the entries' magnitudes (computed alongside with the same rounding, hence at least
``(1 - gamma_14)`` times its exact value). The filter uses ``2^-48 perm = 32 u perm``, more than
twice that, plus ``2^-1000`` for products that fall below the normal range. A sign is decided in
float only when ``|det| > 2^-48 perm + 2^-1000``; otherwise the exact integers decide. The bound
is dimension-generic: the same constants serve orders 2, 3 and 4 (2D kernels: orient2d of
homogeneous points is an order-3 determinant).

Counters (:func:`stats`, :func:`reset_stats`) record how many signs each way was taken.
"""

from __future__ import annotations

import threading
from functools import lru_cache

import numpy as np

from .polyhedron import det4

#: Relative bound on the rounding error of an order <= 4 determinant (see the module doc).
REL_BOUND = 2.0 ** -48
#: Absolute term for products below the normal float range.
ABS_BOUND = 2.0 ** -1000
#: Scaled entries below this (but nonzero) make a row unfilterable.
TINY_ENTRY = 2.0 ** -900

_STATS = np.zeros(3, dtype=np.int64)   # [in float, exactly, 0 by construction (no arithmetic)]
# the kernel's threads call back for exact signs concurrently: each count a locked update
_STATS_LOCK = threading.Lock()


@lru_cache(maxsize=1 << 18)
def float_row(row: tuple) -> tuple[tuple[float, ...], bool]:
    """Scaled float64 copy of an integer row and whether the filter may use it.

    The row is divided by ``2^m`` with ``m`` the bit length of its largest entry (the quotient
    of two integers is correctly rounded in Python), so the largest entry lies in ``[0.5, 1)``
    and no sign changes.
    """
    m = max(abs(int(v)).bit_length() for v in row)
    den = 1 << m
    out = tuple(int(v) / den for v in row)
    ok = m > 0 and all(v == 0 or abs(f) >= TINY_ENTRY for v, f in zip(row, out, strict=True))
    return out, ok


def float_rows(rows) -> tuple[np.ndarray, np.ndarray]:
    """:func:`float_row` of every row: ``(values (n, k), filterable (n,))``."""
    vals, oks = [], []
    for r in rows:
        v, ok = float_row(r)
        vals.append(v)
        oks.append(ok)
    width = len(rows[0]) if rows else 4
    return np.array(vals, dtype=np.float64).reshape(-1, width), np.array(oks, dtype=np.bool_)


def sign(x: int) -> int:
    return (x > 0) - (x < 0)


def det3(a, b, c) -> int:
    """Exact determinant of three integer rows of length 3 (the first three entries used)."""
    return (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]))


def meet(p, q, r) -> tuple[int, int, int, int]:
    """Homogeneous point ``h`` common to three integer planes, with ``s . h = det[p; q; r; s]``
    for every plane ``s`` and ``h[3] = det3`` of the three normals (not canonical: the sign
    of ``W`` is that of the normals' determinant)."""
    p0, p1, p2, p3 = p
    q0, q1, q2, q3 = q
    r0, r1, r2, r3 = r
    # 2x2 minors of rows q, r; each 3x3 minor of (p, q, r) expands along row p
    m01, m02, m03 = q0 * r1 - q1 * r0, q0 * r2 - q2 * r0, q0 * r3 - q3 * r0
    m12, m13, m23 = q1 * r2 - q2 * r1, q1 * r3 - q3 * r1, q2 * r3 - q3 * r2
    return (-(p1 * m23 - p2 * m13 + p3 * m12), p0 * m23 - p2 * m03 + p3 * m02,
            -(p0 * m13 - p1 * m03 + p3 * m01), p0 * m12 - p1 * m02 + p2 * m01)


# ---------------------------------------------------------------------------- exact fallback
def exact_sign(kind: int, args, planes: list, points: list) -> int:
    """The exact sign a kernel's filter left open (kind 3: det of three normals, 4: det of
    four planes, 5: plane at point), from the integer rows of its planes and points."""
    count_exact()
    a, b, c, d = (int(x) for x in args)
    if kind == 3:
        return sign(det3(planes[a], planes[b], planes[c]))
    if kind == 4:
        return sign(det4([planes[a], planes[b], planes[c], planes[d]]))
    s, h = planes[a], points[b]
    return sign(s[0] * h[0] + s[1] * h[1] + s[2] * h[2] + s[3] * h[3])


def count_exact(n: int = 1) -> None:
    """Count ``n`` signs decided exactly."""
    with _STATS_LOCK:
        _STATS[1] += n


def add_filtered(n: int) -> None:
    """Count ``n`` signs decided in float."""
    with _STATS_LOCK:
        _STATS[0] += n


def add_by_construction(n: int) -> None:
    """Count ``n`` signs known to be 0 from how their planes were built (a determinant of
    planes built through one point; a plane at a point it was built through)."""
    with _STATS_LOCK:
        _STATS[2] += n


def stats() -> dict:
    """Signs decided so far: in float, exactly (integer arithmetic), 0 by construction, and
    the fraction decided exactly (``exact`` over all three)."""
    f, e, z = (int(v) for v in _STATS)
    total = f + e + z
    return {"filtered": f, "exact": e, "by_construction": z,
            "exact_fraction": e / total if total else 0.0}


def reset_stats() -> None:
    _STATS[:] = 0


__all__ = ["ABS_BOUND", "REL_BOUND", "add_by_construction", "count_exact", "det3", "exact_sign",
           "float_row", "float_rows", "meet", "reset_stats", "stats"]
