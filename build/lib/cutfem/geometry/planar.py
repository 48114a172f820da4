"""Exact 2D geometry of convex polygons lying in one plane, on integer homogeneous points.

A plane is projected to 2D by dropping the coordinate of its largest normal component; the two
kept coordinates are taken in cyclic order so that counter-clockwise in 2D means
counter-clockwise seen from the side the plane's normal points to. Every test is exact.
"""

from __future__ import annotations

from fractions import Fraction
from functools import cmp_to_key
from math import gcd, lcm


def projection(plane) -> tuple[int, int, int]:
    """``(i, j, s)``: kept axes and the sign ``s`` of the dropped normal component."""
    a, b, c = abs(plane[0]), abs(plane[1]), abs(plane[2])
    k = 0 if a >= b and a >= c else (1 if b >= c else 2)     # the first largest, as max() does
    return (k + 1) % 3, (k + 2) % 3, (1 if plane[k] > 0 else -1)


def to2d(h, proj):
    """Homogeneous 2D point ``(x, y, w)`` of a 3D homogeneous point."""
    i, j, _ = proj
    return (h[i], h[j], h[3])


def orient2d(a, b, c) -> int:
    """Sign of the orientation of three homogeneous 2D points (w > 0)."""
    det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
           + a[2] * (b[0] * c[1] - b[1] * c[0]))
    return (det > 0) - (det < 0)


def lower_yx(a, b) -> bool:
    """Is ``a`` lexicographically lower than ``b`` in (y, x)?"""
    ya, yb = a[1] * b[2], b[1] * a[2]
    if ya != yb:
        return ya < yb
    return a[0] * b[2] < b[0] * a[2]


def sort_ccw(points2d: list) -> list[int]:
    """Indices of points in convex position sorted counter-clockwise (exact)."""
    n = len(points2d)
    pivot = 0
    for i in range(1, n):
        if lower_yx(points2d[i], points2d[pivot]):
            pivot = i
    p = points2d[pivot]
    rest = [i for i in range(n) if i != pivot]

    def cmp(i, j):
        return -orient2d(p, points2d[i], points2d[j])

    return [pivot] + sorted(rest, key=cmp_to_key(cmp))


def convex_overlap(poly_a: list, poly_b: list) -> bool:
    """Do two counter-clockwise convex polygons overlap with positive area?

    By the separating axis theorem for convex polygons: their interiors are disjoint exactly
    when some edge line of one has the whole other polygon on its closed outer side.
    """
    for poly, other in ((poly_a, poly_b), (poly_b, poly_a)):
        n = len(poly)
        for k in range(n):
            a, b = poly[k], poly[(k + 1) % n]
            if all(orient2d(a, b, q) <= 0 for q in other):
                return False
    return True


def inside_closed(poly: list, q) -> bool:
    """Is 2D point ``q`` in the closed counter-clockwise convex polygon ``poly``?"""
    n = len(poly)
    return all(orient2d(poly[k], poly[(k + 1) % n], q) >= 0 for k in range(n))


def centroid(points: list) -> tuple:
    """Vertex average of homogeneous points of any dimension (exact, homogeneous)."""
    w = lcm(*(p[-1] for p in points))
    dim = len(points[0]) - 1
    acc = [0] * dim
    for p in points:
        f = w // p[-1]
        for d in range(dim):
            acc[d] += p[d] * f
    g = gcd(*acc, w * len(points))
    return tuple(v // g for v in acc) + (w * len(points) // g,)


def _line(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def clip_convex(poly: list, clipper: list) -> list:
    """Intersection of two counter-clockwise convex polygons (homogeneous 2D, exact)."""
    out = list(poly)
    n = len(clipper)
    for k in range(n):
        if len(out) < 3:
            return []
        line = _line(clipper[k], clipper[(k + 1) % n])    # positive on the left (inside)
        vals = [line[0] * p[0] + line[1] * p[1] + line[2] * p[2] for p in out]
        nxt = []
        for i in range(len(out)):
            p, q = out[i], out[(i + 1) % len(out)]
            vp, vq = vals[i], vals[(i + 1) % len(out)]
            if vp >= 0:
                nxt.append(p)
            if (vp > 0 > vq) or (vp < 0 < vq):
                h = tuple(vp * q[j] - vq * p[j] for j in range(3))
                if h[2] < 0:
                    h = tuple(-v for v in h)
                g = gcd(*h)
                nxt.append(tuple(v // g for v in h))
        out = nxt
    return out if len(out) >= 3 else []


def area2d(poly: list) -> Fraction:
    """Exact signed area of a homogeneous 2D polygon (positive when counter-clockwise)."""
    total = Fraction(0)
    n = len(poly)
    for k in range(n):
        a, b = poly[k], poly[(k + 1) % n]
        total += Fraction(a[0] * b[1] - a[1] * b[0], a[2] * b[2])
    return total / 2

