"""The rest topology of the original mesh, shared by every cut version of it.

An :class:`~cutfem.cutting.embedded.EmbeddedMesh` and all the meshes cut from it share one
:class:`RestTopology`: the original tetrahedra, their faces and neighbours (interior faces as
ordered pairs of tetrahedra with the shared vertices' local indices), bounding boxes, a spatial
index, and the exact data of each tetrahedron (homogeneous vertices, the initial convex piece and
its inside-positive face planes), computed on first use and cached.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import skfem

from ..geometry.exact import orient3d, plane_key, plane_through
from ..geometry.plane_table import PlaneTable
from ..geometry.polyhedron import evaluate, signed_tet_volume, tetrahedron
from .gc_pause import collector_paused
from .simplex_topology import SimplexTopology

#: Local vertices of face ``i`` of a tetrahedron (the face opposite vertex ``i``).
FACE_VERTICES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


def _on(plane: tuple, h: tuple) -> bool:
    """Does the homogeneous point lie on the integer plane (exactly)?"""
    return plane[0] * h[0] + plane[1] * h[1] + plane[2] * h[2] + plane[3] * h[3] == 0


def _value_sign(plane: tuple, h: tuple) -> int:
    """Sign of the plane's integer form at a homogeneous point."""
    v = plane[0] * h[0] + plane[1] * h[1] + plane[2] * h[2] + plane[3] * h[3]
    return (v > 0) - (v < 0)


