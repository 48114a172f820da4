"""EmbeddedMesh: the virtual-node simulation mesh that results from cutting.

The original tetrahedra keep an exact partition into convex pieces (:mod:`cutfem.cutting.cells`);
each connected material cell of a tetrahedron becomes one copy of it (an element of the
simulation mesh); copies of neighbouring tetrahedra that share an uncovered material polygon on
their common face are glued, and the nodes of glued copies are collapsed. All geometry is held in
exact rest-space coordinates: a cut made against deformed positions is mapped into each copy's
rest space through that copy's own affine map, exactly (the paper keeps the same copy in
barycentric coordinates; the two are related by the rest tetrahedron's exact affine map).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import skfem

from .cutting.broadphase import candidates
from .cutting.cells import TetCells, initial_cells
from .cutting.copies import splice
from .cutting.coplanar import merge_coplanar
from .cutting.glue import contiguous_cells, copy_pieces, uncovered_cells
from .cutting.nodes import NodeCollapse
from .cutting.parallel import refine_many
from .cutting.soup import as_triangle_soup, check_closed, edge_partners
from .cutting.triangle import make_cut_polygon, make_cut_triangle
from .errors import CutError, SurfaceError
from .geometry.exact import (
    float_to_fraction,
    homogeneous_from_floats,
    homogeneous_from_fractions,
    plane_key,
    plane_through,
)
from .geometry.polyhedron import evaluate, signed_tet_volume, tetrahedron
from .mesh import as_tet_mesh


@dataclass
class MaterialSurface:
    """The triangulated material surface with its embedding in the simulation mesh.

    Attributes
    ----------
    points : ndarray (n, 3)
        Rest positions of the surface vertices.
    triangles : ndarray (m, 3)
        Vertex indices, counter-clockwise seen from outside the material.
    triangle_element : ndarray (m,)
        Copy (element of the simulation mesh) that holds each triangle.
    triangle_bary : ndarray (m, 3, 4)
        Barycentric coordinates of the triangle's vertices in ``triangle_element``.
    triangle_piece : ndarray (m,)
        Piece label of each triangle.
    vertex_element, vertex_bary : ndarray (n,), (n, 4)
        One embedding of every vertex: ``x = sum_i bary[i] * x[mesh.t[i, element]]``.
    element_nodes : ndarray (n_elements, 4)
        Nodes of every element (``mesh.t.T``).
    exact_points : list of (X, Y, Z, W)
        Exact homogeneous rest positions of the vertices.
    """

    points: np.ndarray
    triangles: np.ndarray
    triangle_element: np.ndarray
    triangle_bary: np.ndarray
    triangle_piece: np.ndarray
    vertex_element: np.ndarray
    vertex_bary: np.ndarray
    element_nodes: np.ndarray
    exact_points: list | None = None

    def positions(self, x: np.ndarray) -> np.ndarray:
        """Vertex positions for simulation-node positions ``x`` of shape (n_nodes, 3)."""
        x = np.asarray(x, dtype=float)
        nodes = self.element_nodes[self.vertex_element]
        return np.einsum("nk,nkd->nd", self.vertex_bary, x[nodes])

    def area(self) -> float:
        """Total rest area."""
        a = self.points[self.triangles]
        return float(np.linalg.norm(np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]), axis=1).sum()
                     / 2)


_TINY = float(np.nextafter(0.0, 1.0))


class _Base:
    """Connectivity and exact data of the original mesh, shared by all its cut versions."""

    def __init__(self, mesh: skfem.MeshTet):
        self.mesh = mesh
        self.X = np.ascontiguousarray(mesh.p.T)
        self.T = np.ascontiguousarray(mesh.t.T)
        m = len(self.T)
        faces = np.sort(self.T[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]], axis=2)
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
        shared = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
        self.local1 = shared[self.pair_i1]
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

    @property
    def nodes(self) -> NodeCollapse:
        """Slot grouping of the uncut mesh (built on first use)."""
        if self._nodes is None:
            self._nodes = NodeCollapse(self.T, len(self.X), self.pair_t1, self.pair_t2,
                                       self.local1, self.local2, self.tet_pair)
        return self._nodes

    @property
    def index(self):
        """Spatial index of the rest tetrahedra (built on first use)."""
        if self._index is None:
            from .cutting.broadphase import ElementIndex

            self._index = ElementIndex(self.XT)
        return self._index

    def hvert(self, v: int) -> tuple:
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
        return plane_key(self.tet_piece(t)[1][i])

    def exact_volume(self, t: int) -> Fraction:
        verts = [self.hvert(v) for v in self.T[t]]
        return signed_tet_volume(*verts)


class EmbeddedMesh:
    """A tetrahedral mesh with cuts embedded in it (virtual-node mesh).

    Parameters
    ----------
    mesh : skfem.MeshTet | meshio.Mesh | (points, tets)
        The original mesh at rest; validated by :func:`cutfem.check_tet_mesh`.

    Attributes
    ----------
    mesh : skfem.MeshTet
        Simulation mesh at rest; nodes are duplicated across cuts.
    element_parent : ndarray (n_elements,)
        Original tetrahedron of each copy.
    node_parent : ndarray (n_nodes,)
        Original node of each simulation node.
    material_volume : ndarray (n_elements,)
        Rest volume of material in each copy (the exact value, correctly rounded; a positive
        volume below the float range becomes the smallest positive float, never zero).
    pieces : ndarray (n_elements,)
        Label of the connected piece of each copy; ``n_pieces`` pieces in all (computed on
        first use).
    copy_origin, node_origin : ndarray
        Copy and node of the mesh this one was cut from, for every copy and node (identity for
        an uncut mesh); see :meth:`transfer`.
    """

    def __init__(self, mesh):
        self._set_uncut(_Base(as_tet_mesh(mesh)))

    # ------------------------------------------------------------------ construction
    @classmethod
    def _from_states(cls, base: _Base, states: dict) -> EmbeddedMesh:
        """The mesh of ``base`` with cut ``states``, derived from the uncut mesh (origins are
        relative to the uncut mesh)."""
        uncut = cls.__new__(cls)
        uncut._set_uncut(base)
        return uncut._derived(states)

    def _set_uncut(self, base: _Base) -> None:
        m = len(base.T)
        self._base = base
        self._states = {}
        self._counts = np.ones(m, dtype=np.int64)
        self._offset = np.arange(m + 1, dtype=np.int64)
        self._cell_local = {}
        empty = np.zeros(0, dtype=np.int64)
        self._glue = (empty, empty, empty)
        self.element_parent = np.arange(m, dtype=np.int64)
        self.copy_cell = np.zeros(m, dtype=np.int64)
        element_nodes, self._node_count = base.nodes.uncut()
        self._set_nodes(element_nodes, np.repeat(np.arange(len(base.X)), self._node_count))
        self.parent_volume = base.volume
        self.material_volume = base.volume.copy()
        self.copy_origin = np.arange(m, dtype=np.int64)
        self.node_origin = np.arange(self.n_nodes, dtype=np.int64)
        self._pieces = None
        self._surface = None

    def _set_nodes(self, element_nodes: np.ndarray, node_parent: np.ndarray) -> None:
        self.node_parent = node_parent
        self.copy_nodes = element_nodes.T
        self.mesh = skfem.MeshTet(np.ascontiguousarray(self._base.X[node_parent].T),
                                  element_nodes, validate=False)

    def _derived(self, changed: dict) -> EmbeddedMesh:
        """This mesh with the states of some tetrahedra replaced.

        Only the changed tetrahedra, the faces around them and the nodes at their corners are
        worked on; every per-copy array is spliced from this mesh's (see
        :mod:`cutfem.cutting.copies`), so the cost is the changed region plus a copy of the
        arrays. ``copy_origin`` and ``node_origin`` of the result point into this mesh.
        """
        changed = {t: st for t, st in changed.items() if self._states.get(t) is not st}
        out = EmbeddedMesh.__new__(EmbeddedMesh)
        base = out._base = self._base
        out._states = {**self._states, **changed}
        tets = np.array(sorted(changed), dtype=np.int64)
        states = [changed[t] for t in tets.tolist()]
        mats = [st.material_cells() for st in states]
        out._counts = self._counts.copy()
        out._counts[tets] = [len(mc) for mc in mats]
        out._offset = np.r_[0, np.cumsum(out._counts)]
        out._cell_local = {**self._cell_local, **{
            t: {c: k for k, c in enumerate(mc)} for t, mc in zip(tets.tolist(), mats,
                                                                 strict=True)}}
        old = self._offset
        out.element_parent = splice(self.element_parent, old, tets,
                                    [np.full(len(mc), t) for t, mc in zip(tets, mats,
                                                                          strict=True)])
        out.copy_cell = splice(self.copy_cell, old, tets, mats)
        # a positive exact volume never rounds to zero (it would vanish from the mass)
        out.material_volume = splice(self.material_volume, old, tets, [
            [max(float(st.cell_volumes[c]), _TINY) for c in mc]
            for st, mc in zip(states, mats, strict=True)])
        out.parent_volume = base.volume
        out.copy_origin = splice(np.arange(self.n_elements), old, tets, [
            [self._copy_of(t, st.cell_origin[c]) for c in mc]
            for t, st, mc in zip(tets.tolist(), states, mats, strict=True)])
        out._glue = self._glue_update(out, tets)
        is_cut = out._cut_mask()
        nodes, out._node_count, shift, region = base.nodes.update(
            tets, is_cut, out._counts, out._offset, out._cut_pairs(),
            (self.copy_nodes.T, self.node_parent, self._node_count, old))
        out._set_nodes(nodes, np.repeat(np.arange(len(base.X)), out._node_count))
        node_origin = np.arange(out.n_nodes) - shift[out.node_parent]
        node_origin[nodes[:, region]] = self.copy_nodes[out.copy_origin[region]].T
        out.node_origin = node_origin
        out._pieces = None
        out._surface = None
        return out

    def _glue_update(self, out: EmbeddedMesh, tets: np.ndarray) -> tuple:
        """Glued copy pairs of ``out`` across faces with a cut tetrahedron on either side, as
        ``(face, local copy on side 1, local copy on side 2)``: those of this mesh, with the
        faces of the changed tetrahedra ``tets`` worked out anew."""
        base = self._base
        faces = base.tet_pair[tets].ravel()
        faces = np.unique(faces[faces >= 0])
        face, ka, kb = self._glue
        keep = ~np.isin(face, faces)
        nf, na, nb = [], [], []
        cache = base.glue_cache
        for f in faces.tolist():
            a, b = int(base.pair_t1[f]), int(base.pair_t2[f])
            sa, sb = out._states.get(a), out._states.get(b)
            hit = cache.get(f)
            if hit is not None and hit[0] is sa and hit[1] is sb:
                pairs = hit[2]
            else:
                pairs = out._face_pairs(f, a, b)
                cache[f] = (sa, sb, pairs)     # states are immutable: reuse while unchanged
            for ca, cb in pairs:
                nf.append(f)
                na.append(out._local_copy(a, ca))
                nb.append(out._local_copy(b, cb))
        return (np.concatenate([face[keep], np.array(nf, dtype=np.int64)]),
                np.concatenate([ka[keep], np.array(na, dtype=np.int64)]),
                np.concatenate([kb[keep], np.array(nb, dtype=np.int64)]))

    def _glue_pairs(self):
        """Faces between uncut tetrahedra (a mask) and the glued copy pairs across the others.

        The pairs come as ``(pa, pb, la, lb)``: the two copies and the local indices of the
        shared vertices in each.
        """
        base = self._base
        is_cut = self._cut_mask()
        return ~is_cut[base.pair_t1] & ~is_cut[base.pair_t2], self._cut_pairs()

    def _cut_mask(self) -> np.ndarray:
        """Which original tetrahedra hold cuts (have a state)."""
        is_cut = np.zeros(len(self._base.T), dtype=bool)
        is_cut[list(self._states)] = True
        return is_cut

    def _cut_pairs(self):
        """The glued copy pairs across faces with a cut tetrahedron on either side."""
        base = self._base
        face, ka, kb = self._glue
        return (self._offset[base.pair_t1[face]] + ka, self._offset[base.pair_t2[face]] + kb,
                base.local1[face], base.local2[face])

    def _face_pairs(self, f: int, a: int, b: int) -> set:
        """Cell pairs glued across interior face ``f`` between tetrahedra ``a`` and ``b``."""
        base = self._base
        sa, sb = self._states.get(a), self._states.get(b)
        if any(st is not None and not any(st.cell_material) for st in (sa, sb)):
            return set()                    # one side holds no material (carved away)
        if sa is not None and sb is not None:
            return contiguous_cells(sa, sb, base.face_key(a, int(base.pair_i1[f])))
        if sa is not None:
            return {(c, 0) for c in uncovered_cells(sa, base.face_key(a, int(base.pair_i1[f])))}
        return {(0, c) for c in uncovered_cells(sb, base.face_key(b, int(base.pair_i2[f])))}

    def state(self, t: int) -> TetCells:
        """The cells of tetrahedron ``t`` (an uncut tetrahedron has one)."""
        st = self._states.get(t)
        return st if st is not None else initial_cells(self._base.tet_piece(t)[0])

    def _local_copy(self, t: int, cell: int) -> int:
        """Index of the copy of ``cell`` among the copies of tetrahedron ``t``."""
        local = self._cell_local.get(t)
        return 0 if local is None else local[cell]

    def _copy_of(self, t: int, cell: int) -> int:
        return int(self._offset[t]) + self._local_copy(t, cell)

    # ------------------------------------------------------------------ properties
    @property
    def base_mesh(self) -> skfem.MeshTet:
        """The original, uncut mesh."""
        return self._base.mesh

    @property
    def pieces(self) -> np.ndarray:
        """Label of the connected piece of each copy (computed on first use: it is a pass
        over the whole mesh, which a cut step does not need)."""
        if self._pieces is None:
            base = self._base
            plain, (cpa, cpb, _, _) = self._glue_pairs()
            pa = np.concatenate([self._offset[base.pair_t1[plain]], cpa])
            pb = np.concatenate([self._offset[base.pair_t2[plain]], cpb])
            self._pieces = copy_pieces(self.n_elements, pa, pb)
        return self._pieces[1]

    @property
    def n_pieces(self) -> int:
        """Number of connected pieces."""
        _ = self.pieces
        return int(self._pieces[0])

    @property
    def n_elements(self) -> int:
        return len(self.element_parent)

    @property
    def n_nodes(self) -> int:
        return len(self.node_parent)

    @property
    def material_fraction(self) -> np.ndarray:
        """Material volume of each copy over the volume of its tetrahedron."""
        return self.material_volume / self.parent_volume[self.element_parent]

    def material_volume_exact(self, copy: int) -> Fraction:
        """Exact rest volume of material in one copy."""
        t = int(self.element_parent[copy])
        st = self._states.get(t)
        if st is None:
            return self._base.exact_volume(t)
        return st.cell_volumes[int(self.copy_cell[copy])]

    def cut_tetrahedra(self) -> list[int]:
        """Original tetrahedra that hold cuts: split by a cut, or with a cut on a face.

        A tetrahedron that a carve only removed (wholly outside the carve surface) holds no
        cut, so a carve and a plain cut with the same surface count the same tetrahedra.
        """
        return sorted(t for t, st in self._states.items()
                      if len(st.pieces) > 1 or any(f.covered for pc in st.pieces
                                                   for f in pc.facets.values()))

    # ------------------------------------------------------------------ cutting
    def cut(self, surface, positions: np.ndarray | None = None) -> EmbeddedMesh:
        """Cut with a triangle soup and return the new mesh (this one stays valid).

        Parameters
        ----------
        surface : (points, triangles) | meshio.Mesh | pyvista.PolyData
            Cutting triangles in world space: open or closed, self-intersecting, partly or
            wholly outside the mesh.
        positions : ndarray (n_nodes, 3), optional
            Current positions of the simulation nodes; the cut is placed against them and each
            touched copy receives the triangles through its own affine map. Default: rest.
        """
        pts, tris = as_triangle_soup(surface)
        return self._cut(pts, tris, positions)

    def _cut(self, pts, tris, positions) -> EmbeddedMesh:
        base = self._base
        hp = [homogeneous_from_floats(p) for p in pts]
        partners = edge_partners(hp, tris)
        insertions: dict[int, list] = {}
        if positions is None:
            for ring, specs, s in merge_coplanar(hp, tris, partners):
                how = [w if w is None or isinstance(w, str) else hp[w] for w in specs]
                tri = make_cut_polygon([hp[v] for v in ring], s, how)
                for t in candidates(base.lo, base.hi, base.XT, pts[ring], base.index):
                    st = self._states.get(int(t))
                    cells = st.material_cells() if st is not None else [0]
                    insertions.setdefault(int(t), []).extend((tri, c) for c in cells)
        else:
            x = self._check_positions(positions)
            cur = x[self.copy_nodes]                                       # (n_el, 4, 3)
            lo, hi = cur.min(axis=1), cur.max(axis=1)
            maps = {}
            for s, (a, b, c) in enumerate(tris):
                for k in candidates(lo, hi, cur, pts[[a, b, c]]):
                    if k not in maps:
                        maps[k] = self._world_to_rest(int(k), cur[k])
                    how = [w if w is None or isinstance(w, str) else maps[k](pts[w])
                           for w in partners[s]]
                    tri = make_cut_triangle([maps[k](pts[v]) for v in (a, b, c)], s, how)
                    if tri is None:
                        continue
                    t = int(self.element_parent[k])
                    insertions.setdefault(t, []).append((tri, int(self.copy_cell[k])))
        return self._derived(refine_many(list(insertions), self.state, insertions))

    def _check_positions(self, positions) -> np.ndarray:
        x = np.asarray(positions, dtype=float)
        if x.shape != (self.n_nodes, 3):
            raise CutError(f"positions must have shape ({self.n_nodes}, 3), got {x.shape}")
        bad = np.flatnonzero(~np.all(np.isfinite(x), axis=1))
        if len(bad):
            raise CutError(f"positions: node {bad[0]} has a non-finite coordinate")
        return x

    def _world_to_rest(self, copy: int, current: np.ndarray):
        """Exact affine map from the copy's current tetrahedron to its rest tetrahedron."""
        base = self._base
        tet = base.T[self.element_parent[copy]]
        rest = [[float_to_fraction(v) for v in base.X[i]] for i in tet]
        cur = [[float_to_fraction(v) for v in p] for p in current]
        D = [[cur[j + 1][i] - cur[0][i] for j in range(3)] for i in range(3)]
        R = [[rest[j + 1][i] - rest[0][i] for j in range(3)] for i in range(3)]
        inv = _inverse3(D)
        if inv is None:
            raise CutError(f"element {copy} (tetrahedron {self.element_parent[copy]}) is flat in "
                           "the given positions; cannot place a cut in it")
        M = [[sum(R[i][k] * inv[k][j] for k in range(3)) for j in range(3)] for i in range(3)]

        def apply(p):
            q = [float_to_fraction(v) - cur[0][i] for i, v in enumerate(p)]
            return homogeneous_from_fractions(
                [rest[0][i] + sum(M[i][j] * q[j] for j in range(3)) for i in range(3)])

        return apply

    def transfer(self, field: np.ndarray) -> np.ndarray:
        """Carry a point field (n_nodes_old, ...) of the mesh this one was cut from onto this one.

        Every new node takes the value of the node it was split from, so displacement and
        velocity fields stay continuous where material stays connected.
        """
        field = np.asarray(field)
        return field[self.node_origin]

    def carve(self, closed_surface) -> EmbeddedMesh:
        """Keep only the material inside a closed, consistently oriented surface (at rest).

        The surface cuts the mesh; every resulting piece is then kept or removed according to
        the exact winding number of the surface around a point inside it.
        """
        pts, tris = as_triangle_soup(closed_surface, where="carve surface")
        check_closed(pts, tris, where="carve surface")
        cut = self._cut(pts, tris, None)
        from .geometry.planar import centroid
        from .geometry.winding import winding_number

        pieces = cut.pieces
        first = np.unique(pieces, return_index=True)[1]            # first copy of each piece
        keep = np.array([winding_number(centroid(list(cut.state(int(cut.element_parent[k]))
                                                      .cell_pieces(int(cut.copy_cell[k]))[0]
                                                      .verts)), pts, tris) != 0
                         for k in first], dtype=bool)
        if not keep.any():
            raise SurfaceError("carve surface: no material of the mesh lies inside the surface")
        dropped = np.flatnonzero(~keep[pieces])
        states = {}
        for t, k in zip(cut.element_parent[dropped].tolist(), dropped.tolist(), strict=True):
            if t not in states:
                st = cut.state(t)
                states[t] = (st, list(st.cell_material))
            states[t][1][int(cut.copy_cell[k])] = False
        states = {t: st.with_material(mat) for t, (st, mat) in states.items()}
        out = cut._derived(states)
        out.copy_origin = cut.copy_origin[out.copy_origin]
        out.node_origin = cut.node_origin[out.node_origin]
        return out

    def save_state(self, path: str | os.PathLike) -> None:
        """Save the exact cutting state (see :func:`cutfem.cutting.state_io.save_state`)."""
        from .cutting.state_io import save_state

        save_state(self, path)

    @staticmethod
    def load_state(path: str | os.PathLike) -> EmbeddedMesh:
        """Load a state written by :meth:`save_state`."""
        from .cutting.state_io import load_state

        return load_state(path)

    # ------------------------------------------------------------------ geometry out
    def fragment_tets(self) -> tuple[np.ndarray, np.ndarray]:
        """Sub-tetrahedra tiling the material of every copy.

        Returns
        -------
        elements : ndarray (k,)
            Copy (element of ``mesh``) that each sub-tetrahedron belongs to.
        vertices : ndarray (k, 4, 3)
            Rest-space vertices of the sub-tetrahedra, positively oriented.
        """
        base = self._base
        cut = np.zeros(self.n_elements, dtype=bool)
        elems, verts = [], []
        for t, st in self._states.items():
            for c, local in self._cell_local[t].items():
                k = int(self._offset[t]) + local
                cut[k] = True
                for pc in st.cell_pieces(c):
                    for tet in _piece_tets(pc):
                        elems.append(k)
                        verts.append(tet)
        plain = np.flatnonzero(~cut)
        e = np.concatenate([plain, np.array(elems, dtype=np.int64)])
        v = base.X[base.T[self.element_parent[plain]]]
        if verts:
            v = np.concatenate([v, np.array(verts)])
        return e, v

    def material_surface(self) -> MaterialSurface:
        """The triangulated boundary of the material with its embedding (cached)."""
        if self._surface is None:
            from .cutting.material_surface import extract_surface

            self._surface = extract_surface(self)
        return self._surface

    def locate(self, points) -> tuple[np.ndarray, np.ndarray]:
        """The copy whose material holds each rest-space point, and the point's barycentrics.

        Where copies of one tetrahedron overlap (every copy spans its whole tetrahedron), the
        copy is the one whose material cell contains the point, decided exactly; a point on a
        cut belongs to the first cell found. Raises :class:`CutError` for a point in no material.

        Returns
        -------
        elements : ndarray (n,)
        bary : ndarray (n, 4)
            ``x = sum_i bary[i] * x[mesh.t[i, element]]``.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
            raise CutError(f"locate: points must be finite with shape (n, 3), got {pts.shape}")
        base = self._base
        out_e = np.empty(len(pts), dtype=np.int64)
        out_b = np.empty((len(pts), 4))
        for n, p in enumerate(pts):
            near = np.flatnonzero(np.all(base.lo <= p, axis=1) & np.all(base.hi >= p, axis=1))
            h = homogeneous_from_floats(p)
            found = None
            for t in near:
                t = int(t)
                _, planes = base.tet_piece(t)
                if any(evaluate(pl, h) < 0 for pl in planes):
                    continue
                st = self.state(t)
                for pc, cell in zip(st.pieces, st.piece_cell, strict=True):
                    if not st.cell_material[cell]:
                        continue
                    if all(f.side * evaluate(k, h) >= 0 for k, f in pc.facets.items()):
                        found = (t, cell)
                        break
                if found:
                    break
            if found is None:
                raise CutError(f"locate: point {n} {p.tolist()} lies in no material")
            t, cell = found
            out_e[n] = self._copy_of(t, cell)
            X = base.X[base.T[t]]
            lam = np.linalg.solve(np.vstack([X.T, np.ones(4)]), np.append(p, 1.0))
            out_b[n] = lam
        return out_e, out_b

    def surface(self, positions: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(points, triangles)`` of the material boundary, at rest or at ``positions``."""
        s = self.material_surface()
        pts = s.points if positions is None else s.positions(self._check_positions(positions))
        return pts, s.triangles

    def save(self, path: str | os.PathLike, positions: np.ndarray | None = None,
             point_data: dict | None = None) -> tuple[str, str]:
        """Write the simulation mesh (``.vtu``) and the material surface (``_surface.vtp``).

        The volume file has cell data ``piece``, ``parent`` and ``material_fraction``; both
        files have point data ``displacement`` when ``positions`` are given. Files are written
        atomically. Returns the two paths.
        """
        from .io.vtk import write_surface, write_volume

        path = os.fspath(path)
        stem = path[:-4] if path.endswith(".vtu") else path
        vol_path, surf_path = stem + ".vtu", stem + "_surface.vtp"
        x = self.mesh.p.T if positions is None else self._check_positions(positions)
        pdata = dict(point_data or {})
        if positions is not None:
            pdata.setdefault("displacement", x - self.mesh.p.T)
        write_volume(vol_path, x, self.copy_nodes,
                     point_data=pdata,
                     cell_data={"piece": self.pieces, "parent": self.element_parent,
                                "material_fraction": self.material_fraction})
        s = self.material_surface()
        spts = s.positions(x)
        sdata = {k: np.einsum("nk,nk...->n...", s.vertex_bary,
                              np.asarray(v)[s.element_nodes[s.vertex_element]])
                 for k, v in pdata.items()}
        write_surface(surf_path, spts, s.triangles, point_data=sdata,
                      cell_data={"piece": s.triangle_piece, "parent": self.element_parent[
                          s.triangle_element]})
        return vol_path, surf_path

    def __repr__(self) -> str:
        return (f"EmbeddedMesh({len(self._base.T)} tetrahedra, {len(self._states)} cut; "
                f"{self.n_elements} elements, {self.n_nodes} nodes, {self.n_pieces} pieces)")


