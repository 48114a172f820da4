"""Exact convex polygons with integer homogeneous vertices, split by lines (the 2D pieces).

The two-dimensional twin of :mod:`cutfem.geometry.polyhedron`. Points are canonical integer
homogeneous coordinates ``(X, Y, W)`` with ``W > 0`` and ``gcd(X, Y, W) == 1`` (equal points are
equal tuples); a line is an integer triple ``(a, b, c)``, the set ``a X + b Y + c W = 0``, and its
*key* is its orientation-free canonical form. A :class:`ConvexPolygon` keeps its vertices
counter-clockwise and, for every edge, the key of the line the edge lies on and a
:class:`~cutfem.geometry.polyhedron.Facet` record (the side of that line the polygon lies on, and
whether a cutting segment covers the edge).

Every decision is the sign of an integer polynomial in the input: the side of a line at a vertex
(:func:`value`), the order of two points along a line (:func:`param`), the orientation of three
points. A vertex on a splitting line has value zero and is kept in both halves, so cuts through
vertices, along edges and through one point many times over need no special case. The polygons
this module makes are strictly convex (no vertex with a straight angle): a new vertex is made
only where an edge crosses a line strictly, and the line is then not the edge's own.
"""

from __future__ import annotations

from fractions import Fraction
from math import gcd, inf, lcm, nextafter

import numpy as np

from .exact import canonical, float_to_fraction
from .polyhedron import Facet

# Shewchuk's static error bound for the 2x2 orientation determinant in float64 (ccwerrboundA).
_ORIENT2D_BOUND = (3.0 + 16.0 * 2.0 ** -53) * 2.0 ** -53
#: Polygons with more vertices than this decide the side of a line with a float filter first.
FILTER_MIN_VERTICES = 32
# Below this magnitude of the determinant's terms the relative bound no longer holds
# (subnormal products); such cases are decided exactly.
_ORIENT2D_TINY = 1e-280


def value(line, p) -> int:
    """The line's integer form at a homogeneous point (its sign is the side)."""
    return line[0] * p[0] + line[1] * p[1] + line[2] * p[2]


def line_through(p, q) -> tuple[int, int, int] | None:
    """Integer line through two homogeneous points, positive on the left of ``p -> q``.

    The coefficients are the cross product ``p x q`` divided by their gcd; its value at ``r`` is
    ``det[p; q; r]``, positive when ``r`` is to the left of the directed line. None if ``p == q``.
    """
    line = (p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0])
    if line[0] == 0 and line[1] == 0:
        return None
    return canonical(line)


def line_key(line) -> tuple[int, int, int]:
    """Orientation-free identity of a line: canonical, first nonzero normal entry positive."""
    for v in line[:2]:
        if v != 0:
            return tuple(line) if v > 0 else tuple(-x for x in line)
    raise ValueError("degenerate line")


def meet(l1, l2) -> tuple[int, int, int] | None:
    """Canonical homogeneous intersection point of two lines (W > 0); None if parallel."""
    h = (l1[1] * l2[2] - l1[2] * l2[1], l1[2] * l2[0] - l1[0] * l2[2],
         l1[0] * l2[1] - l1[1] * l2[0])
    if h[2] == 0:
        return None
    if h[2] < 0:
        h = (-h[0], -h[1], -h[2])
    return canonical(h)


def direction(key) -> tuple[int, int]:
    """Integer direction ``(-b, a)`` of a line ``(a, b, c)``: along it, with the positive side
    on the left."""
    return (-key[1], key[0])


def param(d, p) -> Fraction:
    """Exact coordinate of a point along direction ``d`` (``d . p / W``); it orders the points
    of one line, and differences of it are lengths in units of ``|d|``."""
    return Fraction(d[0] * p[0] + d[1] * p[1], p[2])


def _float_param(d, scale: int, p) -> float:
    """``param(d, p) / scale`` correctly rounded: non-decreasing in the exact parameter."""
    try:
        return (d[0] * p[0] + d[1] * p[1]) / (p[2] * scale)
    except OverflowError:
        return inf if (d[0] * p[0] + d[1] * p[1]) > 0 else -inf


