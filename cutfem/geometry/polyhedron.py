"""Exact convex polyhedra with integer homogeneous vertices, split by planes.

A :class:`ConvexPiece` stores its vertices, the supporting planes through each vertex and its
facets (plane -> side the piece lies on, and whether a cutting triangle covers the facet). Two
vertices are joined by an edge exactly when they share two supporting planes, which holds for
convex polytopes whatever the number of planes through a vertex, so degenerate configurations
(a cut through a vertex, four planes through one point) need no special case.
"""

from __future__ import annotations

from fractions import Fraction
from math import inf, lcm, nextafter

from .exact import canonical, plane_key
from .planar import lower_yx, projection, sort_ccw, to2d


def evaluate(plane, h) -> int:
    """Value of the plane's integer form at a homogeneous point (its sign is the side)."""
    return plane[0] * h[0] + plane[1] * h[1] + plane[2] * h[2] + plane[3] * h[3]


class Facet:
    """A facet of a piece: the side of its plane the piece lies on, and whether it is cut.

    Immutable and interned: there are four facet records in all, so pieces share them (and
    a pickle of many pieces holds four).
    """

    __slots__ = ("side", "covered")
    _interned: dict = {}

    def __new__(cls, side: int, covered: bool = False) -> Facet:
        key = (int(side), bool(covered))
        facet = cls._interned.get(key)
        if facet is None:
            facet = object.__new__(cls)
            object.__setattr__(facet, "side", key[0])
            object.__setattr__(facet, "covered", key[1])
            cls._interned[key] = facet
        return facet

    def __setattr__(self, name, value):
        raise AttributeError("Facet is immutable")

    def __reduce__(self):
        return Facet, (self.side, self.covered)

    def __repr__(self) -> str:
        return f"Facet(side={self.side}, covered={self.covered})"


