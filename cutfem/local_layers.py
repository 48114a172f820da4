"""Layered meshes whose z-steps are local to the columns: thin layers only near a crack front.

:class:`LocalLayeredMesh` is :class:`cutfem.refine.LayeredMesh` with a number of z-steps per
in-plane vertex (2:1 balanced between neighbours), tetrahedralized column by column by a sweep
whose order is global, so that the mesh is conforming with no hanging nodes; its
:meth:`LocalLayeredMesh.bounded` keeps an angle bound by halving the z-steps only in the
columns of the needles (docs/adapt.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import skfem

from .errors import MeshError
from .refine import (
    LayeredMesh,
    locate_in,
    positively_oriented,
    refined_triangles,
    tet_mesh,
    tet_min_dihedral,
    triangle_size,
)


class LocalLayeredMesh:
    """A triangle mesh of the x-y plane extruded through z, with a number of z-steps that
    varies per in-plane vertex: the layered mesh whose thin layers stay local.

    Vertex ``v`` of the cross-section carries the z-nodes that split every base layer
    ``[z[l], z[l + 1]]`` into ``2**levels[v]`` equal steps. Neighbouring vertices differ by one
    level at most (2:1 balance, enforced by raising the smaller one). Every column (a triangle
    ``a < b < c`` and its three vertical lines) is swept from its bottom triangle upwards: the
    steps of the three lines are taken in the order of a global key that depends on the step
    alone (its mid-height in units of half the finest step, then the vertex index), and each
    step of line ``v`` emits the tetrahedron (the current nodes of ``a``, ``b``, ``c``, in the
    order they were reached; the next node of ``v``) and advances ``v``. Every tetrahedron has
    a vertical edge on one line and a point on each other line, so its volume is (step length)
    x (triangle area) / 3 > 0. The lateral strip between two lines is triangulated by the
    interleaving of their steps, which is the restriction of the global order: both columns
    that share the strip agree, so the mesh is conforming with no hanging nodes. With equal
    levels everywhere the sweep is the split of :class:`LayeredMesh` (the same points and
    tetrahedra, in the same order).

    Parameters
    ----------
    triangles : skfem.MeshTri
        The cross-section.
    z : sequence of float
        Increasing base layer coordinates (at least two).
    levels : array of int, optional
        Level of every cross-section vertex (default 0); raised where the 2:1 balance needs it.

    Attributes
    ----------
    mesh : skfem.MeshTet
        The tetrahedra, ordered by the mid-height of their vertical edge, then triangle, then
        vertex.
    levels : ndarray of int
        The balanced levels.
    """

    def __init__(self, triangles: skfem.MeshTri, z: Sequence[float],
                 levels: np.ndarray | None = None):
        z = np.asarray(z, dtype=float)
        if z.ndim != 1 or len(z) < 2 or np.any(np.diff(z) <= 0):
            raise MeshError(f"local layered mesh: z must be at least two increasing values, "
                            f"got {z}")
        n = triangles.p.shape[1]
        lv = np.zeros(n, dtype=np.int64) if levels is None else np.asarray(levels, np.int64)
        if lv.shape != (n,) or np.any(lv < 0):
            raise MeshError(f"local layered mesh: levels must be {n} integers >= 0")
        self.triangles = triangles
        self.z = z
        self.levels = balanced_levels(triangles, lv)
        self.mesh, self._tri, self._line, self._step = _column_sweep(
            triangles.p, triangles.t, z, self.levels)

    @classmethod
    def box(cls, size: Sequence[float], cells: Sequence[int],
            origin: Sequence[float] = (0.0, 0.0, 0.0)) -> LocalLayeredMesh:
        """:meth:`LayeredMesh.box` with all levels 0 (the same mesh)."""
        lay = LayeredMesh.box(size, cells, origin)
        return cls(lay.triangles, lay.z)

    @classmethod
    def tensor(cls, x: Sequence[float], y: Sequence[float],
               z: Sequence[float]) -> LocalLayeredMesh:
        """:meth:`LayeredMesh.tensor` with all levels 0 (the same mesh)."""
        lay = LayeredMesh.tensor(x, y, z)
        return cls(lay.triangles, lay.z)

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.t.shape[1])

    def tet_triangle(self) -> np.ndarray:
        """The cross-section triangle of every tetrahedron."""
        return self._tri

    def tet_line(self) -> np.ndarray:
        """The cross-section vertex whose vertical line holds every tetrahedron's z-edge."""
        return self._line

    def tet_step(self) -> np.ndarray:
        """The length of every tetrahedron's vertical edge (its z-step)."""
        return self._step

    def raised(self, vertices: np.ndarray, to: np.ndarray | None = None) -> LocalLayeredMesh:
        """This mesh with the levels of ``vertices`` raised by one (or to at least ``to``),
        balanced again."""
        lv = self.levels.copy()
        vertices = np.asarray(vertices, dtype=np.int64)
        np.maximum.at(lv, vertices, lv[vertices] + 1 if to is None else np.asarray(to))
        return LocalLayeredMesh(self.triangles, self.z, lv)

    def refined(self, marked: np.ndarray) -> tuple[LocalLayeredMesh, np.ndarray]:
        """Refine the triangles under the marked tetrahedra in the plane (red-green-blue,
        conforming); a new vertex (an edge midpoint) gets the larger level of its edge's ends.

        Returns the new mesh and, for every new tetrahedron, the old one that holds its
        centroid (``ancestor``; the new columns lie in the old ones, a new tetrahedron not
        always in one old tetrahedron).
        """
        tri = np.unique(self.tet_triangle()[np.asarray(marked, dtype=np.int64)])
        if len(tri) == 0:
            return self, np.arange(self.mesh.t.shape[1])
        new_tri, levels = _refined_section(self.triangles, tri, self.levels)
        out = LocalLayeredMesh(new_tri, self.z, levels)
        return out, locate_in(self.mesh, out.mesh.p[:, out.mesh.t].mean(axis=1).T)

    def bounded(self, min_angle: float, max_rounds: int = 24) -> LocalLayeredMesh:
        """This mesh with every tetrahedron's smallest dihedral angle at least ``min_angle``
        degrees where the cross-section allows it, refined locally: where a tetrahedron is a
        needle (its z-step longer than its triangle's size ``sqrt(2 area)``) the levels of its
        triangle's vertices are raised above its line's, where it is flat its triangle is
        refined in the plane (red-green-blue); then the 2:1 balance is restored. Repeated until
        no tetrahedron is below the bound or after ``max_rounds`` (the last mesh is returned;
        :func:`mesh_min_dihedral` says what it has).
        """
        cur = self
        for _ in range(max_rounds):
            low = np.flatnonzero(tet_min_dihedral(cur.mesh.p.T, cur.mesh.t.T) < min_angle)
            if len(low) == 0:
                break
            tri = cur.tet_triangle()[low]
            needle = cur.tet_step()[low] > triangle_size(cur.triangles)[tri]
            if needle.any():
                corners = cur.triangles.t[:, tri[needle]]
                target = np.broadcast_to(cur.levels[cur.tet_line()[low[needle]]] + 1,
                                         corners.shape)
                cur = cur.raised(corners.ravel(), target.ravel())
                continue
            new_tri, levels = _refined_section(cur.triangles, np.unique(tri), cur.levels)
            cur = LocalLayeredMesh(new_tri, cur.z, levels)
        return cur