def _inverse3(D):
    det = (D[0][0] * (D[1][1] * D[2][2] - D[1][2] * D[2][1])
           - D[0][1] * (D[1][0] * D[2][2] - D[1][2] * D[2][0])
           + D[0][2] * (D[1][0] * D[2][1] - D[1][1] * D[2][0]))
    if det == 0:
        return None
    cof = [[(D[(j + 1) % 3][(i + 1) % 3] * D[(j + 2) % 3][(i + 2) % 3]
             - D[(j + 1) % 3][(i + 2) % 3] * D[(j + 2) % 3][(i + 1) % 3]) for j in range(3)]
           for i in range(3)]
    return [[cof[i][j] / det for j in range(3)] for i in range(3)]


def _piece_tets(pc) -> list[np.ndarray]:
    apex = pc.verts[0]
    out = []
    fa = np.array([apex[0] / apex[3], apex[1] / apex[3], apex[2] / apex[3]])
    for key in pc.facets:
        if key in pc.vplanes[0]:
            continue
        ring = [pc.verts[i] for i in pc.facet_polygon(key)]
        rf = [np.array([v[0] / v[3], v[1] / v[3], v[2] / v[3]]) for v in ring]
        for k in range(1, len(ring) - 1):
            tet = np.array([fa, rf[0], rf[k], rf[k + 1]])
            if signed_tet_volume(apex, ring[0], ring[k], ring[k + 1]) < 0:
                tet = tet[[0, 2, 1, 3]]
            out.append(tet)
    return out
