"""Cutting segments in 2D: input soups, their exact normalisation, and the broad phase.

A 2D cut is a soup of segments ``(points (n, 2), segments (m, 2))``: open or closed polylines,
self-intersecting, with T-junctions, partly or wholly outside the mesh. Before insertion the
soup is normalised exactly: collinear segments that overlap or touch are merged into maximal
segments (the material cells depend only on the union of the cut, and a straight polyline given
as many pieces then splits the material once per line). Each end of a merged segment gets the
line that bounds its coverage: the line of another segment of the batch that ends there (it
splits the material anyway, so bounding the cut by it adds no pieces), or else the line
through the end perpendicular to the segment.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass
from math import inf, nextafter

import numpy as np

from ..errors import SurfaceError
from ..geometry.exact import canonical, homogeneous_from_floats
from ..geometry.polygon import direction, line_key, line_through, param, value
from .broadphase import boxes_meeting
from .soup import checked_soup, merged_vertices
from .triangle import float_plane


def as_segment_soup(cut, where: str = "cut") -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 2) float and segments (m, 2) int of a 2D cut, validated.

    Accepts a ``(points, segments)`` pair, a polyline given as an (n, 2) array of points (its
    consecutive points joined), or a ``meshio.Mesh`` with line cells (its first two
    coordinates). Raises :class:`SurfaceError` naming the first bad entity for wrong shapes or
    dtypes, non-finite coordinates, indices out of range and zero-length segments.
    """
    points, segs = _unpack(cut, where)
    p, s = checked_soup(points, segs, where, 2, "segment", "the cut has no segments")
    zero = np.flatnonzero(np.all(p[s[:, 0]] == p[s[:, 1]], axis=1))
    if len(zero):
        raise SurfaceError(f"{where}: segment {zero[0]} has zero length (points "
                           f"{s[zero[0]].tolist()} coincide)")
    return p, s