def balanced_levels(triangles: skfem.MeshTri, levels: np.ndarray) -> np.ndarray:
    """The smallest levels >= ``levels`` with ``|k(a) - k(b)| <= 1`` across every edge."""
    lv = np.asarray(levels, dtype=np.int64).copy()
    a, b = triangles.facets
    while True:
        need = np.maximum(lv[a] - 1, 0)
        before = lv.copy()
        np.maximum.at(lv, b, need)
        np.maximum.at(lv, a, np.maximum(lv[b] - 1, 0))
        if np.array_equal(lv, before):
            return lv


def _refined_section(triangles: skfem.MeshTri, tri: np.ndarray,
                     levels: np.ndarray) -> tuple[skfem.MeshTri, np.ndarray]:
    """``(new triangles, new levels)``: red-green-blue refinement of the triangles ``tri``;
    the old vertices keep their numbers (scikit-fem appends the new ones), a new vertex is an
    edge midpoint and gets the larger level of that edge's ends."""
    from scipy.spatial import cKDTree

    new = refined_triangles(triangles, tri)
    n_old = triangles.p.shape[1]
    if not np.array_equal(new.p[:, :n_old], triangles.p):
        raise MeshError("in-plane refinement renumbered the old vertices")
    edges = triangles.facets
    mid = 0.5 * (triangles.p[:, edges[0]] + triangles.p[:, edges[1]])
    dist, e = cKDTree(mid.T).query(new.p[:, n_old:].T)
    scale = np.linalg.norm(triangles.p[:, edges[0]] - triangles.p[:, edges[1]], axis=0)[e]
    if np.any(dist > 1e-9 * scale):
        raise MeshError("in-plane refinement made a vertex that is no edge midpoint")
    lv = np.concatenate([levels, np.maximum(levels[edges[0, e]], levels[edges[1, e]])])
    return new, lv


