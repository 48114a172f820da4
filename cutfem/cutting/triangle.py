"""A cutting triangle (or a convex polygon of coplanar triangles) prepared for insertion into
one tetrahedron (exact, rest space)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ..geometry.exact import canonical, plane_key, plane_through
from ..geometry.planar import centroid, orient2d, projection, to2d
from ..geometry.polyhedron import evaluate


@dataclass(frozen=True)
class CutTriangle:
    """A non-degenerate triangle, or convex polygon, with everything its insertion needs.

    Attributes
    ----------
    verts : tuple
        Canonical homogeneous vertices, three or more (rest space of the tetrahedron it is
        copied into).
    plane, key : tuple
        Its oriented integer plane and the plane's orientation-free key.
    tri2d : list
        The vertices in the 2D projection of ``key``, counter-clockwise.
    edge_planes : tuple
        For each edge, a plane through the edge transversal to the triangle, oriented with the
        triangle on its positive side; None where the edge need not bound coverage (an edge
        shared with a coplanar triangle of the same batch on its other side).
    source : int
        Index of the input triangle (the paper's parent index of the copy).
    lo, hi : ndarray
        Float bounding box, widened outward.
    normal, offset : ndarray, float
        Float coefficients of the plane (for filters only).
    prism : tuple
        The integer planes through the edges along the projection axis, oriented with the
        polygon on their positive side: the prism over the polygon, whose traces on the
        polygon's plane are the edge lines of ``tri2d``.
    fedges : tuple
        Float coefficients of the ``prism`` planes (for filters only).
    fsplits : tuple
        Float coefficients of the edge planes that split (the non-None ``edge_planes``).
    fverts : tuple
        The vertices rounded to float (for filters only).
    fbounds : tuple
        ``fedges`` and ``fsplits`` without repeats: every plane a covered facet is inside.
    """

    verts: tuple
    plane: tuple
    key: tuple
    edge_planes: tuple
    source: int
    prism: tuple

    # The float data serve the reference path's filters only (the compiled kernel reads the
    # exact planes): made when first asked for.
    @cached_property
    def tri2d(self) -> tuple:
        proj = projection(self.key)
        poly = [to2d(v, proj) for v in self.verts]
        n = len(poly)
        k0 = next(k for k in range(1, n - 1)
                  if plane_through(self.verts[0], self.verts[k], self.verts[k + 1]) is not None)
        ccw = orient2d(poly[0], poly[k0], poly[k0 + 1]) > 0
        return tuple(poly[i] for i in (range(n) if ccw else [0, *range(n - 1, 0, -1)]))

    @cached_property
    def _floats(self) -> np.ndarray:
        return np.array([[v[0] / v[3], v[1] / v[3], v[2] / v[3]] for v in self.verts])

    @cached_property
    def lo(self) -> np.ndarray:
        return np.nextafter(np.nextafter(self._floats.min(axis=0), -np.inf), -np.inf)

    @cached_property
    def hi(self) -> np.ndarray:
        return np.nextafter(np.nextafter(self._floats.max(axis=0), np.inf), np.inf)

    @cached_property
    def _scaled(self) -> np.ndarray:
        return _float_plane(self.plane)

    @cached_property
    def normal(self) -> np.ndarray:
        return self._scaled[:3]

    @cached_property
    def offset(self) -> float:
        return float(self._scaled[3])

    @cached_property
    def fedges(self) -> tuple:
        return tuple(float_plane(e) for e in self.prism)

    @cached_property
    def fsplits(self) -> tuple:
        return tuple(float_plane(e[0]) for e in self.edge_planes if e is not None)

    @cached_property
    def fverts(self) -> tuple:
        return tuple(map(tuple, self._floats.tolist()))

    @cached_property
    def fbounds(self) -> tuple:
        return tuple(dict.fromkeys(self.fedges + self.fsplits))


def _edge_plane(p, q, inside, axis):
    d = [q[k] * p[3] - p[k] * q[3] for k in range(3)]
    e = [0, 0, 0]
    e[axis] = 1
    m = (d[1] * e[2] - d[2] * e[1], d[2] * e[0] - d[0] * e[2], d[0] * e[1] - d[1] * e[0])
    plane = canonical((m[0] * p[3], m[1] * p[3], m[2] * p[3],
                       -(m[0] * p[0] + m[1] * p[1] + m[2] * p[2])))
    if evaluate(plane, inside) < 0:
        plane = tuple(-v for v in plane)
    return plane


def make_cut_triangle(verts, source: int, edges=(None, None, None)) -> CutTriangle | None:
    """Prepare a triangle; None when its vertices are collinear (it cannot cut anything).

    ``edges[k]`` says how edge ``k`` (vertex k to k + 1) bounds the coverage: ``"skip"`` (a
    coplanar neighbour covers the other side), a homogeneous point ``w`` (use the plane through
    the edge and ``w``: a neighbour's own plane) or None (a plane through the edge along the
    axis the triangle's normal is largest on).
    """
    return make_cut_polygon(verts, source, edges)


def make_cut_polygon(verts, source: int, edges) -> CutTriangle | None:
    """Prepare a planar convex polygon (a triangle, or coplanar triangles merged).

    ``verts`` run around the polygon in either direction; ``edges[k]`` is the specification of
    edge ``k`` (vertex k to k + 1), as for :func:`make_cut_triangle`. None when the vertices are
    collinear.
    """
    return _polygon(verts, source, edges, _prism_plane, _split_plane)


def _prism_plane(k: int, a, b, inside, axis: int) -> tuple:
    return _edge_plane(a, b, inside, axis)


def _split_plane(k: int, a, b, how, inside) -> tuple | None:
    """The plane through edge ``a b`` and the point ``how``, with ``inside`` on its positive
    side; None where there is no point or it is on the edge's line."""
    e = plane_through(a, b, how) if how is not None else None
    if e is not None and evaluate(e, inside) < 0:
        e = tuple(-v for v in e)
    return e


def _oriented_like(key: tuple, inside) -> tuple | None:
    """``key`` or its negation, whichever has ``inside`` strictly on its positive side (None
    when ``inside`` is on it: the caller then builds the plane as the plain path does)."""
    s = evaluate(key, inside)
    return key if s > 0 else tuple(-v for v in key) if s < 0 else None


class SoupPlanes:
    """The planes the polygons of one soup share, each made once: the plane through an edge
    and a neighbour's vertex (the neighbour's own plane: ``through``, sorted point-index triple
    to plane key, from the soup's triangles) and the prism plane through an edge along an axis
    (cached per sorted point-index pair and axis). Orientated per polygon as
    :func:`make_cut_polygon` orients them, which gives the same polygons."""

    def __init__(self, hp: list, through: dict):
        self.hp, self.through, self.prisms = hp, through, {}

    def polygon(self, ring: list[int], specs: list, source: int) -> CutTriangle | None:
        """:func:`make_cut_polygon` of the soup points ``ring`` with the edge specifications
        ``specs`` (point indices, ``"skip"`` or None)."""
        n = len(ring)

        def prism(k, a, b, inside, axis):
            key = (min(ring[k], ring[(k + 1) % n]), max(ring[k], ring[(k + 1) % n]), axis)
            got = self.prisms.get(key)
            plane = None if got is None else _oriented_like(got, inside)
            if plane is None:
                plane = self.prisms[key] = _edge_plane(a, b, inside, axis)
            return plane

        def split(k, a, b, how, inside):
            w = specs[k]
            key = None if w is None else self.through.get(
                tuple(sorted((ring[k], ring[(k + 1) % n], w))))
            plane = None if key is None else _oriented_like(key, inside)
            return plane if plane is not None else _split_plane(k, a, b, how, inside)

        how = [w if w is None or isinstance(w, str) else self.hp[w] for w in specs]
        return _polygon([self.hp[v] for v in ring], source, how, prism, split)


def _polygon(verts, source: int, edges, prism_plane, split_plane) -> CutTriangle | None:
    n = len(verts)
    plane, k0 = None, 1
    for k0 in range(1, n - 1):
        plane = plane_through(verts[0], verts[k0], verts[k0 + 1])
        if plane is not None:
            break
    if plane is None:
        return None
    key = plane_key(plane)
    axis = 3 - sum(projection(key)[:2])
    centre = None if n == 3 else centroid(list(verts))
    edge_planes, prism = [], []
    for k in range(n):
        a, b = verts[k], verts[(k + 1) % n]
        inside = verts[(k + 2) % 3] if n == 3 else centre
        prism.append(prism_plane(k, a, b, inside, axis))
        how = edges[k]
        if isinstance(how, str):
            edge_planes.append(None)
            continue
        e = split_plane(k, a, b, how, inside)
        if e is None:
            e = _edge_plane(a, b, inside, axis)
        edge_planes.append((e, plane_key(e)))
    return CutTriangle(tuple(verts), plane, key, tuple(edge_planes), source, tuple(prism))


@lru_cache(maxsize=1 << 16)
def float_plane(plane: tuple) -> tuple[float, float, float, float]:
    """:func:`_float_plane` as a tuple, cached (pieces share their facet planes)."""
    return tuple(_float_plane(plane).tolist())


def _float_plane(plane) -> np.ndarray:
    """Float coefficients of an integer plane, scaled by a power of two to avoid overflow (for
    filters only).

    Each coefficient is the correctly rounded quotient ``v / 2^shift`` (Python's int / int), so
    it carries a relative error of at most 2^-53 whatever the spread of the coefficients: the
    filters' margins, relative to the magnitudes of the terms, rest on that. (Truncating the
    low bits instead leaves an absolute error of one unit in every coefficient, which a small
    coefficient times a small coordinate does not bound: a plane nearly ``x = 0`` lost its
    other coefficients and a piece 1e-19 wide read as clearly outside it.)
    """
    shift = max(0, max(abs(v).bit_length() for v in plane) - 60)
    den = 1 << shift
    return np.array([v / den for v in plane], float)
