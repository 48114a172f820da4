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
* :class:`cutfem.local_layers.LocalLayeredMesh` is the same with a number of z-steps per
  in-plane vertex, whose ``bounded`` halves the z-steps only in the columns of the needles.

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


def positively_oriented(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The tetrahedra ``t`` (4, m) of the points ``p`` (3, n), those of negative volume with
    their vertices 1 and 2 swapped (in place; the layered constructions make none flat)."""
    P = p.T
    d = np.einsum("ij,ij->i", np.cross(P[t[1]] - P[t[0]], P[t[2]] - P[t[0]]), P[t[3]] - P[t[0]])
    t[:, d < 0] = t[[0, 2, 1, 3]][:, d < 0]
    return t


def tet_mesh(p: np.ndarray, t: np.ndarray) -> skfem.MeshTet:
    """A ``skfem.MeshTet`` of the points (3, n) and tetrahedra (4, m) as given (contiguous
    arrays, not validated: the callers build them conforming)."""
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
        new = tet_mesh(new.p, new.t)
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
        return tet_mesh(p, positively_oriented(p, t))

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
        out = LayeredMesh(refined_triangles(self.triangles, tri), self.z)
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
            needle = thick > triangle_size(cur.triangles)[tri]
            if needle.any():
                split = np.unique(layer[needle])
                mid = 0.5 * (cur.z[split] + cur.z[split + 1])
                cur = LayeredMesh(cur.triangles, np.sort(np.concatenate([cur.z, mid])))
                continue
            cur = LayeredMesh(refined_triangles(cur.triangles, np.unique(tri)), cur.z)
        return cur


def triangle_size(tri: skfem.MeshTri) -> np.ndarray:
    """``sqrt(2 area)`` of every triangle (the leg of a right isosceles one)."""
    X = tri.p.T[tri.t.T]
    u, v = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    return np.sqrt(np.abs(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]))


def refined_triangles(tri: skfem.MeshTri, marked: np.ndarray) -> skfem.MeshTri:
    """scikit-fem's red-green-blue refinement of the ``marked`` triangles (conforming; the old
    vertices keep their numbers, the new ones are edge midpoints appended after them)."""
    with _quiet_skfem():
        new = tri.refined(np.asarray(marked, dtype=np.int32))
    return skfem.MeshTri(np.ascontiguousarray(new.p), np.ascontiguousarray(new.t),
                         validate=False)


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


__all__ = ["LayeredMesh", "bisect", "distance_to_segments", "front_segments", "locate_in",
           "mesh_min_dihedral", "min_dihedral", "positively_oriented", "refined_triangles",
           "tet_front_distance", "tet_mesh", "tet_min_dihedral", "tet_size", "triangle_size"]
