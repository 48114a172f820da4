"""Conforming refinement of the background (embedding) mesh, its quality, and cut fronts.

Two refinements, both conforming (no hanging nodes), both returning for every new tetrahedron
the tetrahedron of the input mesh it lies in (``ancestor``), so that a mark on the old mesh can
be carried to the new one:

* :func:`bisect` refines tetrahedra in all three directions by scikit-fem's longest-edge
  bisection (``MeshTet.refined(marked)``, with the closure that keeps the mesh conforming); a
  marked tetrahedron is bisected ``times`` times (3 halve a Kuhn tetrahedron). On Kuhn meshes
  (``box_mesh(pattern="6tet")`` of cubes) the longest edge is unique and every descendant is
  similar to a Kuhn tetrahedron, so the minimum dihedral angle stays 45 degrees.
* :class:`LayeredMesh` is a triangle mesh in the x-y plane extruded through layers in z (each
  prism split into three tetrahedra by the global vertex order, which makes neighbouring prisms
  agree on their quadrilateral faces). :meth:`LayeredMesh.refined` refines the triangles under
  the marked tetrahedra by scikit-fem's red-green-blue refinement of ``MeshTri`` and keeps the
  layers: the refinement for solutions that do not vary through the layers (the crack cases of
  the validation report, nu = 0, one element through the width). Its tetrahedra are needles
  along z: their smallest dihedral angle shrinks with the in-plane size as it does in a uniform
  layered mesh of that size (:func:`min_dihedral` says by how much).
  :meth:`LayeredMesh.bounded` repairs that: it halves the layers under needles and refines the
  triangles of flat prisms until every tetrahedron has a given smallest dihedral angle.
* :class:`LocalLayeredMesh` is the same with a number of z-steps per in-plane vertex (2:1
  balanced between neighbours), tetrahedralized column by column by a sweep whose order is
  global (conforming, no hanging nodes): its :meth:`LocalLayeredMesh.bounded` halves the
  z-steps only in the columns of the needles, so that the thin steps stay near a crack front.

:func:`front_segments` finds the fronts of cut surfaces (edges with one incident triangle,
clipped to the mesh's bounding box) and :func:`distance_to_segments` measures the distance of
tetrahedra to them, for refinement towards cut fronts.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from contextlib import contextmanager

import numpy as np
import skfem

from .errors import MeshError

_TET_FACES_OPPOSITE = ((1, 2, 3), (0, 2, 3), (0, 1, 3), (0, 1, 2))


def min_dihedral(points: np.ndarray, tets: np.ndarray) -> float:
    """Smallest dihedral angle (degrees) over the tetrahedra ``points[tets]``."""
    return float(tet_min_dihedral(points, tets).min()) if len(tets) else np.inf


def tet_min_dihedral(points: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Smallest dihedral angle (degrees) of every tetrahedron ``points[tets]``."""
    X = np.asarray(points, float)[np.asarray(tets)]
    normals = []
    for k, (i, j, m) in enumerate(_TET_FACES_OPPOSITE):
        nrm = np.cross(X[:, j] - X[:, i], X[:, m] - X[:, i])
        s = np.sign(np.einsum("ij,ij->i", nrm, X[:, i] - X[:, k]))          # outward
        normals.append(nrm * s[:, None] / np.linalg.norm(nrm, axis=1)[:, None])
    cos = [-np.einsum("ij,ij->i", normals[a], normals[b])
           for a in range(4) for b in range(a + 1, 4)]
    return np.degrees(np.arccos(np.clip(np.max(cos, axis=0), -1, 1)))


def mesh_min_dihedral(mesh: skfem.MeshTet) -> float:
    """:func:`min_dihedral` of a scikit-fem mesh."""
    return min_dihedral(mesh.p.T, mesh.t.T)


@contextmanager
def _quiet_skfem():
    """scikit-fem logs a warning whenever a mesh it builds has non-contiguous arrays (its own
    refinement does): not the user's business."""
    log = logging.getLogger("skfem")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)


def _contiguous_tet(p: np.ndarray, t: np.ndarray) -> skfem.MeshTet:
    return skfem.MeshTet(np.ascontiguousarray(p, dtype=float),
                         np.ascontiguousarray(t, dtype=np.int64), validate=False)


