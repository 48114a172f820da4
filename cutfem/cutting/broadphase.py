"""Broad phase: which tetrahedra (or copies) a cutting triangle may touch.

A float filter, vectorised over all elements: bounding boxes, then the side of the triangle's
plane with a margin far above any rounding error. It may keep too many candidates, never too
few; the exact tests in :mod:`cutfem.cutting.cells` decide.
"""

from __future__ import annotations

import itertools

import numpy as np

#: The plane-side and prism tests' margin, relative to the magnitudes of their terms: far above
#: the rounding error (about 1e-15 of them) of the float expressions. Tests set it to 0 to see
#: the near-plane elements lost.
MARGIN = 1e-9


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
        point, element = _pairs(self.tree.query_ball_point(points,
                                                           self.reach * (1 + 1e-9) + 1e-300))
        order = np.lexsort((element, point))
        return point[order], element[order]

    def near_boxes(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(box, element)`` pairs of elements that may meet each box ``[lo[i], hi[i]]`` (a
        superset of those :meth:`near` gives per box), in one vectorised query."""
        c, r = 0.5 * (lo + hi), 0.5 * np.linalg.norm(hi - lo, axis=1)
        return _pairs(self.tree.query_ball_point(c, (r + self.reach) * (1 + 1e-9) + 1e-300))


def _pairs(found) -> tuple[np.ndarray, np.ndarray]:
    """``(query, element)`` arrays of the per-query element lists of a k-d tree query."""
    counts = np.fromiter(map(len, found), dtype=np.int64, count=len(found))
    element = np.fromiter(itertools.chain.from_iterable(found), dtype=np.int64,
                          count=int(counts.sum()))
    return np.repeat(np.arange(len(found), dtype=np.int64), counts), element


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
    # |error| <= c * eps * (sum of |u| |v| over the fan) * |x - a|; MARGIN is far above that
    fan = float(np.sum(np.linalg.norm(rel_tri[1:-1], axis=1) * np.linalg.norm(rel_tri[2:],
                                                                           axis=1)))
    if nodes is None or 4 * len(near) < len(nodes[0]):        # few elements: per vertex
        rel = verts[near] - a                               # (k, 4, 3)
        s, margin = _side(rel, n), MARGIN * fan * np.abs(rel).sum(axis=2)
    else:
        X, T = nodes
        used = T[near]
        s_node, margin_node = _side(X - a, n), MARGIN * fan * np.abs(X - a).sum(axis=1)
        s, margin = s_node[used], margin_node[used]
    keep = np.any(s <= margin, axis=1) & np.any(s >= -margin, axis=1)
    near = near[keep]
    return near[~_outside_prism(verts[near] - a, rel_tri, n)]


def _side(rel: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``rel @ n`` over the last axis (``n`` one normal, or one per row, broadcast), summed in
    one fixed order whatever the shape (so per node, per element vertex and per pair give the
    same floats)."""
    return (rel[..., 0] * n[..., 0] + rel[..., 1] * n[..., 1]) + rel[..., 2] * n[..., 2]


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
        margin = MARGIN * np.linalg.norm(m) * (np.abs(rel - p).sum(axis=2) + 1e-300)
        out |= np.all(s > margin, axis=1)
    return out


#: Pairs worked on at once by :func:`candidates_many` (bounds its temporary arrays).
PAIRS_PER_CHUNK = 1 << 18


def candidates_many(lo: np.ndarray, hi: np.ndarray, verts: np.ndarray, polys: list,
                    index: ElementIndex) -> tuple[np.ndarray, np.ndarray]:
    """:func:`candidates` of many polygons at once: ``(polygon, element)`` pairs, sorted by
    polygon, then element.

    The triangles are filtered together (one query of the spatial index for all their boxes,
    then the box, plane-side and prism tests over all (triangle, element) pairs), with the
    same float expressions and margins as :func:`candidates`; other polygons go through
    :func:`candidates` one by one. ``polys`` is a list of float vertex arrays (n_i, 3).
    """
    tri = [i for i, p in enumerate(polys) if len(p) == 3]
    out_p, out_e = [], []
    if tri:
        V = np.array([polys[i] for i in tri], dtype=float)               # (nt, 3, 3)
        q, e = index.near_boxes(V.min(axis=1), V.max(axis=1))
        q, e = _boxes_kept(lo, hi, V, q, e)
        bounds = np.searchsorted(q, np.arange(len(tri)), side="left")
        starts = _chunk_starts(bounds, len(q))
        for a, b in zip(starts[:-1], starts[1:], strict=True):
            keep = _triangle_filter(verts, V, q[a:b], e[a:b])
            out_p.append(np.asarray(tri, dtype=np.int64)[q[a:b][keep]])
            out_e.append(e[a:b][keep])
    for i, p in enumerate(polys):
        if len(p) != 3:
            got = candidates(lo, hi, verts, np.asarray(p, float), index)
            out_p.append(np.full(len(got), i, dtype=np.int64))
            out_e.append(got)
    if not out_p:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    p, e = np.concatenate(out_p), np.concatenate(out_e)
    order = np.lexsort((e, p))
    return p[order], e[order]


def _boxes_kept(lo, hi, V, q, e):
    """The pairs whose element box meets the triangle's box (the exact float comparisons of
    :func:`boxes_meeting`), sorted by triangle, then element."""
    qlo, qhi = V.min(axis=1), V.max(axis=1)
    ok = np.all(lo[e] <= qhi[q], axis=1) & np.all(hi[e] >= qlo[q], axis=1)
    q, e = q[ok], e[ok]
    order = np.lexsort((e, q))
    return q[order], e[order]


def _chunk_starts(bounds: np.ndarray, n_pairs: int) -> list[int]:
    """Pair offsets at triangle boundaries (``bounds``: each triangle's first pair), about
    :data:`PAIRS_PER_CHUNK` pairs apart."""
    ends = np.r_[bounds, n_pairs]
    cut = np.searchsorted(bounds, np.arange(0, n_pairs, PAIRS_PER_CHUNK), side="left")
    return np.unique(np.r_[0, ends[cut], n_pairs]).tolist()


def _triangle_filter(verts: np.ndarray, V: np.ndarray, q: np.ndarray,
                     e: np.ndarray) -> np.ndarray:
    """The plane-side and prism tests of :func:`candidates` over (triangle, element) pairs:
    True where the pair is kept."""
    a = V[:, 0]
    rel_tri = V - a[:, None, :]                                       # (nt, 3, 3)
    n = np.cross(rel_tri[:, 1], rel_tri[:, 2])
    norms = np.linalg.norm(rel_tri[:, 1:], axis=2)
    fan = norms[:, 0] * norms[:, 1]
    rel = verts[e] - a[q][:, None, :]                                 # (k, 4, 3)
    s = _side(rel, n[q][:, None, :])
    margin = MARGIN * fan[q][:, None] * np.abs(rel).sum(axis=2)
    keep = np.any(s <= margin, axis=1) & np.any(s >= -margin, axis=1)
    centre = rel_tri.mean(axis=1)
    for k in range(3):
        p, r = rel_tri[:, k], rel_tri[:, (k + 1) % 3]
        m = np.cross(r - p, n)                                          # edge plane normals
        flip = np.einsum("ij,ij->i", m, centre - p) > 0
        m[flip] = -m[flip]                                             # away from the triangle
        d = rel - p[q][:, None, :]
        s = _side(d, m[q][:, None, :])
        margin = MARGIN * np.linalg.norm(m, axis=1)[q][:, None] * (np.abs(d).sum(axis=2)
                                                                 + 1e-300)
        keep &= ~np.all(s > margin, axis=1)
    return keep
