"""The rest topology of an original triangle mesh, shared by every cut version of it.

The 2D twin of the tetrahedral rest topology, with the same attribute names so the cut
bookkeeping (copies, glue, node collapse) serves both: an element's local *face* ``i`` is here
the edge opposite vertex ``i``, and interior edges are ordered pairs of triangles with the
shared vertices' local indices.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import skfem

from ..geometry.exact import homogeneous_from_floats
from ..geometry.polygon import ConvexPolygon, line_key, line_through, triangle
from .broadphase import ElementIndex
from .nodes import NodeCollapse

#: Local vertices of edge ``i`` of a triangle (the edge opposite vertex ``i``).
EDGE_VERTICES = np.array([[1, 2], [0, 2], [0, 1]])
#: The same edges oriented counter-clockwise around a positively oriented triangle.
EDGE_CCW = np.array([[1, 2], [2, 0], [0, 1]])


class RestTopology2D:
    """Connectivity and exact data of an original triangle mesh.

    Attributes
    ----------
    mesh : skfem.MeshTri
        The original mesh (positively oriented triangles).
    X, T : ndarray (n, 2), (m, 3)
        Its nodes and triangles.
    XT, lo, hi : ndarray (m, 3, 2), (m, 2), (m, 2)
        Vertices and bounding boxes of every triangle.
    volume : ndarray (m,)
        Float area of every triangle (named as in 3D: the measure of an element).
    tet_face, boundary_face : ndarray (m, 3)
        Edge index of each local edge, and whether it lies on the mesh boundary.
    pair_t1, pair_i1, pair_t2, pair_i2 : ndarray (f,)
        Interior edges: the two triangles and the local edge index in each.
    local1, local2 : ndarray (f, 2)
        Local indices of the shared vertices, in matching order, in each triangle.
    tet_pair, neighbor : ndarray (m, 3)
        Interior edge of each local edge and the triangle across it (-1 on the boundary).
    glue_cache : dict
        Interior edge -> (state a, state b, glued cell pairs), reused while both states stay.
    """

    dim = 2

    def __init__(self, mesh: skfem.MeshTri):
        self.mesh = mesh
        self.X = np.ascontiguousarray(mesh.p.T)
        self.T = np.ascontiguousarray(mesh.t.T)
        m = len(self.T)
        edges = np.sort(self.T[:, EDGE_VERTICES], axis=2).reshape(-1, 2)
        # one int64 key per edge: a 1D unique is many times faster than np.unique(axis=0)
        keys = edges[:, 0] * np.int64(len(self.X)) + edges[:, 1]
        order = np.argsort(keys, kind="stable")
        first = np.r_[True, keys[order][1:] != keys[order][:-1]]
        inv = np.empty(len(keys), dtype=np.int64)
        inv[order] = np.cumsum(first) - 1
        counts = np.bincount(inv)
        self.tet_face = inv.reshape(m, 3)
        self.boundary_face = counts[inv].reshape(m, 3) == 1
        interior = order[counts[inv[order]] == 2].reshape(-1, 2)
        interior = interior[np.argsort(interior[:, 0] // 3, kind="stable")]
        self.pair_t1, self.pair_i1 = interior[:, 0] // 3, interior[:, 0] % 3
        self.pair_t2, self.pair_i2 = interior[:, 1] // 3, interior[:, 1] % 3
        self.local1 = EDGE_VERTICES[self.pair_i1]
        v = self.T[self.pair_t1[:, None], self.local1]
        self.local2 = np.argmax(self.T[self.pair_t2][:, None, :] == v[:, :, None], axis=2)
        self.tet_pair = -np.ones((m, 3), dtype=np.int64)
        self.tet_pair[self.pair_t1, self.pair_i1] = np.arange(len(self.pair_t1))
        self.tet_pair[self.pair_t2, self.pair_i2] = np.arange(len(self.pair_t2))
        self.neighbor = -np.ones((m, 3), dtype=np.int64)
        self.neighbor[self.pair_t1, self.pair_i1] = self.pair_t2
        self.neighbor[self.pair_t2, self.pair_i2] = self.pair_t1
        self.XT = self.X[self.T]
        a, b, c = self.XT[:, 0], self.XT[:, 1], self.XT[:, 2]
        self.volume = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                             - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
        self.lo = self.XT.min(axis=1)
        self.hi = self.XT.max(axis=1)
        self._hv: dict[int, tuple] = {}
        self._piece: dict[int, ConvexPolygon] = {}
        self._edge_keys: dict[int, tuple] = {}
        self.glue_cache: dict[int, tuple] = {}
        self._index = None
        self._nodes = None

    def simulation_mesh(self, node_parent: np.ndarray, element_nodes: np.ndarray) -> skfem.MeshTri:
        """The skfem mesh of a virtual-node layout (scikit-fem would sort each triangle's
        nodes by default, which flips half of them)."""
        return skfem.MeshTri(np.ascontiguousarray(self.X[node_parent].T), element_nodes,
                             sort_t=False, validate=False)

    @property
    def n_tets(self) -> int:
        """Number of original elements (triangles)."""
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
        """Spatial index of the rest triangles (built on first use)."""
        if self._index is None:
            self._index = ElementIndex(self.XT)
        return self._index

    def hvert(self, v: int) -> tuple:
        """Exact homogeneous coordinates ``(X, Y, W)`` of original node ``v`` (cached)."""
        h = self._hv.get(v)
        if h is None:
            h = self._hv[v] = homogeneous_from_floats(self.X[v])
        return h

    def tri_piece(self, t: int) -> ConvexPolygon:
        """The initial piece of triangle ``t`` (its vertices in local order)."""
        pc = self._piece.get(t)
        if pc is None:
            pc = self._piece[t] = triangle([self.hvert(int(v)) for v in self.T[t]])
        return pc

    def face_key(self, t: int, i: int) -> tuple:
        """Orientation-free line key of edge ``i`` (opposite vertex ``i``) of triangle ``t``."""
        e = int(self.tet_face[t, i])
        key = self._edge_keys.get(e)
        if key is None:
            a, b = (self.hvert(int(self.T[t, j])) for j in EDGE_VERTICES[i])
            key = self._edge_keys[e] = line_key(line_through(a, b))
        return key

    def edge_lines(self, t: int) -> list[tuple]:
        """The lines of triangle ``t``'s edges, line ``i`` opposite vertex ``i`` and positive
        inside (so its value at a point is proportional to barycentric coordinate ``i``)."""
        verts = [self.hvert(int(v)) for v in self.T[t]]
        return [line_through(verts[a], verts[b]) for a, b in EDGE_CCW]

    def exact_volume(self, t: int) -> Fraction:
        """Exact area of triangle ``t``."""
        return self.tri_piece(t).area()