def locate_in(mesh: skfem.MeshTet, points: np.ndarray, k: int = 12) -> np.ndarray:
    """The tetrahedron of ``mesh`` that holds each point (n, 3): the candidate among the ``k``
    nearest centroids (more if none holds it) whose smallest barycentric coordinate is largest.

    For carrying marks between nested meshes (every point is a child's centroid, strictly
    inside its parent); ``-1`` for a point outside every tetrahedron.
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(points, float)
    P, T = mesh.p.T, mesh.t.T
    x0 = P[T[:, 0]]
    J = np.stack([P[T[:, 1]] - x0, P[T[:, 2]] - x0, P[T[:, 3]] - x0], axis=2)
    Jinv = np.linalg.inv(J)
    tree = cKDTree(P[T].mean(axis=1))
    out = np.full(len(pts), -1, dtype=np.int64)
    todo = np.arange(len(pts))
    m = len(T)
    while len(todo):
        kk = min(k, m)
        _, cand = tree.query(pts[todo], kk)
        cand = cand.reshape(len(todo), kk)
        lam = np.einsum("nkij,nkj->nki", Jinv[cand], pts[todo, None, :] - x0[cand])
        bary = np.concatenate([1 - lam.sum(axis=2, keepdims=True), lam], axis=2)
        score = bary.min(axis=2)
        best = score.argmax(axis=1)
        found = score[np.arange(len(todo)), best] >= -1e-12
        out[todo[found]] = cand[np.arange(len(todo)), best][found]
        if kk == m:
            break
        todo = todo[~found]
        k *= 4
    return out


def bisect(mesh: skfem.MeshTet, marked: np.ndarray,
           times: int = 1) -> tuple[skfem.MeshTet, np.ndarray]:
    """Bisect the marked tetrahedra ``times`` times (longest edge, conforming closure).

    Returns
    -------
    refined : skfem.MeshTet
    ancestor : ndarray (n_new,)
        The tetrahedron of ``mesh`` each new tetrahedron lies in (nested: bisection only
        splits).
    """
    marked = np.unique(np.asarray(marked, dtype=np.int64))
    if len(marked) and (marked[0] < 0 or marked[-1] >= mesh.t.shape[1]):
        raise MeshError(f"bisect: marked tetrahedra must lie in [0, {mesh.t.shape[1]}), "
                        f"got {marked[0]}..{marked[-1]}")
    if times < 1:
        raise MeshError(f"bisect: times must be >= 1, got {times}")
    current = mesh
    ancestor = np.arange(mesh.t.shape[1], dtype=np.int64)
    for _ in range(times):
        if len(marked) == 0:
            break
        with _quiet_skfem():
            new = current.refined(marked.astype(np.int32))
        new = _contiguous_tet(new.p, new.t)
        parent = locate_in(current, new.p[:, new.t].mean(axis=1).T)
        flag = np.zeros(current.t.shape[1], dtype=bool)
        flag[marked] = True
        marked = np.flatnonzero(flag[parent])                      # the marked ones' children
        ancestor = ancestor[parent]
        current = new
    return current, ancestor


class LayeredMesh:
    """A triangle mesh of the x-y plane extruded through z layers, as tetrahedra.

    Parameters
    ----------
    triangles : skfem.MeshTri
        The cross-section.
    z : sequence of float
        Increasing layer coordinates (at least two).

    Attributes
    ----------
    mesh : skfem.MeshTet
        The tetrahedra: layer ``l`` of triangle ``j`` gives tetrahedra ``3 (l n_tri + j) +
        (0, 1, 2)``.
    """

    def __init__(self, triangles: skfem.MeshTri, z: Sequence[float]):
        z = np.asarray(z, dtype=float)
        if z.ndim != 1 or len(z) < 2 or np.any(np.diff(z) <= 0):
            raise MeshError(f"layered mesh: z must be at least two increasing values, got {z}")
        self.triangles = triangles
        self.z = z
        self.mesh = self._extrude()

    @classmethod
    def box(cls, size: Sequence[float], cells: Sequence[int],
            origin: Sequence[float] = (0.0, 0.0, 0.0)) -> LayeredMesh:
        """The box ``origin + [0, size]`` with ``cells = (nx, ny, nz)``: squares cut by their
        diagonal, ``nz`` equal layers."""
        (sx, sy, sz), (nx, ny, nz) = size, (int(n) for n in cells)
        if min(nx, ny, nz) < 1 or min(sx, sy, sz) <= 0:
            raise MeshError(f"layered box: need positive size and cells, got {size}, {cells}")
        ox, oy, oz = (float(o) for o in origin)
        tri = skfem.MeshTri.init_tensor(np.linspace(ox, ox + sx, nx + 1),
                                        np.linspace(oy, oy + sy, ny + 1))
        return cls(tri, np.linspace(oz, oz + sz, nz + 1))

    @classmethod
    def tensor(cls, x: Sequence[float], y: Sequence[float], z: Sequence[float]) -> LayeredMesh:
        """The tensor grid ``x`` by ``y`` (rectangles cut by their diagonal), layers ``z``."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        if min(len(x), len(y)) < 2 or np.any(np.diff(x) <= 0) or np.any(np.diff(y) <= 0):
            raise MeshError("layered tensor mesh: x and y must be increasing, two values or more")
        return cls(skfem.MeshTri.init_tensor(x, y), z)

    def _extrude(self) -> skfem.MeshTet:
        p2, n = self.triangles.p, self.triangles.p.shape[1]
        nl = len(self.z)
        p = np.vstack([np.tile(p2, nl), np.repeat(self.z, n)[None]])
        a, b, c = np.sort(self.triangles.t, axis=0)          # global order: conforming split
        tets = []
        for lay in range(nl - 1):
            lo, up = lay * n, (lay + 1) * n
            tets.append(np.stack([np.stack([a + lo, b + lo, c + lo, a + up]),
                                  np.stack([b + lo, c + lo, a + up, b + up]),
                                  np.stack([c + lo, a + up, b + up, c + up])], axis=1))
        t = np.concatenate([x.reshape(4, -1, order="F") for x in tets], axis=1)
        P = p.T
        d = np.einsum("ij,ij->i", np.cross(P[t[1]] - P[t[0]], P[t[2]] - P[t[0]]),
                      P[t[3]] - P[t[0]])
        t[:, d < 0] = t[[0, 2, 1, 3]][:, d < 0]
        return _contiguous_tet(p, t)

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.t.shape[1])

    def tet_triangle(self) -> np.ndarray:
        """The cross-section triangle of every tetrahedron."""
        return (np.arange(self.mesh.t.shape[1]) // 3) % self.n_triangles

    def refined(self, marked: np.ndarray) -> tuple[LayeredMesh, np.ndarray]:
        """Refine the triangles under the marked tetrahedra (red-green-blue, conforming).

        Returns the new layered mesh and, for every new tetrahedron, the old one that holds its
        centroid (``ancestor``; a new tetrahedron lies in the old prism, not always in one of
        its three tetrahedra).
        """
        marked = np.asarray(marked, dtype=np.int64)
        tri = np.unique(self.tet_triangle()[marked])
        if len(tri) == 0:
            return self, np.arange(self.mesh.t.shape[1])
        with _quiet_skfem():
            new_tri = self.triangles.refined(tri.astype(np.int32))
        new_tri = skfem.MeshTri(np.ascontiguousarray(new_tri.p),
                                np.ascontiguousarray(new_tri.t), validate=False)
        out = LayeredMesh(new_tri, self.z)
        return out, locate_in(self.mesh, out.mesh.p[:, out.mesh.t].mean(axis=1).T)

    def bounded(self, min_angle: float, max_rounds: int = 12) -> LayeredMesh:
        """This mesh with every tetrahedron's smallest dihedral angle at least ``min_angle``
        degrees, where the cross-section allows it: layers are halved where a tetrahedron is
        a needle (its layer thicker than its triangle, ``sqrt(2 area)``), triangles refined in
        the plane (red-green-blue) where it is flat. Both only split prisms, so the result is
        conforming and every new prism lies in an old one (a new tetrahedron lies in an old
        prism, not always in one of its three tetrahedra, as with :meth:`refined`).

        Extruding a triangle of smallest angle ``alpha`` through a layer of thickness ``H``
        gives tetrahedra whose smallest dihedral angle is a function of ``alpha`` and the
        aspect ``H / h`` alone, largest near aspect 1 (45 degrees for a right isosceles
        triangle) and going to zero like ``h / H`` (needles) and ``H / h`` (flat tetrahedra).
        A bound below that at aspect 1 is therefore reached by halving layers and refining
        triangles; red-green-blue refinement keeps ``alpha`` bounded, so the bound does not
        decay with the level. ``max_rounds`` caps the repair (a bound above what the
        triangles' shapes allow is never reached: the mesh of the last round is returned and
        :func:`mesh_min_dihedral` says what it has).
        """
        cur = self
        for _ in range(max_rounds):
            low = tet_min_dihedral(cur.mesh.p.T, cur.mesh.t.T) < min_angle
            if not low.any():
                break
            tri = cur.tet_triangle()[low]
            layer = np.flatnonzero(low) // (3 * cur.n_triangles)
            thick = np.diff(cur.z)[layer]
            needle = thick > _triangle_size(cur.triangles)[tri]
            if needle.any():
                split = np.unique(layer[needle])
                mid = 0.5 * (cur.z[split] + cur.z[split + 1])
                cur = LayeredMesh(cur.triangles, np.sort(np.concatenate([cur.z, mid])))
                continue
            with _quiet_skfem():
                new_tri = cur.triangles.refined(np.unique(tri).astype(np.int32))
            cur = LayeredMesh(skfem.MeshTri(np.ascontiguousarray(new_tri.p),
                                            np.ascontiguousarray(new_tri.t), validate=False),
                              cur.z)
        return cur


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
            needle = cur.tet_step()[low] > _triangle_size(cur.triangles)[tri]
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

    with _quiet_skfem():
        new = triangles.refined(np.asarray(tri, dtype=np.int32))
    new = skfem.MeshTri(np.ascontiguousarray(new.p), np.ascontiguousarray(new.t),
                        validate=False)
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
    P = p.T
    d = np.einsum("ij,ij->i", np.cross(P[t[1]] - P[t[0]], P[t[2]] - P[t[0]]), P[t[3]] - P[t[0]])
    t[:, d < 0] = t[[0, 2, 1, 3]][:, d < 0]
    step = P[nxt[o], 2] - P[number[start[s_v] + s_i[o]], 2]
    return _contiguous_tet(p, t), s_tri, s_v, step


def _heights(z: np.ndarray, m: np.ndarray, K: int) -> np.ndarray:
    """z of the height ``m`` in units of the finest step ``2^-K`` of a base layer (exact at
    the base nodes: the fraction is a dyadic number)."""
    layer = np.minimum(m >> K, len(z) - 2)
    frac = (m - (layer << K)) / float(1 << K)
    inner = z[layer] + (z[layer + 1] - z[layer]) * frac
    return np.select([frac == 0, frac == 1], [z[layer], z[layer + 1]], inner)

def _triangle_size(tri: skfem.MeshTri) -> np.ndarray:
    """``sqrt(2 area)`` of every triangle (the leg of a right isosceles one)."""
    X = tri.p.T[tri.t.T]
    u, v = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    return np.sqrt(np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]))