class ConvexPiece:
    """A convex polyhedron in exact arithmetic (immutable by convention).

    Attributes
    ----------
    verts : tuple of (X, Y, Z, W)
        Canonical homogeneous vertices.
    vplanes : tuple of frozenset
        Plane keys through each vertex (supporting planes of the piece).
    facets : dict
        Plane key -> :class:`Facet` for each facet (a supporting plane meeting the piece in a
        polygon).
    lo, hi : tuple of 3 floats
        Float bounding box, widened outward so that it contains the exact piece.
    fverts : tuple of (x, y, z)
        Vertices rounded to float (for filters only; never for decisions).
    """

    __slots__ = ("verts", "vplanes", "facets", "lo", "hi", "fverts", "_volume", "_complement",
                 "_rings")

    def __init__(self, verts: tuple, vplanes: tuple, facets: dict, fverts: tuple | None = None):
        self.verts = verts
        self.vplanes = vplanes
        self.facets = facets
        # X / W rounds correctly; two ulps outward make the box contain the exact point
        f = tuple(_rounded(v) for v in verts) if fverts is None else fverts
        self.fverts = f
        axes = tuple(zip(*f, strict=True))
        self.lo = tuple(nextafter(nextafter(min(a), -inf), -inf) for a in axes)
        self.hi = tuple(nextafter(nextafter(max(a), inf), inf) for a in axes)
        self._volume = None
        self._complement = None     # (parent volume, other half) when the parent's was known
        self._rings = {}

    # ------------------------------------------------------------------ queries
    def bbox(self) -> tuple[tuple, tuple]:
        """Float bounding box, widened outward to contain the exact piece."""
        return self.lo, self.hi

    def box_apart(self, other: ConvexPiece) -> bool:
        """Are the bounding boxes disjoint (then so are the pieces)?"""
        return any(a > b for a, b in zip(self.lo, other.hi, strict=True)) or any(
            a > b for a, b in zip(other.lo, self.hi, strict=True))

    def facet2d(self, plane) -> list:
        """Exact homogeneous 2D vertices of the facet on ``plane`` (ccw)."""
        proj = projection(plane)
        return [to2d(self.verts[k], proj) for k in self.facet_polygon(plane)]

    def facet_vertices(self, plane) -> list[int]:
        """Indices of the vertices on a plane key."""
        return [i for i, ps in enumerate(self.vplanes) if plane in ps]

    def facet_polygon(self, plane) -> list[int]:
        """Vertex indices of the facet on ``plane``, counter-clockwise in the plane's 2D
        projection (:func:`planar.projection`)."""
        ring = self._rings.get(plane)
        if ring is None:
            idx = self.facet_vertices(plane)
            proj = projection(plane)
            order = sort_ccw([to2d(self.verts[i], proj) for i in idx])
            ring = self._rings[plane] = [idx[k] for k in order]
        return list(ring)

    def volume(self) -> Fraction:
        """Exact volume (computed once)."""
        if self._volume is None:
            if self._complement is not None:
                whole, other = self._complement
                self._volume = whole - other.volume()
            else:
                self._volume = self._exact_volume()
            self._complement = None
        return self._volume

    def _exact_volume(self) -> Fraction:
        # fan every facet from vertex 0: integer numerators over a common denominator, one
        # normalisation at the end (much cheaper than adding Fractions term by term)
        apex = self.verts[0]
        terms = []
        for plane in self.facets:
            if plane in self.vplanes[0]:
                continue
            ring = [self.verts[i] for i in self.facet_polygon(plane)]
            for k in range(1, len(ring) - 1):
                a, b, c = ring[0], ring[k], ring[k + 1]
                terms.append((abs(det4([apex, a, b, c])), a[3] * b[3] * c[3]))
        if not terms:
            return Fraction(0)
        den = lcm(*(d for _, d in terms))
        return Fraction(sum(n * (den // d) for n, d in terms), 6 * apex[3] * den)

    # ------------------------------------------------------------------ splitting
    def split(self, plane, key, values=None):
        """Split by an oriented integer plane whose key is ``key``.

        Returns ``(positive, negative)``; either is None when the plane does not cross the
        interior (then the other is the piece itself). ``values`` are the plane's values at the
        vertices if already known.
        """
        if values is None:
            values = [evaluate(plane, v) for v in self.verts]
        pos = any(v > 0 for v in values)
        neg = any(v < 0 for v in values)
        if not (pos and neg):
            return (self, None) if pos else (None, self)
        new_verts, new_planes, new_at = [], [], {}
        verts0, vp, fverts0 = self.verts, self.vplanes, self.fverts
        n = len(verts0)
        for i in range(n):
            vi = values[i]
            if vi == 0:
                continue
            for j in range(i + 1, n):
                vj = values[j]
                # only vertices on opposite sides, joined by an edge, give a new vertex
                if (vj < 0 if vi > 0 else vj > 0) and len(vp[i] & vp[j]) >= 2:
                    a, b, wi, wj = (verts0[i], verts0[j], vi, vj) if vi > 0 else (
                        verts0[j], verts0[i], vj, vi)
                    # point on segment ab where the plane vanishes: wi * b - wj * a (W > 0)
                    new_verts.append(canonical((wi * b[0] - wj * a[0], wi * b[1] - wj * a[1],
                                                wi * b[2] - wj * a[2], wi * b[3] - wj * a[3])))
                    new_planes.append((vp[i] & vp[j]) | {key})
                    new_at[i, j] = new_at[j, i] = len(new_verts) - 1
        halves = []
        new_f = [_rounded(v) for v in new_verts]
        for sgn in (1, -1):
            verts, vplanes, fverts = list(new_verts), list(new_planes), list(new_f)
            index = {}                                  # parent vertex -> vertex of this half
            for i, (v, ps, val) in enumerate(zip(verts0, vp, values, strict=True)):
                if val == 0 or (val > 0) == (sgn > 0):
                    index[i] = len(verts)
                    verts.append(v)
                    fverts.append(fverts0[i])
                    vplanes.append(ps | {key} if val == 0 else ps)
            count: dict = {}
            for ps in vplanes:
                for q in ps:
                    count[q] = count.get(q, 0) + 1
            facets = {q: f for q, f in self.facets.items() if count.get(q, 0) >= 3}
            facets[key] = Facet(sgn if plane == key else -sgn)
            half = ConvexPiece(tuple(verts), tuple(vplanes), facets, tuple(fverts))
            for q in facets:
                if q != key:
                    half._rings[q] = _clipped_ring(self.facet_polygon(q), values, index, new_at,
                                                   half.verts, q)
            halves.append(half)
        if self._volume is not None:
            # the larger half's volume can follow from the parent's (see volume())
            small, big = sorted(halves, key=lambda h: len(h.verts))
            big._complement = (self._volume, small)
        return halves[0], halves[1]

    def with_facet(self, key, facet: Facet) -> ConvexPiece:
        """The same piece with the facet record of ``key`` replaced."""
        facets = dict(self.facets)
        facets[key] = facet
        pc = object.__new__(ConvexPiece)
        pc.verts, pc.vplanes, pc.facets = self.verts, self.vplanes, facets
        pc.lo, pc.hi, pc.fverts = self.lo, self.hi, self.fverts
        pc._volume, pc._complement, pc._rings = self._volume, self._complement, self._rings
        return pc


def _rounded(v) -> tuple[float, float, float]:
    """A homogeneous point rounded to float (each X / W rounds correctly)."""
    return (v[0] / v[3], v[1] / v[3], v[2] / v[3])


def _clipped_ring(ring: list[int], values: list, index: dict, new_at: dict, verts: tuple,
                  plane) -> list[int]:
    """A facet's ring in one half of a split, walked from the parent's ring (no sorting).

    Kept vertices stay in order and the new vertex of every crossed ring edge is inserted
    between its ends; the ring then starts, as :func:`planar.sort_ccw` would start it, at its
    lowest vertex in (y, x) of the plane's projection.
    """
    out, fresh = [], []
    n = len(ring)
    for k in range(n):
        u, w = ring[k], ring[(k + 1) % n]
        if u in index:
            out.append(index[u])
        vu, vw = values[u], values[w]
        if (vu > 0 and vw < 0) or (vu < 0 and vw > 0):
            fresh.append(len(out))
            out.append(new_at[u, w])
    # the parent's ring starts at its lowest vertex: if that one is kept, only the new
    # vertices can be lower (the projection of a plane is one-to-one, so there are no ties)
    candidates = [0, *fresh] if ring[0] in index else range(len(out))
    proj = projection(plane)
    low, low_pt = None, None
    for k in candidates:
        pt = to2d(verts[out[k]], proj)
        if low is None or lower_yx(pt, low_pt):
            low, low_pt = k, pt
    return out[low:] + out[:low]


def _tet_volume(a, b, c, d) -> Fraction:
    rows = [a, b, c, d]
    # det of the 4x4 homogeneous matrix / (6 * Wa Wb Wc Wd)
    det = det4(rows)
    return Fraction(det, 6 * a[3] * b[3] * c[3] * d[3])


def det4(m) -> int:
    """Determinant of four homogeneous points (rows X, Y, Z, W)."""
    (a0, a1, a2, a3), (b0, b1, b2, b3), (c0, c1, c2, c3), (d0, d1, d2, d3) = m
    # Laplace expansion along the first two rows: six 2x2 minors of each row pair
    s01, s02, s03 = a0 * b1 - a1 * b0, a0 * b2 - a2 * b0, a0 * b3 - a3 * b0
    s12, s13, s23 = a1 * b2 - a2 * b1, a1 * b3 - a3 * b1, a2 * b3 - a3 * b2
    t01, t02, t03 = c0 * d1 - c1 * d0, c0 * d2 - c2 * d0, c0 * d3 - c3 * d0
    t12, t13, t23 = c1 * d2 - c2 * d1, c1 * d3 - c3 * d1, c2 * d3 - c3 * d2
    return s01 * t23 - s02 * t13 + s03 * t12 + s12 * t03 - s13 * t02 + s23 * t01


def signed_tet_volume(a, b, c, d) -> Fraction:
    """Exact signed volume of a tetrahedron with homogeneous vertices."""
    # det[[b-a],[c-a],[d-a]] / 6 equals -det4(rows a, b, c, d) / (6 W...) up to the sign fixed here
    return -_tet_volume(a, b, c, d)


def tetrahedron(verts, planes, fverts: tuple | None = None) -> ConvexPiece:
    """A piece for a tetrahedron with vertices ``verts`` and face planes (plane ``i`` opposite
    vertex ``i``, oriented positive inside); ``fverts``, the vertices rounded to float, when
    known."""
    keys = [plane_key(p) for p in planes]
    vplanes = tuple(frozenset(keys[f] for f in range(4) if f != i) for i in range(4))
    facets = {keys[f]: Facet(1 if planes[f] == keys[f] else -1) for f in range(4)}
    piece = ConvexPiece(tuple(verts), vplanes, facets, fverts)
    piece._volume = abs(_tet_volume(*verts))
    return piece


__all__ = ["ConvexPiece", "Facet", "evaluate", "signed_tet_volume", "tetrahedron"]
