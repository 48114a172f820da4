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
from .simplex_topology import SimplexTopology

#: Local vertices of face ``i`` of a tetrahedron (the face opposite vertex ``i``).
FACE_VERTICES = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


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
        a, b, c, d = (self.X[self.T[:, i]] for i in range(4))
        self.volume = np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) / 6.0
        self._piece: dict[int, tuple] = {}
        self._face_keys: dict[int, tuple] = {}
        self._face_ids: dict[int, int] = {}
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
        if self._sigma is None:
            xt = self.XT
            self._sigma = orient3d(xt[:, 0], xt[:, 1], xt[:, 2], xt[:, 3])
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
        return ids, sides, int(self._sigma[t])

    def face_key(self, t: int, i: int) -> tuple:
        """Orientation-free plane key of face ``i`` of tetrahedron ``t``."""
        return plane_key(self.tet_piece(t)[1][i])

    def exact_volume(self, t: int) -> Fraction:
        """Exact volume of tetrahedron ``t``."""
        verts = [self.hvert(v) for v in self.T[t]]
        return signed_tet_volume(*verts)