def front_segments(surfaces, bounds: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Front segments (k, 2, 3) of cut surfaces: their boundary edges (one incident triangle
    after merging coincident vertices) clipped to the box ``bounds``."""
    segs = []
    for pts, tris in surfaces:
        pts = np.asarray(pts, float)
        tris = np.asarray(tris, dtype=np.int64)
        _, inv = np.unique(pts, axis=0, return_inverse=True)
        t = inv.reshape(-1)[tris]
        e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
        first = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
        _, idx, counts = np.unique(e, axis=0, return_index=True, return_counts=True)
        for i in idx[counts == 1]:
            seg = _clip_segment(pts[first[i, 0]], pts[first[i, 1]], *bounds)
            if seg is not None:
                segs.append(seg)
    return np.array(segs, dtype=float).reshape(-1, 2, 3)


def _clip_segment(a, b, lo, hi):
    """The part of segment ``ab`` inside the closed box ``[lo, hi]`` (Liang-Barsky), or None."""
    t0, t1 = 0.0, 1.0
    d = b - a
    for i in range(3):
        if d[i] == 0:
            if a[i] < lo[i] or a[i] > hi[i]:
                return None
            continue
        s0, s1 = (lo[i] - a[i]) / d[i], (hi[i] - a[i]) / d[i]
        t0, t1 = max(t0, min(s0, s1)), min(t1, max(s0, s1))
        if t0 > t1:
            return None
    return np.array([a + t0 * d, a + t1 * d])


def distance_to_segments(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Euclidean distance of every point (n, 3) to the nearest segment (k, 2, 3)."""
    pts = np.asarray(points, float)
    if len(segments) == 0:
        return np.full(len(pts), np.inf)
    out = np.full(len(pts), np.inf)
    for a, b in segments:
        d = b - a
        L2 = float(d @ d)
        s = np.zeros(len(pts)) if L2 == 0 else np.clip((pts - a) @ d / L2, 0.0, 1.0)
        out = np.minimum(out, np.linalg.norm(pts - (a + s[:, None] * d), axis=1))
    return out


def tet_front_distance(mesh: skfem.MeshTet, segments: np.ndarray) -> np.ndarray:
    """Distance of every tetrahedron to the fronts, approximated from above by the distance of
    its nearest vertex or centroid (enough to mark a band of elements around a front)."""
    P = mesh.p.T
    T = mesh.t.T
    d = distance_to_segments(P, segments)[T].min(axis=1)
    return np.minimum(d, distance_to_segments(P[T].mean(axis=1), segments))


def tet_size(mesh: skfem.MeshTet) -> np.ndarray:
    """Longest edge of every tetrahedron."""
    X = mesh.p.T[mesh.t.T]
    e = [np.linalg.norm(X[:, i] - X[:, j], axis=1) for i in range(4) for j in range(i + 1, 4)]
    return np.max(e, axis=0)


__all__ = ["LayeredMesh", "LocalLayeredMesh", "balanced_levels", "bisect",
           "distance_to_segments", "front_segments", "locate_in", "mesh_min_dihedral",
           "min_dihedral", "tet_front_distance", "tet_min_dihedral", "tet_size"]