def _column_sweep(p2: np.ndarray, tris: np.ndarray, z: np.ndarray, levels: np.ndarray):
    """The tetrahedra of :class:`LocalLayeredMesh`: ``(mesh, triangle, line, step length)``
    per tetrahedron."""
    n, n0 = p2.shape[1], len(z) - 1
    K = int(levels.max()) if len(levels) else 0
    nsteps = n0 << levels                                    # z-steps of every vertex
    # nodes: vertex v, index i = 0..nsteps[v]; height m = i 2^(K - k(v)) in finest steps
    start = np.concatenate([[0], np.cumsum(nsteps + 1)])
    node_v = np.repeat(np.arange(n), nsteps + 1)
    node_i = np.arange(start[-1]) - start[node_v]
    node_m = node_i << (K - levels[node_v])
    order = np.lexsort((node_v, node_m))                     # by height, then vertex
    number = np.empty(len(order), dtype=np.int64)
    number[order] = np.arange(len(order))
    p = np.vstack([p2[:, node_v[order]], _heights(z, node_m[order], K)[None]])

    # steps of the three lines of every triangle, swept in the global order
    a_b_c = np.sort(tris, axis=0)
    ntri = a_b_c.shape[1]
    per = nsteps[a_b_c]                                      # (3, ntri)
    s_tri = np.repeat(np.tile(np.arange(ntri), 3), per.ravel())
    s_corner = np.repeat(np.repeat(np.arange(3), ntri), per.ravel())
    s_v = a_b_c[s_corner, s_tri]
    first = np.concatenate([[0], np.cumsum(per.ravel())])
    s_i = np.arange(first[-1]) - np.repeat(first[:-1], per.ravel())
    s_mid = (2 * s_i + 1) << (K - levels[s_v])               # mid-height in half finest steps
    o = np.lexsort((s_v, s_mid, s_tri))
    s_tri, s_corner, s_v, s_i, s_mid = s_tri[o], s_corner[o], s_v[o], s_i[o], s_mid[o]
    S = len(o)
    tri_first = np.searchsorted(s_tri, np.arange(ntri))
    onehot = s_corner[:, None] == np.arange(3)[None]
    done = np.cumsum(onehot, axis=0) - onehot                # steps of each corner before
    done -= done[tri_first[s_tri]]
    pos = np.arange(S)
    # creation stamp of every corner's current node: the position of the step that made it,
    # or (bottom nodes) before the triangle's first step, in vertex order
    stamp = np.empty((S, 3), dtype=np.int64)
    for q in range(3):
        last = np.maximum.accumulate(np.where(s_corner == q, pos, -1))
        last = np.concatenate([[-1], last[:-1]])
        stamp[:, q] = np.where(done[:, q] > 0, last, tri_first[s_tri] - 3 + q)
    cur = number[start[a_b_c[:, s_tri].T] + done]            # (S, 3) current nodes
    cur = np.take_along_axis(cur, np.argsort(stamp, axis=1), axis=1)
    nxt = number[start[s_v] + s_i + 1]
    t = np.vstack([cur.T, nxt[None]])
    o = np.lexsort((s_v, s_tri, s_mid))                      # by height, triangle, vertex
    t, s_tri, s_v = t[:, o], s_tri[o], s_v[o]
    t = positively_oriented(p, t)
    step = p[2, nxt[o]] - p[2, number[start[s_v] + s_i[o]]]
    return tet_mesh(p, t), s_tri, s_v, step


def _heights(z: np.ndarray, m: np.ndarray, K: int) -> np.ndarray:
    """z of the height ``m`` in units of the finest step ``2^-K`` of a base layer (exact at
    the base nodes: the fraction is a dyadic number)."""
    layer = np.minimum(m >> K, len(z) - 2)
    frac = (m - (layer << K)) / float(1 << K)
    inner = z[layer] + (z[layer + 1] - z[layer]) * frac
    return np.select([frac == 0, frac == 1], [z[layer], z[layer + 1]], inner)


__all__ = ["LocalLayeredMesh", "balanced_levels"]