def ranks_along(key, points) -> dict:
    """Exact rank of every distinct point of ``points`` along line ``key`` (equal points share
    a rank; a lower rank is a lower :func:`param` along :func:`direction`).

    Sorted by correctly rounded float parameters, which can only tie, never invert, the exact
    order; the points of a tie are then ordered exactly.
    """
    d = direction(key)
    scale = max(abs(d[0]), abs(d[1]))
    keyed = sorted((_float_param(d, scale, p), p) for p in set(points))
    order = []
    i = 0
    while i < len(keyed):
        j = i + 1
        while j < len(keyed) and keyed[j][0] == keyed[i][0]:
            j += 1
        run = [p for _, p in keyed[i:j]]
        if len(run) > 1:
            run.sort(key=lambda p: param(d, p))
        order.extend(run)
        i = j
    return {p: r for r, p in enumerate(order)}


def crossing(p, q, vp: int, vq: int) -> tuple[int, int, int]:
    """The point where segment ``pq`` crosses a line whose values at its ends are ``vp > 0 >
    vq`` (or the reverse): ``vp q - vq p``, canonical with W > 0."""
    h = (vp * q[0] - vq * p[0], vp * q[1] - vq * p[1], vp * q[2] - vq * p[2])
    if h[2] < 0:
        h = (-h[0], -h[1], -h[2])
    return canonical(h)


def rounded(p) -> tuple[float, float]:
    """A homogeneous point rounded to float (each X / W rounds correctly)."""
    return (p[0] / p[2], p[1] / p[2])


def orient2d_sign(a, b, c) -> int:
    """Sign of the orientation of three homogeneous 2D points (W > 0): positive when ``a, b,
    c`` turn counter-clockwise."""
    det = (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
           + a[2] * (b[0] * c[1] - b[1] * c[0]))
    return (det > 0) - (det < 0)


def _orient2d_exact(a, b, c) -> int:
    ax, ay, bx, by, cx, cy = (float_to_fraction(v) for v in (*a, *b, *c))
    det = (ax - cx) * (by - cy) - (ay - cy) * (bx - cx)
    return (det > 0) - (det < 0)


