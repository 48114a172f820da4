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

from ..geometry.polygon import ConvexPolygon, line_key, line_through, triangle
from .simplex_topology import SimplexTopology

#: Local vertices of edge ``i`` of a triangle (the edge opposite vertex ``i``).
EDGE_VERTICES = np.array([[1, 2], [0, 2], [0, 1]])
#: The same edges oriented counter-clockwise around a positively oriented triangle.
EDGE_CCW = np.array([[1, 2], [2, 0], [0, 1]])


class RestTopology2D(SimplexTopology):
    """Connectivity and exact data of an original triangle mesh.

    The attributes of :class:`~cutfem.cutting.simplex_topology.SimplexTopology` (faces are
    edges, opposite each vertex; the mesh's triangles positively oriented), and

    Attributes
    ----------
    volume : ndarray (m,)
        Float area of every triangle (named as in 3D: the measure of an element).
    """

    dim = 2

    def __init__(self, mesh: skfem.MeshTri):
        super().__init__(mesh, EDGE_VERTICES)
        a, b, c = self.XT[:, 0], self.XT[:, 1], self.XT[:, 2]
        self.volume = 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                             - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))
        self._piece: dict[int, ConvexPolygon] = {}
        self._edge_keys: dict[int, tuple] = {}

    def simulation_mesh(self, node_parent: np.ndarray, element_nodes: np.ndarray) -> skfem.MeshTri:
        """The skfem mesh of a virtual-node layout (scikit-fem would sort each triangle's
        nodes by default, which flips half of them)."""
        return skfem.MeshTri(np.ascontiguousarray(self.X[node_parent].T), element_nodes,
                             sort_t=False, validate=False)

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

    def element_planes(self, t: int) -> tuple[list, list]:
        """(exact vertices, edge lines) of triangle ``t``, as :meth:`edge_lines`."""
        return [self.hvert(int(v)) for v in self.T[t]], self.edge_lines(t)

    def exact_volume(self, t: int) -> Fraction:
        """Exact area of triangle ``t``."""
        return self.tri_piece(t).area()