def _shared_axis(X: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Per triangle ``nodes`` (k, 3): the axis whose coordinate its three nodes share exactly
    (equal floats), or -1 (a triangle that is not flat shares at most one)."""
    a, b, c = X[nodes[:, 0]], X[nodes[:, 1]], X[nodes[:, 2]]
    same = (a == b) & (b == c)
    return np.where(same.any(axis=1), np.argmax(same, axis=1), -1)


def _coplanar_groups(X: np.ndarray, nodes: np.ndarray) -> list[int]:
    """A group number per triangle ``nodes`` (k, 3): triangles that look coplanar in floats
    (unit normal up to sign and offset, rounded to 2^-24) share one. Only a hint: nothing is
    decided by it, each member is checked exactly against its group's plane."""
    a, b, c = X[nodes[:, 0]], X[nodes[:, 1]], X[nodes[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]
    big = np.argmax(np.abs(n), axis=1)
    n *= np.where(n[np.arange(len(n)), big] < 0, -1.0, 1.0)[:, None]
    rows = np.round(np.column_stack([n, np.einsum("ij,ij->i", n, a)]) * 2.0 ** 24)
    # equal rows numbered alike (which number is immaterial): a lexicographic sort of the
    # four columns, faster than np.unique(axis=0)
    order = np.lexsort(rows.T[::-1])
    srt = rows[order]
    labels = np.empty(len(rows), dtype=np.int64)
    labels[order] = np.cumsum(np.r_[True, np.any(srt[1:] != srt[:-1], axis=1)]) - 1
    return labels.tolist()


def tet_volumes(XT: np.ndarray) -> np.ndarray:
    """Float volumes of tetrahedra ``XT`` (m, 4, 3): ``np.einsum("ij,ij->i", np.cross(b - a,
    c - a), d - a) / 6``, the same floats, with the cross product's components written out
    as ``np.cross`` forms them (without its conversions of the inputs)."""
    a = XT[:, 0]
    u, v = XT[:, 1] - a, XT[:, 2] - a
    n = np.empty_like(u)
    n[:, 0] = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    n[:, 1] = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    n[:, 2] = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    return np.einsum("ij,ij->i", n, XT[:, 3] - a) / 6.0


class RestTopology(SimplexTopology):
    """Connectivity and exact data of the original mesh, shared by all its cut versions.

    The attributes of :class:`~cutfem.cutting.simplex_topology.SimplexTopology` (faces are
    triangles, opposite each vertex), and

    Attributes
    ----------
    volume : ndarray (m,)
        Float volume of every tetrahedron.
    planes : PlaneTable
        The exact planes the cuts of this mesh meet (faces, cutting polygons' planes), by id.
    """

    def __init__(self, mesh: skfem.MeshTet):
        super().__init__(mesh, FACE_VERTICES)
        self.volume = tet_volumes(self.XT)
        self._piece: dict[int, tuple] = {}
        self._face_keys: dict[int, tuple] = {}
        self._face_ids: dict[int, int] = {}
        # per face: its plane's id in the table (-1: not yet made) and the orientation of its
        # key against plane_through of its nodes in ascending order (see face_ids_many)
        n_faces = int(self.tet_face.max()) + 1 if len(self.T) else 0
        self._face_gid = np.full(n_faces, -1, dtype=np.int64)
        self._face_orient = np.zeros(n_faces, dtype=np.int8)
        self._sigma = None
        self.planes = PlaneTable()

    #: Spatial dimension.
    dim = 3

    def simulation_mesh(self, node_parent: np.ndarray, element_nodes: np.ndarray) -> skfem.MeshTet:
        """The skfem mesh of a virtual-node layout: node ``n`` at the rest position of
        original node ``node_parent[n]``, element nodes ``element_nodes`` (4, m)."""
        return skfem.MeshTet(np.ascontiguousarray(self.X[node_parent].T), element_nodes,
                             validate=False)

    def tet_piece(self, t: int):
        """(initial piece, face planes oriented inside-positive) of tetrahedron t."""
        got = self._piece.get(t)
        if got is None:
            verts = [self.hvert(v) for v in self.T[t].tolist()]
            planes = []
            for i in range(4):
                p = self._face_plane(t, i, verts)
                if evaluate(p, verts[i]) < 0:
                    p = tuple(-x for x in p)
                planes.append(p)
            # the vertices are floats: their homogeneous forms round back to them exactly
            fverts = tuple(map(tuple, self.X[self.T[t]].tolist()))
            got = self._piece[t] = (tetrahedron(verts, planes, fverts), planes)
        return got

    def element_planes(self, t: int) -> tuple[list, list]:
        """(exact vertices, face planes) of tetrahedron ``t``: plane ``i`` opposite vertex
        ``i`` and positive inside (its value is proportional to barycentric coordinate ``i``)."""
        piece, planes = self.tet_piece(t)
        return piece.verts, planes

    def _face_plane(self, t: int, i: int, verts: list) -> tuple:
        """The plane key of face ``i`` of tetrahedron ``t`` (shared by the tetrahedra on both
        sides of the face, so computed once per face)."""
        f = int(self.tet_face[t, i])
        key = self._face_keys.get(f)
        if key is None:
            key = self._face_keys[f] = plane_key(plane_through(*[verts[j] for j in range(4)
                                                                  if j != i]))
        return key

    def face_ids(self, t: int) -> tuple[list[int], list[int], int]:
        """The uncut tetrahedron ``t`` for the compiled kernel: the plane-table ids of its face
        planes (face ``i`` opposite vertex ``i``), the side of each that holds the
        tetrahedron, and the sign of its orientation ``det[x1 - x0, x2 - x0, x3 - x0]``."""
        sigma = int(self._orientations(np.array([t]))[0])
        verts = [self.hvert(v) for v in self.T[t].tolist()]
        ids, sides = [], []
        for i in range(4):
            f = int(self.tet_face[t, i])
            key = self._face_plane(t, i, verts)
            gid = self._face_ids.get(f)
            if gid is None:
                gid = self._face_ids[f] = self.planes.id(key)
            ids.append(gid)
            sides.append(1 if evaluate(key, verts[i]) > 0 else -1)
        return ids, sides, sigma

    def _orientations(self, tets: np.ndarray) -> np.ndarray:
        """The exact sign of the orientation ``det[x1 - x0, x2 - x0, x3 - x0]`` of tetrahedra
        ``tets`` (each computed once, when first asked)."""
        if self._sigma is None:
            self._sigma = np.full(len(self.T), 2, dtype=np.int8)       # 2: not yet known
        tets = np.asarray(tets, dtype=np.int64)
        new = tets[self._sigma[tets] == 2]
        if len(new):
            xt = self.XT[new]
            self._sigma[new] = orient3d(xt[:, 0], xt[:, 1], xt[:, 2], xt[:, 3])
        return self._sigma[tets].astype(np.int64)

    def _make_face_planes(self, faces: np.ndarray, nodes: np.ndarray,
                          opposite: np.ndarray) -> None:
        """Plane ids and key orientations of faces (each once, with its nodes ascending, and
        the node of a tetrahedron of it opposite the face).

        The exact plane of a face is made once per group of faces that look coplanar in
        floats, from the first; every other face of the group is checked to have its three
        nodes on that plane exactly (then it is the face's plane: a face of a tetrahedron
        that is not flat has three points off a line) and gets its own plane made only if
        not. The orientation of the key against ``P = plane_through`` of the ascending nodes
        is the sign of ``P . d`` (that of ``orient3d(a, b, c, d)``) times that of
        ``key . d``, ``d`` the opposite node: both exact.
        """
        if len(faces) == 0:
            return
        with collector_paused():        # many plane keys and dict entries, no cycles
            self._make_face_planes_of(faces, nodes, opposite)

    def _make_face_planes_of(self, faces: np.ndarray, nodes: np.ndarray,
                             opposite: np.ndarray) -> None:
        gid = np.empty(len(faces), dtype=np.int64)
        key_sign = np.empty(len(faces), dtype=np.int64)
        axis = _shared_axis(self.X, nodes)
        for a in range(3):
            on = np.flatnonzero(axis == a)
            if len(on):
                gid[on], key_sign[on] = self._axis_face_planes(faces[on], nodes[on],
                                                               opposite[on], a)
        rest = np.flatnonzero(axis < 0)
        if len(rest):
            gid[rest], key_sign[rest] = self._grouped_face_planes(faces[rest], nodes[rest],
                                                                  opposite[rest])
        xa, xb, xc, xd = (self.X[v] for v in (nodes[:, 0], nodes[:, 1], nodes[:, 2], opposite))
        self._face_gid[faces] = gid
        self._face_orient[faces] = key_sign * orient3d(xa, xb, xc, xd)

    def _axis_face_planes(self, faces: np.ndarray, nodes: np.ndarray, opposite: np.ndarray,
                          a: int) -> tuple[np.ndarray, np.ndarray]:
        """Plane ids and ``key . d`` signs of faces whose three nodes have one coordinate
        ``a`` exactly (floats equal): each lies on the plane ``x_a = c`` (it is the face's
        plane, a face of a tetrahedron that is not flat has three points off a line), made
        exactly once per value ``c``. Its key is ``(.., 2^j, .., -n)`` with ``c = n / 2^j``,
        positive along axis ``a`` (plane_key), so at the opposite node ``d`` the key's sign is
        that of ``d_a - c``: a comparison of floats, exact."""
        c = self.X[nodes[:, 0], a]
        values, first, inverse = np.unique(c, return_index=True, return_inverse=True)
        ids = []
        for f, (i, j, k) in zip(faces[first].tolist(), nodes[first].tolist(), strict=True):
            key = self._face_keys.get(f) or plane_key(plane_through(
                self.hvert(i), self.hvert(j), self.hvert(k)))
            ids.append((key, self.planes.id(key)))
        inverse = inverse.reshape(-1)
        keys = [ids[g][0] for g in inverse.tolist()]
        gid = np.array([g for _, g in ids], dtype=np.int64)[inverse]
        flist = faces.tolist()
        self._face_keys.update(zip(flist, keys, strict=True))
        self._face_ids.update(zip(flist, gid.tolist(), strict=True))
        d = self.X[opposite, a]
        return gid, (d > c).astype(np.int64) - (d < c)

    def _grouped_face_planes(self, faces: np.ndarray, nodes: np.ndarray,
                             opposite: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Plane ids and ``key . d`` signs of faces, one exact plane per group of faces that
        look coplanar in floats, every other member checked on it exactly."""
        used, local = np.unique(np.column_stack([nodes, opposite]), return_inverse=True)
        hv = [self.hvert(v) for v in used.tolist()]
        gid, key_sign = [], []
        made: dict[int, tuple] = {}
        keys, ids = self._face_keys, self._face_ids
        for g, f, (a, b, c, d) in zip(_coplanar_groups(self.X, nodes), faces.tolist(),
                                      local.reshape(-1, 4).tolist(), strict=True):
            ha, hb, hc = hv[a], hv[b], hv[c]
            got = made.get(g)
            if got is None or not (_on(got[0], ha) and _on(got[0], hb) and _on(got[0], hc)):
                key = keys.get(f) or plane_key(plane_through(ha, hb, hc))
                got = (key, self.planes.id(key))
                made.setdefault(g, got)
            keys[f] = got[0]
            ids[f] = got[1]
            gid.append(got[1])
            key_sign.append(_value_sign(got[0], hv[d]))
        return np.array(gid, dtype=np.int64), np.array(key_sign, dtype=np.int64)

    def _gids(self, t: np.ndarray, i: np.ndarray) -> np.ndarray:
        """Plane ids of faces ``i`` of tetrahedra ``t`` (made where new)."""
        f = self.tet_face[t, i]
        new = self._face_gid[f] < 0
        if new.any():
            fs, first = np.unique(f[new], return_index=True)
            tn, jn = t[new][first], i[new][first]
            self._make_face_planes(fs, np.sort(self.T[tn[:, None], FACE_VERTICES[jn]], axis=1),
                                   self.T[tn, jn])
        return self._face_gid[f]

    def face_planes(self, faces, both=None) -> tuple[np.ndarray, np.ndarray]:
        """Plane ids of interior faces (n,) and, per face where ``both`` (a mask; default
        none), the ids of the pairs of planes with the same trace on it (n, 3, 2; -1
        elsewhere): for each of its edges, the faces of its two tetrahedra through that edge
        (both meet the face's plane in the edge's line)."""
        faces = np.asarray(faces, dtype=np.int64).reshape(-1)
        a, b = self.pair_t1[faces], self.pair_t2[faces]
        gid = self._gids(a, self.pair_i1[faces])
        traces = -np.ones((len(faces), 3, 2), dtype=np.int64)
        if both is not None:
            both = np.asarray(both, dtype=bool)
            ab, bb = a[both], b[both]
            ta = self._gids(np.repeat(ab, 3), self.local1[faces[both]].reshape(-1))
            tb = self._gids(np.repeat(bb, 3), self.local2[faces[both]].reshape(-1))
            traces[both] = np.stack([ta, tb], axis=1).reshape(-1, 3, 2)
        return gid, traces

    def face_ids_many(self, tets) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`face_ids` of many uncut tetrahedra at once: ids (n, 4), sides (n, 4) and
        orientations (n,).

        Only the planes of faces met for the first time are made (exact integers, once per
        face); the sides come without exact evaluation. With ``P = plane_through(a, b, c)``
        of the face's nodes in ascending order, ``P . d`` and ``orient3d(a, b, c, d)`` are the
        same alternating function of the four points up to a positive factor (the W of the
        homogeneous points are positive), so the side of face ``i`` that holds vertex ``i``
        is ``orientation of the key against P * parity of the permutation (a, b, c, vertex i)
        of the tetrahedron's vertices * orientation of the tetrahedron``, all exact.
        """
        tets = np.asarray(tets, dtype=np.int64).reshape(-1)
        sigma = self._orientations(tets)
        faces = self.tet_face[tets]
        local = np.broadcast_to(FACE_VERTICES, (len(tets), 4, 3))
        order = np.argsort(self.T[tets][:, FACE_VERTICES], axis=2, kind="stable")
        local = np.take_along_axis(local, order, axis=2)       # face nodes, ascending
        new = self._face_gid[faces] < 0
        if new.any():
            fs, first = np.unique(faces[new], return_index=True)
            rows = np.nonzero(new)
            t_new, i_new = tets[rows[0][first]], rows[1][first]
            nodes = self.T[t_new[:, None], local[rows[0][first], i_new]]
            self._make_face_planes(fs, nodes, self.T[t_new, i_new])
        seq = np.concatenate([local, np.broadcast_to(np.arange(4)[None, :, None],
                                                     (len(tets), 4, 1))], axis=2)
        inversions = sum((seq[:, :, x] > seq[:, :, y]).astype(np.int64)
                         for x in range(4) for y in range(x + 1, 4))
        parity = 1 - 2 * (inversions % 2)
        sides = self._face_orient[faces].astype(np.int64) * parity * sigma[:, None]
        # a flat tetrahedron (orientation 0) has every vertex on the opposite face's plane:
        # face_ids reads that side as -1
        sides[sides == 0] = -1
        return self._face_gid[faces], sides, sigma

    def face_key(self, t: int, i: int) -> tuple:
        """Orientation-free plane key of face ``i`` of tetrahedron ``t``."""
        key = self._face_keys.get(int(self.tet_face[t, i]))
        if key is None:
            key = self._face_plane(t, i, [self.hvert(v) for v in self.T[t].tolist()])
        return key

    def exact_volume(self, t: int) -> Fraction:
        """Exact volume of tetrahedron ``t``."""
        verts = [self.hvert(v) for v in self.T[t]]
        return signed_tet_volume(*verts)