def orient2d(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Exact sign of ``det[b - a, c - a]`` for arrays of float points of shape (n, 2).

    Decided in float64 where Shewchuk's static error bound proves the sign, and exactly in
    rational arithmetic elsewhere (near-degenerate, subnormal or non-finite terms), so the
    answer is always exact. Positive when ``a, b, c`` turn counter-clockwise.
    """
    a, b, c = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (a, b, c))
    left = (a[:, 0] - c[:, 0]) * (b[:, 1] - c[:, 1])
    right = (a[:, 1] - c[:, 1]) * (b[:, 0] - c[:, 0])
    det = left - right
    detsum = np.abs(left) + np.abs(right)
    sign = np.sign(det).astype(np.int64)
    with np.errstate(invalid="ignore"):
        uncertain = (~np.isfinite(det)) | (~np.isfinite(detsum)) | (
            np.abs(det) <= _ORIENT2D_BOUND * detsum) | (detsum < _ORIENT2D_TINY)
    for i in np.flatnonzero(uncertain):
        sign[i] = _orient2d_exact(a[i], b[i], c[i])
    return sign


class ConvexPolygon:
    """A strictly convex polygon in exact arithmetic (immutable by convention).

    Attributes
    ----------
    verts : tuple of (X, Y, W)
        Canonical homogeneous vertices, counter-clockwise.
    lines : tuple of line keys
        ``lines[k]`` is the key of the line that edge ``verts[k] -> verts[k + 1]`` lies on.
    sides : tuple of Facet
        ``sides[k]`` is the :class:`~cutfem.geometry.polyhedron.Facet` record of edge ``k``:
        the side of ``lines[k]`` the polygon lies on, and whether a cut covers the edge.
    fverts : tuple of (x, y)
        Vertices rounded to float (for filters only; never for decisions).
    lo, hi : tuple of 2 floats
        Float bounding box, widened outward so that it contains the exact polygon.
    """

    __slots__ = ("verts", "lines", "sides", "fverts", "lo", "hi", "_area", "_complement",
                 "_facets", "_farray")

    def __init__(self, verts: tuple, lines: tuple, sides: tuple, fverts: tuple | None = None,
                 farray: np.ndarray | None = None):
        self.verts = verts
        self.lines = lines
        self.sides = sides
        f = tuple(rounded(v) for v in verts) if fverts is None else fverts
        self.fverts = f
        if farray is not None:
            (x0, y0), (x1, y1) = farray.min(axis=0).tolist(), farray.max(axis=0).tolist()
        else:
            xs, ys = zip(*f, strict=True)
            x0, y0, x1, y1 = min(xs), min(ys), max(xs), max(ys)
        # X / W rounds correctly; two ulps outward make the box contain the exact point
        self.lo = (nextafter(nextafter(x0, -inf), -inf), nextafter(nextafter(y0, -inf), -inf))
        self.hi = (nextafter(nextafter(x1, inf), inf), nextafter(nextafter(y1, inf), inf))
        self._area = None
        self._complement = None    # (parent area, other half) when the parent's was known
        self._facets = None
        self._farray = farray

    # ------------------------------------------------------------------ queries
    @property
    def facets(self) -> dict:
        """Line key -> :class:`~cutfem.geometry.polyhedron.Facet` of every edge."""
        if self._facets is None:
            self._facets = dict(zip(self.lines, self.sides, strict=True))
        return self._facets

    def facet(self, key):
        """The facet record of the edge on line ``key``, or None."""
        try:
            return self.sides[self.lines.index(key)]
        except ValueError:
            return None

    def box_apart(self, other: ConvexPolygon) -> bool:
        """Are the bounding boxes disjoint (then so are the polygons)?"""
        return (self.lo[0] > other.hi[0] or self.lo[1] > other.hi[1]
                or other.lo[0] > self.hi[0] or other.lo[1] > self.hi[1])

    def edge(self, key) -> tuple[tuple, tuple]:
        """The endpoints of the edge on line ``key``, in counter-clockwise order."""
        k = self.lines.index(key)
        return self.verts[k], self.verts[(k + 1) % len(self.verts)]

    def area(self) -> Fraction:
        """Exact area (computed once)."""
        if self._area is None:
            if self._complement is not None:
                whole, other = self._complement
                self._area = whole - other.area()
            else:
                self._area = _exact_area(self.verts)
            self._complement = None
        return self._area

    def volume(self) -> Fraction:
        """The polygon's measure: its exact area (the name every piece answers to)."""
        return self.area()

    def interior_point(self) -> tuple[int, int, int]:
        """An exact point strictly inside: the vertex average (the polygon is strictly convex)."""
        w = lcm(*(p[2] for p in self.verts))
        x = sum(p[0] * (w // p[2]) for p in self.verts)
        y = sum(p[1] * (w // p[2]) for p in self.verts)
        n = len(self.verts) * w
        g = gcd(x, y, n)
        return (x // g, y // g, n // g)

    def contains(self, p) -> bool:
        """Is homogeneous point ``p`` in the closed polygon?"""
        return all(f.side * value(k, p) >= 0 for k, f in zip(self.lines, self.sides, strict=True))

    def line_values(self, line) -> tuple[list[int], list[tuple[int, bool]], bool]:
        """The line's values at the vertices, where the ring meets the line, and whether the
        line crosses the interior.

        Returns ``(values, meets, crossed)``: ``values[i]`` is the value at vertex ``i``, exact
        where the ring meets the line next to it and elsewhere possibly only its sign (``+1`` or
        ``-1``); ``meets`` lists, in ring order, ``(i, True)`` for a vertex ``i`` on the line and
        ``(i, False)`` for an edge ``i -> i + 1`` whose ends lie strictly on opposite sides.
        Large polygons decide most signs with a float filter whose margin, 1e-9 of the terms'
        magnitudes, is far above the rounding of the coefficients and of the evaluation.
        """
        a, b, c = line
        verts = self.verts
        n = len(verts)
        if n <= FILTER_MIN_VERTICES:
            vals = [a * x + b * y + c * w for x, y, w in verts]
            meets = []
            for i in range(n):
                vi, vj = vals[i], vals[i + 1 - n]
                if vi == 0:
                    meets.append((i, True))
                elif (vi > 0 > vj) or (vi < 0 < vj):
                    meets.append((i, False))
            return vals, meets, any(v > 0 for v in vals) and any(v < 0 for v in vals)
        if self._farray is None:
            self._farray = np.array(self.fverts)
        fa, fb, fc = float_coefficients(line)
        big = max(abs(self.lo[0]), abs(self.lo[1]), abs(self.hi[0]), abs(self.hi[1]))
        margin = 1e-9 * ((abs(fa) + abs(fb)) * big + abs(fc)) + 1e-300
        f = self._farray @ np.array([fa, fb]) + fc
        sign = np.where(f > margin, 1, np.where(f < -margin, -1, 0))
        for i in np.flatnonzero(sign == 0).tolist():
            x, y, w = verts[i]
            v = a * x + b * y + c * w
            sign[i] = (v > 0) - (v < 0)
        nxt = np.roll(sign, -1)
        zero = np.flatnonzero(sign == 0)
        cross = np.flatnonzero(sign * nxt < 0)
        vals = sign.tolist()
        for i in set(cross.tolist()) | set(((cross + 1) % n).tolist()):
            x, y, w = verts[i]
            vals[i] = a * x + b * y + c * w
        meets = sorted([(i, True) for i in zero.tolist()] + [(i, False) for i in cross.tolist()])
        return vals, meets, bool((sign > 0).any() and (sign < 0).any())

    # ------------------------------------------------------------------ splitting
    def split(self, line, key, values=None):
        """Split by an oriented integer line whose key is ``key``.

        Returns ``(positive, negative)``; either is None when the line does not cross the
        interior (then the other is the polygon itself). ``values`` is the result of
        :meth:`line_values` if already known. The new edge of each half lies on ``key``.

        The ring meets a crossing line twice (at a vertex on it, or inside an edge that passes
        it); the vertices between the two meeting points form one half's run, the others the
        other's, so each half is a slice of the ring closed by the new edge.
        """
        vals, meets, crossed = self.line_values(line) if values is None else values
        if not crossed:
            return (None, self) if any(v < 0 for v in vals) else (self, None)
        n = len(vals)
        verts, lines, sides, fv = self.verts, self.lines, self.sides, self.fverts
        points = []
        for i, is_vertex in meets:
            if is_vertex:
                points.append((verts[i], fv[i]))
            else:
                x = crossing(verts[i], verts[(i + 1) % n], vals[i], vals[(i + 1) % n])
                points.append((x, rounded(x)))
        halves = {}
        for m in (0, 1):
            (i0, _), (i1, v1) = meets[m], meets[1 - m]
            s = (i0 + 1) % n                     # first vertex of the run after meet m
            last = (i1 - 1) % n if v1 else i1    # last vertex before the other meet
            length = (last - s) % n + 1
            start, end = points[m], points[1 - m]
            out_v = (start[0], *_cyclic(verts, s, length), end[0])
            out_f = (start[1], *_cyclic(fv, s, length), end[1])
            farr = None
            if self._farray is not None:
                farr = np.concatenate([np.array([start[1]]), _cyclic_rows(self._farray, s,
                                                                            length),
                                       np.array([end[1]])])
            # the edge into the run lies on edge i0's line, whether meet m is vertex i0 or a
            # point inside edge i0; the edge out of it on the line of edge ``last``
            out_l = (lines[i0], *_cyclic(lines, s, length - 1), lines[last], key)
            sgn = 1 if vals[s] > 0 else -1
            out_s = (sides[i0], *_cyclic(sides, s, length - 1), sides[last],
                     Facet(sgn if tuple(line) == key else -sgn))
            halves[sgn] = ConvexPolygon(out_v, out_l, out_s, out_f, farr)
        if self._area is not None:
            small, big = sorted(halves.values(), key=lambda h: len(h.verts))
            big._complement = (self._area, small)
        return halves[1], halves[-1]

    def with_facet(self, key, facet: Facet) -> ConvexPolygon:
        """The same polygon with the facet record of ``key`` replaced."""
        k = self.lines.index(key)
        pc = object.__new__(ConvexPolygon)
        pc.verts, pc.lines, pc.sides = self.verts, self.lines, (
            self.sides[:k] + (facet,) + self.sides[k + 1:])
        pc.fverts, pc.lo, pc.hi = self.fverts, self.lo, self.hi
        pc._area, pc._complement, pc._facets = self._area, self._complement, None
        pc._farray = self._farray
        return pc


def _cyclic(t: tuple, start: int, length: int) -> tuple:
    """``length`` entries of ``t`` from ``start`` on, wrapping around (slices, no loop)."""
    end = start + length
    return t[start:end] if end <= len(t) else t[start:] + t[:end - len(t)]


def _cyclic_rows(a: np.ndarray, start: int, length: int) -> np.ndarray:
    """:func:`_cyclic` for the rows of an array."""
    end = start + length
    return a[start:end] if end <= len(a) else np.concatenate([a[start:], a[:end - len(a)]])


def float_coefficients(line) -> tuple[float, float, float]:
    """Float coefficients of an integer line scaled by a power of two to avoid overflow (for
    filters only): each the correctly rounded quotient (relative error at most 2^-53, what the
    filters' margins rest on; truncated low bits would leave an absolute error of one unit that
    the margins do not bound near the origin)."""
    shift = max(0, max(abs(v).bit_length() for v in line) - 60)
    den = 1 << shift
    return tuple(v / den for v in line)


def _exact_area(verts) -> Fraction:
    """Shoelace area of a counter-clockwise homogeneous polygon, one normalisation at the end."""
    terms = []
    n = len(verts)
    for k in range(n):
        a, b = verts[k], verts[(k + 1) % n]
        terms.append((a[0] * b[1] - a[1] * b[0], a[2] * b[2]))
    den = lcm(*(d for _, d in terms))
    return Fraction(sum(t * (den // d) for t, d in terms), 2 * den)


def signed_area(points) -> Fraction:
    """Exact signed area of a closed homogeneous polygon (positive when counter-clockwise)."""
    return _exact_area(points) if len(points) >= 3 else Fraction(0)


def triangle(verts) -> ConvexPolygon:
    """The polygon of a triangle with homogeneous vertices ``verts`` in counter-clockwise
    order (its area is set exactly)."""
    lines, sides = [], []
    for k in range(3):
        line = line_through(verts[k], verts[(k + 1) % 3])       # positive on the left: inside
        key = line_key(line)
        lines.append(key)
        sides.append(Facet(1 if line == key else -1))
    pc = ConvexPolygon(tuple(verts), tuple(lines), tuple(sides))
    pc._area = _exact_area(verts)
    return pc


def winding_number(q, points: list, segments) -> int:
    """Exact winding number of a closed, consistently oriented polyline around point ``q``.

    ``points`` are homogeneous ``(X, Y, W)``; ``segments`` pairs of indices, each directed;
    ``q`` must not lie on the polyline. Counted with the half-open crossing rule of a ray from
    ``q`` along +x (an upward edge counts from its lower end, exclusive of the upper one), which
    decides vertices on the ray consistently between the two edges that share them.
    """
    qy = (q[1], q[2])
    total = 0
    for i, j in segments:
        a, b = points[i], points[j]
        a_below = a[1] * qy[1] <= qy[0] * a[2]
        b_below = b[1] * qy[1] <= qy[0] * b[2]
        if a_below and not b_below:
            s = orient2d_sign(a, b, q)
            if s == 0:
                raise ValueError("point lies on the polyline")
            total += s > 0
        elif b_below and not a_below:
            s = orient2d_sign(a, b, q)
            if s == 0:
                raise ValueError("point lies on the polyline")
            total -= s < 0
    return total


__all__ = ["ConvexPolygon", "crossing", "direction", "line_key", "line_through", "meet",
           "orient2d", "orient2d_sign", "param", "ranks_along", "rounded", "signed_area",
           "triangle", "value", "winding_number"]
