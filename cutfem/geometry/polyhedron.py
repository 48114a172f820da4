"""Exact convex polyhedra with integer homogeneous vertices, split by planes.

A :class:`ConvexPiece` stores its vertices, the supporting planes through each vertex and its
facets (plane -> side the piece lies on, and whether a cutting triangle covers the facet). Two
vertices are joined by an edge exactly when they share two supporting planes, which holds for
convex polytopes whatever the number of planes through a vertex, so degenerate configurations
(a cut through a vertex, four planes through one point) need no special case.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from math import lcm

import numpy as np

from .exact import canonical
from .planar import projection, sort_ccw, to2d


def evaluate(plane, h) -> int:
    """Value of the plane's integer form at a homogeneous point (its sign is the side)."""
    return plane[0] * h[0] + plane[1] * h[1] + plane[2] * h[2] + plane[3] * h[3]


@dataclass(frozen=True)
class Facet:
    """A facet of a piece: the side of its plane the piece lies on, and whether it is cut."""

    side: int
    covered: bool = False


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
    lo, hi : ndarray (3,)
        Float bounding box, widened outward so that it contains the exact piece.
    fverts : ndarray (n, 3)
        Vertices rounded to float (for filters only; never for decisions).
    """

    __slots__ = ("verts", "vplanes", "facets", "lo", "hi", "fverts", "_volume", "_rings")

    def __init__(self, verts: tuple, vplanes: tuple, facets: dict):
        self.verts = verts
        self.vplanes = vplanes
        self.facets = facets
        # X / W rounds correctly; two ulps outward make the box contain the exact point
        f = np.array([[v[0] / v[3], v[1] / v[3], v[2] / v[3]] for v in verts])
        self.fverts = f
        self.lo = np.nextafter(np.nextafter(f.min(axis=0), -np.inf), -np.inf)
        self.hi = np.nextafter(np.nextafter(f.max(axis=0), np.inf), np.inf)
        self._volume = None
        self._rings = {}

    # ------------------------------------------------------------------ queries
    def bbox(self) -> tuple[np.ndarray, np.ndarray]:
        """Float bounding box, widened outward to contain the exact piece."""
        return self.lo, self.hi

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

    def edges(self) -> list[tuple[int, int]]:
        """Vertex index pairs that span an edge."""
        vp = self.vplanes
        n = len(vp)
        return [(i, j) for i in range(n) for j in range(i + 1, n) if len(vp[i] & vp[j]) >= 2]

    def volume(self) -> Fraction:
        """Exact volume (computed once)."""
        if self._volume is None:
            self._volume = self._exact_volume()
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
        new_verts, new_planes = [], []
        for i, j in self.edges():
            vi, vj = values[i], values[j]
            if (vi > 0 and vj < 0) or (vi < 0 and vj > 0):
                a, b = self.verts[i], self.verts[j]
                if vi < 0:
                    a, b, vi, vj = b, a, vj, vi
                # point on segment ab where the plane vanishes: vi * b - vj * a (W > 0)
                h = canonical(tuple(vi * b[k] - vj * a[k] for k in range(4)))
                new_verts.append(h)
                new_planes.append((self.vplanes[i] & self.vplanes[j]) | {key})
        halves = []
        for sgn in (1, -1):
            verts, vplanes = list(new_verts), list(new_planes)
            for v, ps, val in zip(self.verts, self.vplanes, values, strict=True):
                if val == 0:
                    verts.append(v)
                    vplanes.append(ps | {key})
                elif (val > 0) == (sgn > 0):
                    verts.append(v)
                    vplanes.append(ps)
            facets = {}
            for q, f in self.facets.items():
                if sum(1 for ps in vplanes if q in ps) >= 3:
                    facets[q] = f
            facets[key] = Facet(sgn if plane == key else -sgn)
            halves.append(ConvexPiece(tuple(verts), tuple(vplanes), facets))
        return halves[0], halves[1]

    def with_facet(self, key, facet: Facet) -> ConvexPiece:
        """The same piece with the facet record of ``key`` replaced."""
        facets = dict(self.facets)
        facets[key] = facet
        pc = object.__new__(ConvexPiece)
        pc.verts, pc.vplanes, pc.facets = self.verts, self.vplanes, facets
        pc.lo, pc.hi, pc.fverts = self.lo, self.hi, self.fverts
        pc._volume, pc._rings = self._volume, self._rings
        return pc


def _tet_volume(a, b, c, d) -> Fraction:
    rows = [a, b, c, d]
    # det of the 4x4 homogeneous matrix / (6 * Wa Wb Wc Wd)
    det = det4([list(r) for r in rows])
    return Fraction(det, 6 * a[3] * b[3] * c[3] * d[3])


def det4(m) -> int:
    """Determinant of four homogeneous points (rows X, Y, Z, W)."""
    total = 0
    for c in range(4):
        minor = [[m[r][k] for k in range(4) if k != c] for r in range(1, 4)]
        d3 = (minor[0][0] * (minor[1][1] * minor[2][2] - minor[1][2] * minor[2][1])
              - minor[0][1] * (minor[1][0] * minor[2][2] - minor[1][2] * minor[2][0])
              + minor[0][2] * (minor[1][0] * minor[2][1] - minor[1][1] * minor[2][0]))
        total += (-1) ** c * m[0][c] * d3
    return total


def signed_tet_volume(a, b, c, d) -> Fraction:
    """Exact signed volume of a tetrahedron with homogeneous vertices."""
    # det[[b-a],[c-a],[d-a]] / 6 equals -det4(rows a, b, c, d) / (6 W...) up to the sign fixed here
    return -_tet_volume(a, b, c, d)


def tetrahedron(verts, planes) -> ConvexPiece:
    """A piece for a tetrahedron with vertices ``verts`` and face planes (plane ``i`` opposite
    vertex ``i``, oriented positive inside)."""
    from .exact import plane_key

    keys = [plane_key(p) for p in planes]
    vplanes = tuple(frozenset(keys[f] for f in range(4) if f != i) for i in range(4))
    facets = {keys[f]: Facet(1 if planes[f] == keys[f] else -1) for f in range(4)}
    return ConvexPiece(tuple(verts), vplanes, facets)


__all__ = ["ConvexPiece", "Facet", "evaluate", "signed_tet_volume", "tetrahedron"]
