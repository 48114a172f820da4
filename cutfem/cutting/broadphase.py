"""Broad phase: which tetrahedra (or copies) a cutting triangle may touch.

A float filter, vectorised over all elements: bounding boxes, then the side of the triangle's
plane with a margin far above any rounding error. It may keep too many candidates, never too
few; the exact tests in :mod:`cutfem.cutting.cells` decide.
"""

from __future__ import annotations

import itertools

import numpy as np


class ElementIndex:
    """A k-d tree over element centroids: elements near a box without scanning them all."""

    def __init__(self, verts: np.ndarray):
        from scipy.spatial import cKDTree

        centre = verts.mean(axis=1)
        self.tree = cKDTree(centre)
        self.reach = float(np.linalg.norm(verts - centre[:, None, :], axis=2).max())

    def near(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Elements that may meet the box [lo, hi] (a superset, in increasing order)."""
        c, r = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
        # widened by a relative 1e-9: the tree's float distances decide nothing exactly
        idx = self.tree.query_ball_point(c, (r + self.reach) * (1 + 1e-9) + 1e-300)
        return np.array(sorted(idx), dtype=np.int64)

    def near_points(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(point, element)`` pairs of elements that may contain each point (a superset),
        sorted by point, then element; one vectorised query for all points."""
        # an element holding a point has its centroid within ``reach`` of it
        found = self.tree.query_ball_point(points, self.reach * (1 + 1e-9) + 1e-300)
        counts = np.fromiter(map(len, found), dtype=np.int64, count=len(found))
        element = np.fromiter(itertools.chain.from_iterable(found), dtype=np.int64,
                              count=int(counts.sum()))
        point = np.repeat(np.arange(len(found), dtype=np.int64), counts)
        order = np.lexsort((element, point))
        return point[order], element[order]


def boxes_meeting(lo: np.ndarray, hi: np.ndarray, qlo: np.ndarray, qhi: np.ndarray,
                  index: ElementIndex | None = None) -> np.ndarray:
    """Indices (ascending with ``index=None``) of the element boxes ``lo``, ``hi`` (m, d) that
    meet the closed box ``qlo``, ``qhi``; ``index`` a spatial index over the same elements."""
    if index is None:
        return np.flatnonzero(np.all(lo <= qhi, axis=1) & np.all(hi >= qlo, axis=1))
    near = index.near(qlo, qhi)
    return near[np.all(lo[near] <= qhi, axis=1) & np.all(hi[near] >= qlo, axis=1)]


def candidates(lo: np.ndarray, hi: np.ndarray, verts: np.ndarray, tri: np.ndarray,
               index: ElementIndex | None = None, nodes: tuple | None = None) -> np.ndarray:
    """Indices of elements that may meet a triangle (or a planar convex polygon).

    Parameters
    ----------
    lo, hi : ndarray (m, 3)
        Element bounding boxes (exact: computed from float vertices).
    verts : ndarray (m, 4, 3)
        Element vertices.
    tri : ndarray (n, 3)
        Vertices of the triangle or polygon (floats, exact), in order around it.
    index : ElementIndex, optional
        Spatial index over the same elements, to avoid scanning all of them.
    nodes : (X (N, 3), T (m, 4)), optional
        The nodes and elements ``verts`` comes from (``verts == X[T]``): where the box holds
        many elements, the side of the polygon's plane is worked out once per node and
        gathered (the same float values as per element vertex).
    """
    near = boxes_meeting(lo, hi, tri.min(axis=0), tri.max(axis=0), index)
    if len(near) == 0:
        return near
    a = tri[0]
    rel_tri = tri - a
    n = np.cross(rel_tri[1:-1], rel_tri[2:]).sum(axis=0)      # twice the area vector
    # |error| <= c * eps * (sum of |u| |v| over the fan) * |x - a|; 1e-9 is far above that
    fan = float(np.sum(np.linalg.norm(rel_tri[1:-1], axis=1) * np.linalg.norm(rel_tri[2:],
                                                                           axis=1)))
    if nodes is None or 4 * len(near) < len(nodes[0]):        # few elements: per vertex
        rel = verts[near] - a                               # (k, 4, 3)
        s, margin = _side(rel, n), 1e-9 * fan * np.abs(rel).sum(axis=2)
    else:
        X, T = nodes
        used = T[near]
        s_node, margin_node = _side(X - a, n), 1e-9 * fan * np.abs(X - a).sum(axis=1)
        s, margin = s_node[used], margin_node[used]
    keep = np.any(s <= margin, axis=1) & np.any(s >= -margin, axis=1)
    near = near[keep]
    return near[~_outside_prism(verts[near] - a, rel_tri, n)]


def _side(rel: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``rel @ n`` over the last axis, summed in one fixed order whatever the shape (so per
    node and per element vertex give the same floats)."""
    return (rel[..., 0] * n[0] + rel[..., 1] * n[1]) + rel[..., 2] * n[2]


def _outside_prism(rel: np.ndarray, poly: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Elements wholly and clearly outside the right prism over the polygon.

    The prism is bounded by the planes through each edge that contain the normal ``n``; an
    element with all its vertices beyond one of them, by a margin far above rounding, cannot
    meet the polygon (which lies inside the prism). ``rel`` and ``poly`` are relative to the
    polygon's first vertex.
    """
    out = np.zeros(len(rel), dtype=bool)
    centre = poly.mean(axis=0)
    for k in range(len(poly)):
        p, q = poly[k], poly[(k + 1) % len(poly)]
        m = np.cross(q - p, n)                       # normal of the edge plane
        if m @ (centre - p) > 0:
            m = -m                                   # point away from the polygon
        s = (rel - p) @ m
        margin = 1e-9 * np.linalg.norm(m) * (np.abs(rel - p).sum(axis=2) + 1e-300)
        out |= np.all(s > margin, axis=1)
    return out
