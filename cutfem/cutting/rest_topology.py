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

from ..geometry.exact import homogeneous_from_floats, plane_key, plane_through
from ..geometry.polyhedron import evaluate, signed_tet_volume, tetrahedron
from .broadphase import ElementIndex
from .nodes import NodeCollapse

#: Local vertices of face ``i`` of a tetrahedron (the face opposite vertex ``i``).
FACE_VERTICES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


class RestTopology:
    """Connectivity and exact data of the original mesh, shared by all its cut versions.

    Attributes
    ----------
    mesh : skfem.MeshTet
        The original mesh.
    X, T : ndarray (n, 3), (m, 4)
        Its nodes and tetrahedra.
    XT, lo, hi : ndarray (m, 4, 3), (m, 3), (m, 3)
        Vertices and bounding boxes of every tetrahedron.
    volume : ndarray (m,)
        Float volume of every tetrahedron.
    tet_face, boundary_face : ndarray (m, 4)
        Face index of each local face, and whether it lies on the mesh boundary.
    pair_t1, pair_i1, pair_t2, pair_i2 : ndarray (f,)
        Interior faces: the two tetrahedra and the local face index in each.
    local1, local2 : ndarray (f, 3)
        Local indices of the shared vertices, in matching order, in each tetrahedron.
    tet_pair, neighbor : ndarray (m, 4)
        Interior face of each local face and the tetrahedron across it (-1 on the boundary).
    glue_cache : dict
        Interior face -> (state a, state b, glued cell pairs), reused while both states stay.
    """

    def __init__(self, mesh: skfem.MeshTet):
        self.mesh = mesh
        self.X = np.ascontiguousarray(mesh.p.T)
        self.T = np.ascontiguousarray(mesh.t.T)
        m = len(self.T)
        faces = np.sort(self.T[:, FACE_VERTICES], axis=2)
        flat = faces.reshape(-1, 3)
        _, inv, counts = np.unique(flat, axis=0, return_inverse=True, return_counts=True)
        inv = inv.reshape(-1)
        order = np.argsort(inv, kind="stable")
        self.tet_face = inv.reshape(m, 4)
        self.boundary_face = counts[inv].reshape(m, 4) == 1
        interior = order[counts[inv[order]] == 2].reshape(-1, 2)
        # faces ordered by their first tetrahedron: glued copy pairs then come nearly sorted
        interior = interior[np.argsort(interior[:, 0] // 4, kind="stable")]
        self.pair_t1, self.pair_i1 = interior[:, 0] // 4, interior[:, 0] % 4
        self.pair_t2, self.pair_i2 = interior[:, 1] // 4, interior[:, 1] % 4
        self.local1 = FACE_VERTICES[self.pair_i1]
        v = self.T[self.pair_t1[:, None], self.local1]
        self.local2 = np.argmax(self.T[self.pair_t2][:, None, :] == v[:, :, None], axis=2)
        self.tet_pair = -np.ones((m, 4), dtype=np.int64)     # interior face of (t, i), or -1
        self.tet_pair[self.pair_t1, self.pair_i1] = np.arange(len(self.pair_t1))
        self.tet_pair[self.pair_t2, self.pair_i2] = np.arange(len(self.pair_t2))
        self.neighbor = -np.ones((m, 4), dtype=np.int64)
        self.neighbor[self.pair_t1, self.pair_i1] = self.pair_t2
        self.neighbor[self.pair_t2, self.pair_i2] = self.pair_t1
        a, b, c, d = (self.X[self.T[:, i]] for i in range(4))
        self.volume = np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) / 6.0
        self._hv: dict[int, tuple] = {}
        self.glue_cache: dict[int, tuple] = {}
        self._index = None
        self._nodes = None
        self._piece: dict[int, tuple] = {}
        self._face_keys: dict[int, tuple] = {}
        self.XT = self.X[self.T]
        self.lo = self.XT.min(axis=1)
        self.hi = self.XT.max(axis=1)

    #: Spatial dimension.
    dim = 3

    def simulation_mesh(self, node_parent: np.ndarray, element_nodes: np.ndarray) -> skfem.MeshTet:
        """The skfem mesh of a virtual-node layout: node ``n`` at the rest position of
        original node ``node_parent[n]``, element nodes ``element_nodes`` (4, m)."""
        return skfem.MeshTet(np.ascontiguousarray(self.X[node_parent].T), element_nodes,
                             validate=False)

    @property
    def n_tets(self) -> int:
        """Number of original tetrahedra."""
        return len(self.T)

    @property
    def nodes(self) -> NodeCollapse:
        """Slot grouping of the uncut mesh (built on first use)."""
        if self._nodes is None:
            self._nodes = NodeCollapse(self.T, len(self.X), self.pair_t1, self.pair_t2,
                                       self.local1, self.local2, self.tet_pair)
        return self._nodes

    @property
    def index(self) -> ElementIndex:
        """Spatial index of the rest tetrahedra (built on first use)."""
        if self._index is None:
            self._index = ElementIndex(self.XT)
        return self._index

    def hvert(self, v: int) -> tuple:
        """Exact homogeneous coordinates of original node ``v`` (cached)."""
        h = self._hv.get(v)
        if h is None:
            h = self._hv[v] = homogeneous_from_floats(self.X[v])
        return h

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

    def _face_plane(self, t: int, i: int, verts: list) -> tuple:
        """The plane key of face ``i`` of tetrahedron ``t`` (shared by the tetrahedra on both
        sides of the face, so computed once per face)."""
        f = int(self.tet_face[t, i])
        key = self._face_keys.get(f)
        if key is None:
            key = self._face_keys[f] = plane_key(plane_through(*[verts[j] for j in range(4)
                                                                  if j != i]))
        return key

    def face_key(self, t: int, i: int) -> tuple:
        """Orientation-free plane key of face ``i`` of tetrahedron ``t``."""
        return plane_key(self.tet_piece(t)[1][i])

    def exact_volume(self, t: int) -> Fraction:
        """Exact volume of tetrahedron ``t``."""
        verts = [self.hvert(v) for v in self.T[t]]
        return signed_tet_volume(*verts)