def polyline(points, closed: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """``(points, segments)`` of a polyline through ``points`` (n, 2), closed if asked."""
    p = np.asarray(points, dtype=float)
    n = len(p)
    segs = np.column_stack([np.arange(n - 1), np.arange(1, n)])
    if closed:
        segs = np.vstack([segs, [n - 1, 0]])
    return p, segs.astype(np.int64)


def _unpack(cut, where):
    if isinstance(cut, (tuple, list)) and len(cut) == 2:
        return cut
    if hasattr(cut, "cells_dict") and hasattr(cut, "points"):
        lines = cut.cells_dict.get("line")
        if lines is None:
            raise SurfaceError(f"{where}: the meshio mesh has no line cells")
        pts = np.asarray(cut.points, dtype=float)
        return pts[:, :2], lines
    if isinstance(cut, np.ndarray) and cut.ndim == 2 and cut.shape[1] == 2 and len(cut) >= 2:
        return polyline(cut)
    raise SurfaceError(f"{where}: cannot use {type(cut).__name__} as a 2D cut; give (points, "
                       "segments), an (n, 2) polyline array or a meshio.Mesh with line cells")


def check_closed_polyline(points: np.ndarray, segs: np.ndarray, where: str = "carve") -> None:
    """Raise unless every point has as many segments leaving it as arriving (closed and
    consistently oriented)."""
    s = merged_vertices(points, segs)
    balance = Counter()
    for a, b in s:
        balance[int(a)] += 1
        balance[int(b)] -= 1
    for v, n in balance.items():
        if n:
            raise SurfaceError(f"{where}: the polyline is not closed and consistently oriented "
                               f"(point {v} at {points[v].tolist()} has {n:+d} more segments "
                               "leaving than arriving)")


@dataclass(frozen=True)
class CutSegment:
    """A cutting segment prepared for insertion (exact, in a triangle's rest space).

    Attributes
    ----------
    a, b : tuple
        Canonical homogeneous endpoints, ordered along :func:`~cutfem.geometry.polygon.direction`
        of ``key``.
    key : tuple
        The key of the line through the segment.
    ends : tuple
        For each end, ``(line, key)`` of the line that bounds the coverage there, oriented with
        the segment on its positive side.
    source : int
        Index of the input segment it came from.
    lo, hi : tuple
        Float bounding box, widened outward.
    fline, fends : tuple
        Float coefficients of the line and of the two end lines (for filters only).
    """

    a: tuple
    b: tuple
    key: tuple
    ends: tuple
    source: int
    lo: tuple
    hi: tuple
    fline: tuple
    fends: tuple


def _perpendicular(e, d):
    """The line through homogeneous point ``e`` with normal ``d``."""
    return (d[0] * e[2], d[1] * e[2], -(d[0] * e[0] + d[1] * e[1]))


def make_cut_segment(p, q, source: int, partners=(None, None)) -> CutSegment | None:
    """Prepare the segment from homogeneous ``p`` to ``q``; None if they coincide.

    ``partners[k]`` is a homogeneous point ``w`` for the end at ``p`` (k = 0) or ``q`` (k = 1):
    the end line is then the line through the end and ``w`` (a neighbour's own line); None,
    or a ``w`` on the segment's line, gives the perpendicular through the end.
    """
    line = line_through(p, q)
    if line is None:
        return None
    key = line_key(line)
    d = direction(key)
    tp, tq = param(d, p), param(d, q)
    if tq < tp:
        p, q, tp, tq = q, p, tq, tp
        partners = (partners[1], partners[0])
    ends = []
    for e, other, w in ((p, q, partners[0]), (q, p, partners[1])):
        end = line_through(e, w) if w is not None else None
        if end is None or line_key(end) == key:
            end = _perpendicular(e, d)
        end = canonical(end)
        if value(end, other) < 0:
            end = tuple(-v for v in end)
        ends.append((end, line_key(end)))
    f = [(p[0] / p[2], p[1] / p[2]), (q[0] / q[2], q[1] / q[2])]
    lo = tuple(nextafter(nextafter(min(a, b), -inf), -inf) for a, b in zip(*f, strict=True))
    hi = tuple(nextafter(nextafter(max(a, b), inf), inf) for a, b in zip(*f, strict=True))
    return CutSegment(p, q, key, tuple(ends), source, lo, hi, float_plane(key),
                      tuple(float_plane(e) for e, _ in ends))


def merge_collinear(hp: list, segs: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal segments covering exactly the union of the soup's segments.

    Collinear segments that overlap or touch are merged, exactly. Returns ``(i, j, source)``:
    the input points at the two ends of each maximal segment and the first input segment in
    it, sorted so that the result does not depend on the order of the input.
    """
    by_line = defaultdict(list)
    for s, (i, j) in enumerate(segs.tolist()):
        key = line_key(line_through(hp[i], hp[j]))
        d = direction(key)
        ti, tj = param(d, hp[i]), param(d, hp[j])
        if tj < ti:
            i, j, ti, tj = j, i, tj, ti
        by_line[key].append((ti, tj, i, j, s))
    out = []
    for key in sorted(by_line):
        runs = sorted(by_line[key], key=lambda r: (r[0], r[1], hp[r[2]], r[4]))
        _, te, i, j, src = runs[0]
        for t0, t1, a, b, s in runs[1:]:
            if t0 <= te:                      # overlaps or touches the current run
                if t1 > te:
                    te, j = t1, b
                src = min(src, s)
            else:
                out.append((i, j, src))
                te, i, j, src = t1, a, b, s
        out.append((i, j, src))
    return out


def end_partners(hp: list, segs: np.ndarray, merged: list) -> list[tuple]:
    """For each merged segment, a partner point per end (see :func:`make_cut_segment`).

    The partner of an end ``e`` is the far end of another input segment that ends at ``e`` on
    a different line (the one with the smallest line key, so the choice does not depend on the
    input order), or None.
    """
    at = defaultdict(list)
    for i, j in segs.tolist():
        key = line_key(line_through(hp[i], hp[j]))
        at[hp[i]].append((key, hp[j]))
        at[hp[j]].append((key, hp[i]))
    out = []
    for i, j, _ in merged:
        key = line_key(line_through(hp[i], hp[j]))
        pair = []
        for e in (hp[i], hp[j]):
            cands = sorted((k, w) for k, w in at.get(e, ()) if k != key)
            pair.append(cands[0][1] if cands else None)
        out.append(tuple(pair))
    return out


def prepare_soup(points: np.ndarray, segs: np.ndarray):
    """Exact points, maximal segments ``(i, j, source)`` and their end partners."""
    hp = [homogeneous_from_floats(p) for p in points]
    merged = merge_collinear(hp, segs)
    return hp, merged, end_partners(hp, segs, merged)


def candidates_many(lo: np.ndarray, hi: np.ndarray, verts: np.ndarray, P: np.ndarray,
                    Q: np.ndarray, budget: int = 2_000_000) -> list[np.ndarray]:
    """:func:`candidates` of many segments ``P[k] Q[k]`` at once (vectorised in chunks of
    about ``budget`` segment-element pairs)."""
    out = []
    step = max(1, budget // max(1, len(lo)))
    for s0 in range(0, len(P), step):
        p, q = P[s0:s0 + step, None, :], Q[s0:s0 + step, None, :]        # (s, 1, 2)
        near = np.all(lo[None] <= np.maximum(p, q), axis=2) & np.all(
            hi[None] >= np.minimum(p, q), axis=2)                         # (s, m)
        for k in range(near.shape[0]):
            idx = np.flatnonzero(near[k])
            out.append(_line_filter(idx, verts, P[s0 + k], Q[s0 + k]) if len(idx) else idx)
    return out


def candidates(lo: np.ndarray, hi: np.ndarray, verts: np.ndarray, p: np.ndarray, q: np.ndarray,
               index=None) -> np.ndarray:
    """Triangles (or copies) that may meet the segment ``pq`` (float filter, a superset).

    Parameters
    ----------
    lo, hi : ndarray (m, 2)
        Element bounding boxes.
    verts : ndarray (m, 3, 2)
        Element vertices.
    p, q : ndarray (2,)
        The segment's ends (floats, exact).
    index : ElementIndex, optional
        Spatial index over the same elements, to avoid scanning all of them.

    A triangle is dropped only when its box misses the segment's, when all its vertices are
    clearly on one side of the segment's line, or clearly beyond one of its ends, by a margin
    far above the rounding error of the evaluation.
    """
    near = boxes_meeting(lo, hi, np.minimum(p, q), np.maximum(p, q), index)
    if len(near) == 0:
        return near
    return _line_filter(near, verts, p, q)


def _line_filter(near: np.ndarray, verts: np.ndarray, p: np.ndarray, q: np.ndarray):
    """The elements of ``near`` not clearly off the segment's line or beyond its ends."""
    d = q - p
    n = np.array([-d[1], d[0]])
    rel = verts[near] - p                                          # (k, 3, 2)
    dd = np.abs(d).sum()
    margin = 1e-9 * (np.abs(rel).sum(axis=2) * dd + dd * dd) + 1e-300
    s = rel @ n
    keep = np.any(s <= margin, axis=1) & np.any(s >= -margin, axis=1)
    t = rel @ d
    keep &= np.any(t >= -margin, axis=1) & np.any(t <= d @ d + margin, axis=1)
    return near[keep]
