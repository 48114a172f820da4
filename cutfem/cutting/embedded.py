"""EmbeddedMesh: the virtual-node simulation mesh that results from cutting.

The original tetrahedra keep an exact partition into convex pieces (:mod:`cutfem.cutting.cells`);
each connected material cell of a tetrahedron becomes one copy of it (an element of the
simulation mesh); copies of neighbouring tetrahedra that share an uncovered material polygon on
their common face are glued, and the nodes of glued copies are collapsed. All geometry is held in
exact rest-space coordinates: a cut made against deformed positions is mapped into each copy's
rest space through that copy's own affine map, exactly (the paper keeps the same copy in
barycentric coordinates; the two are related by the rest tetrahedron's exact affine map).

This module keeps the bookkeeping of a cut (which tetrahedra changed, their copies, glue and
nodes); the stages live beside it: :mod:`~cutfem.cutting.distribution` (the soup to the
tetrahedra), :mod:`~cutfem.cutting.parallel` and :mod:`~cutfem.cutting.cells` (subdivision),
:mod:`~cutfem.cutting.material_surface`, :mod:`~cutfem.cutting.locate`,
:mod:`~cutfem.cutting.state_io` and :func:`cutfem.io.vtk.write_embedded`.

Interface for the cutting modules
---------------------------------
Those modules read a mesh only through these read-only members (besides the public API):
``topology`` (the :class:`~cutfem.cutting.rest_topology.RestTopology` shared by all cut versions),
``states`` (original tetrahedron -> :class:`~cutfem.cutting.cells.TetCells`, cut ones only),
``copy_offset`` (the copies of tetrahedron ``t`` are ``copy_offset[t]:copy_offset[t + 1]``),
``copy_of``/``local_copy`` (cell of a tetrahedron -> its copy), ``cut_mask``, ``glue_pairs``,
``face_pairs``, ``check_positions`` and the constructor ``from_states``.
"""

from __future__ import annotations

import os
from fractions import Fraction
from functools import cached_property, partial
from types import MappingProxyType

import numpy as np
import skfem

from ..errors import CutError, SurfaceError
from ..geometry.planar import centroid
from ..geometry.winding import winding_number
from ..io.vtk import write_embedded
from ..mesh_input import as_tet_mesh, mesh_dimension
from . import state_io
from .cells import TetCells, holds_cut, initial_cells
from .copies import CopyCounts, CopyLayout, copy_origins, node_origins
from .distribution import soup_insertions
from .footprint import building_cut, building_embedded
from .fragments import fragments
from .gc_pause import collector_paused
from .glue import copy_pieces, glued_pairs
from .locate import locate
from .material_surface import MaterialSurface, extract_surface
from .parallel import refine_many, removed_states
from .rest_topology import RestTopology
from .soup import as_triangle_soup, check_closed

_TINY = float(np.nextafter(0.0, 1.0))
# what a tetrahedron without material has, shared (a carve removes most tetrahedra; nothing
# modifies these): no cells, no volumes, no origins, an empty cell -> copy map
_NO_CELLS = (np.zeros(0, dtype=np.int64), np.zeros(0))
_NO_LOCAL = MappingProxyType({})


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
    changed : ndarray
        Original tetrahedra whose cells differ from that mesh's (increasing): what a cut touched.
    """

    #: Spatial dimension of the meshes this class takes.
    dim = 3
    #: The class for each other dimension (filled in by the subclasses' modules, see
    #: :meth:`register_dimension`).
    _by_dimension: dict = {}

    def __new__(cls, mesh=None):
        # EmbeddedMesh(a triangle mesh) is the 2D embedded mesh, so user code need not ask
        if cls is EmbeddedMesh and mesh is not None:
            cls = EmbeddedMesh._by_dimension.get(mesh_dimension(mesh), cls)
        return super().__new__(cls)

    def __init__(self, mesh):
        with building_embedded(mesh, self.dim):
            self._set_uncut(RestTopology(as_tet_mesh(mesh)))

    @classmethod
    def register_dimension(cls, subclass: type) -> None:
        """Make ``EmbeddedMesh(mesh)`` build a ``subclass`` for meshes of its ``dim``."""
        EmbeddedMesh._by_dimension[subclass.dim] = subclass

    @classmethod
    def for_dimension(cls, dim: int) -> type:
        """The embedded-mesh class of meshes of dimension ``dim``."""
        return EmbeddedMesh._by_dimension[dim]

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_states(cls, top: RestTopology, states: dict) -> EmbeddedMesh:
        """The mesh of ``top`` with cut ``states`` (tetrahedron -> :class:`TetCells`), derived
        from the uncut mesh (origins are relative to the uncut mesh). Part of the interface for
        the cutting modules (used by :mod:`cutfem.cutting.state_io`)."""
        uncut = cls.__new__(cls)
        uncut._set_uncut(top)
        return uncut._derived(states)

    def _set_uncut(self, top: RestTopology) -> None:
        m = len(top.T)
        self._topology = top
        self._states, self._cell_local = {}, {}
        self.changed = empty = np.zeros(0, dtype=np.int64)
        self._glue = (empty, empty, empty)
        self.element_parent = np.arange(m, dtype=np.int64)
        self.copy_cell = np.zeros(m, dtype=np.int64)
        element_nodes, self._node_count = top.nodes.uncut()
        self._nodes_at = CopyCounts.of(self._node_count)
        self.node_parent = np.repeat(np.arange(len(top.X)), self._node_count)
        self.copy_nodes = element_nodes.T
        self.parent_volume = top.volume
        self.material_volume = top.volume.copy()
        self._layout = CopyLayout.uncut(top.volume, top.nodes.uncut_ranks())
        self.copy_origin = np.arange(m, dtype=np.int64)
        self.node_origin = np.arange(self.n_nodes, dtype=np.int64)
        self._pieces = self._surface = None

    # arrays of a derived mesh, assembled on first use (see :mod:`cutfem.cutting.copies`)
    _counts = cached_property(lambda self: self._layout.copies.counts())
    _offset = cached_property(lambda self: self._layout.copies.offset())
    _is_cut = cached_property(lambda self: self._layout.copies.is_cut())
    element_parent = cached_property(lambda self: np.repeat(np.arange(len(self._counts)),
                                                            self._counts))
    copy_cell = cached_property(lambda self: self._layout.copy_cell())
    material_volume = cached_property(lambda self: self._layout.volume())
    _node_count = cached_property(lambda self: self._nodes_at.counts())
    node_parent = cached_property(lambda self: np.repeat(np.arange(len(self._node_count)),
                                                         self._node_count))
    copy_nodes = cached_property(lambda self: self._topology.nodes.numbered(
        self._node_count, self.element_parent, self._layout.rank()).T)
    mesh = cached_property(lambda self: self._topology.simulation_mesh(
        self.node_parent, self.copy_nodes.T))
    copy_origin = cached_property(lambda self: self._origins[0]())
    node_origin = cached_property(lambda self: self._origins[1]())

    def _derived(self, changed: dict) -> EmbeddedMesh:
        """This mesh with the states of some tetrahedra replaced.

        Only the changed tetrahedra, the faces around them and the nodes at their corners are
        worked on: the per-copy arrays are those of this mesh's layout with the changed
        tetrahedra's values over them (:class:`~cutfem.cutting.copies.CopyLayout`), assembled
        when first asked for. ``copy_origin`` and ``node_origin`` of the result point into
        this mesh.
        """
        changed = {t: st for t, st in changed.items() if self._states.get(t) is not st}
        out = type(self).__new__(type(self))
        top = out._topology = self._topology
        out._states = {**self._states, **changed}
        out.changed = tets = np.array(sorted(changed), dtype=np.int64)
        states = [changed[t] for t in tets.tolist()]
        mats = [st.material_cells() for st in states]
        out._cell_local = {**self._cell_local, **{
            t: {c: k for k, c in enumerate(mc)} if mc else _NO_LOCAL
            for t, mc in zip(tets.tolist(), mats, strict=True)}}
        # a positive exact volume never rounds to zero (it would vanish from the mass)
        cells = {t: (np.array(mc, dtype=np.int64), np.array([max(st.volume_floats[c], _TINY)
                                                             for c in mc], dtype=float))
                 if mc else _NO_CELLS
                 for t, st, mc in zip(tets.tolist(), states, mats, strict=True)}
        was = map(self._cell_local.get, tets.tolist())          # old cell -> local copy
        origin = {t: np.array([0 if w is None else w[st.cell_origin[c]] for c in mc], np.int64)
                  if mc else _NO_CELLS[0]
                  for t, st, mc, w in zip(tets.tolist(), states, mats, was, strict=True)}
        old, out.parent_volume = self._layout, top.volume
        out._layout = old.with_cells(cells)
        out._glue = self._glue_update(out, tets)
        out._nodes_at, ranks, region = top.nodes.regroup(
            tets, out._layout, old, out._cut_pairs(), self._nodes_at, origin)
        out._layout = out._layout.with_ranks(ranks)
        out._origins = (partial(copy_origins, out._layout.copies, old.copies, tets, origin),
                        partial(node_origins, out._nodes_at, self._nodes_at, region))
        out._pieces = out._surface = None
        return out

    def _glue_update(self, out: EmbeddedMesh, tets: np.ndarray) -> tuple:
        """Glued copy pairs of ``out`` across faces with a cut tetrahedron on either side, as
        ``(face, local copy on side 1, local copy on side 2)``: those of this mesh, with the
        faces of the changed tetrahedra ``tets`` worked out anew."""
        top = self._topology
        faces = top.tet_pair[tets].ravel()
        faces = np.unique(faces[faces >= 0])
        face, ka, kb = self._glue
        keep = ~np.isin(face, faces)
        cache = top.glue_cache
        faces = faces.tolist()
        ta, tb = top.pair_t1[faces].tolist(), top.pair_t2[faces].tolist()
        sa = [out._states.get(a) for a in ta]
        sb = [out._states.get(b) for b in tb]
        todo = []
        for k, f in enumerate(faces):
            hit = cache.get(f)
            if not (hit is not None and hit[0] is sa[k] and hit[1] is sb[k]):
                todo.append(k)
        got = out.face_pairs_many([faces[k] for k in todo], [sa[k] for k in todo],
                                  [sb[k] for k in todo])
        for k, pairs in zip(todo, got, strict=True):
            cache[faces[k]] = (sa[k], sb[k], pairs)  # states are immutable: reuse while unchanged
        local = out._cell_local                  # local_copy, looked up once per face
        new = np.array([(f, 0 if la is None else la[ca], 0 if lb is None else lb[cb])
                        for f, la, lb in zip(faces, map(local.get, ta), map(local.get, tb),
                                             strict=True)
                        for ca, cb in cache[f][2]], dtype=np.int64).reshape(-1, 3)
        return (np.concatenate([face[keep], new[:, 0]]), np.concatenate([ka[keep], new[:, 1]]),
                np.concatenate([kb[keep], new[:, 2]]))

    def glue_pairs(self):
        """Faces between uncut tetrahedra (a mask) and the glued copy pairs across the others.

        The pairs come as ``(pa, pb, la, lb)``: the two copies and the local indices of the
        shared vertices in each.
        """
        top, is_cut = self._topology, self._is_cut
        return ~is_cut[top.pair_t1] & ~is_cut[top.pair_t2], self._cut_pairs()

    def cut_mask(self) -> np.ndarray:
        """Which original tetrahedra hold cuts (have a state)."""
        return self._is_cut.copy()

    def _cut_pairs(self):
        """The glued copy pairs across faces with a cut tetrahedron on either side."""
        top = self._topology
        face, ka, kb = self._glue
        off = self._layout.copies.offsets_of
        return (off(top.pair_t1[face]) + ka, off(top.pair_t2[face]) + kb,
                top.local1[face], top.local2[face])

    def face_pairs(self, f: int, a: int, b: int) -> set:
        """Cell pairs glued across interior face ``f`` between tetrahedra ``a`` and ``b``."""
        return self.face_pairs_many([f], [self._states.get(a)], [self._states.get(b)])[0]

    def face_pairs_many(self, faces: list[int], states_a: list, states_b: list) -> list[set]:
        """:meth:`face_pairs` of many interior faces, given the states on their two sides
        (None: uncut), in one pass (:func:`cutfem.cutting.glue.glued_pairs`; a mesh of
        another dimension glues face by face with its own :meth:`face_pairs`)."""
        if self.dim != 3:
            top = self._topology
            return [self.face_pairs(f, int(top.pair_t1[f]), int(top.pair_t2[f])) for f in faces]
        return glued_pairs(self._topology, faces, states_a, states_b)

    def state(self, t: int) -> TetCells:
        """The cells of tetrahedron ``t`` (an uncut tetrahedron has one)."""
        st = self._states.get(t)
        return st if st is not None else initial_cells(self._topology.tet_piece(t)[0])

    def local_copy(self, t: int, cell: int) -> int:
        """Index of the copy of ``cell`` among the copies of tetrahedron ``t``."""
        local = self._cell_local.get(t)
        return 0 if local is None else local[cell]

    def copy_of(self, t: int, cell: int) -> int:
        """The copy (element) that holds ``cell`` of tetrahedron ``t``."""
        return int(self._layout.copies.offsets_of(t)) + self.local_copy(t, cell)

    # ------------------------------------------------------------------ interface for cutting
    @property
    def topology(self) -> RestTopology:
        """The rest topology of the original mesh (shared by every cut version of it)."""
        return self._topology

    @property
    def states(self) -> MappingProxyType:
        """Read-only mapping: cut original tetrahedron -> its :class:`TetCells`."""
        return MappingProxyType(self._states)

    @property
    def copy_offset(self) -> np.ndarray:
        """(n_tets + 1,) first copy of every original tetrahedron (read-only view)."""
        view = self._offset.view()
        view.flags.writeable = False
        return view

    # ------------------------------------------------------------------ properties
    @property
    def base_mesh(self) -> skfem.MeshTet:
        """The original, uncut mesh."""
        return self._topology.mesh

    @property
    def pieces(self) -> np.ndarray:
        """Label of the connected piece of each copy (computed on first use: it is a pass
        over the whole mesh, which a cut step does not need)."""
        if self._pieces is None:
            top = self._topology
            plain, (cpa, cpb, _, _) = self.glue_pairs()
            pa = np.concatenate([self._offset[top.pair_t1[plain]], cpa])
            pb = np.concatenate([self._offset[top.pair_t2[plain]], cpb])
            self._pieces = copy_pieces(self.n_elements, pa, pb)
        return self._pieces[1]

    @property
    def n_pieces(self) -> int:
        """Number of connected pieces."""
        _ = self.pieces
        return int(self._pieces[0])

    @property
    def n_elements(self) -> int:
        return self._layout.copies.n

    @property
    def n_nodes(self) -> int:
        return self._nodes_at.n

    @property
    def material_fraction(self) -> np.ndarray:
        """Material volume of each copy over the volume of its tetrahedron."""
        return self.material_volume / self.parent_volume[self.element_parent]

    def material_volume_exact(self, copy: int) -> Fraction:
        """Exact rest volume of material in one copy."""
        t = int(self.element_parent[copy])
        st = self._states.get(t)
        if st is None:
            return self._topology.exact_volume(t)
        return st.cell_volumes[int(self.copy_cell[copy])]

    def cut_tetrahedra(self) -> list[int]:
        """Original tetrahedra that hold cuts: split by a cut, or with a cut on a face.

        A tetrahedron that a carve only removed (wholly outside the carve surface) holds no
        cut, so a carve and a plain cut with the same surface count the same tetrahedra.
        """
        return sorted(t for t, st in self._states.items() if holds_cut(st))

    # ------------------------------------------------------------------ cutting
    def cut(self, surface, positions: np.ndarray | None = None) -> EmbeddedMesh:
        """Cut with a triangle soup (segments in 2D) and return the new mesh (this one stays).

        Parameters
        ----------
        surface : (points, triangles) | meshio.Mesh | pyvista.PolyData
            Cutting triangles in world space (segments in 2D, as ``as_segment_soup`` takes): open
            or closed, self-intersecting, partly or wholly outside the mesh.
        positions : ndarray (n_nodes, dim), optional
            Current positions of the simulation nodes; the cut is placed against them and each
            touched copy receives the cut through its own affine map. Default: rest.
        """
        with collector_paused():        # very many small objects, no reference cycles
            return self._cut(*self._as_soup(surface), positions)

    _as_soup = staticmethod(as_triangle_soup)       # the cut's (points, cells), checked

    def _cut(self, pts, tris, positions) -> EmbeddedMesh:
        x = None if positions is None else self.check_positions(positions)
        insertions = soup_insertions(self, pts, tris, x)
        with building_cut(insertions, self.n_elements):
            return self._derived(refine_many(self._topology, self._states, list(insertions),
                                             insertions))

    def check_positions(self, positions) -> np.ndarray:
        """``positions`` as a float array (n_nodes, dim), checked to be finite node positions."""
        x = np.asarray(positions, dtype=float)
        if x.shape != (self.n_nodes, self.dim):
            raise CutError(f"positions must have shape ({self.n_nodes}, {self.dim}), got {x.shape}")
        bad = np.flatnonzero(~np.all(np.isfinite(x), axis=1))
        if len(bad):
            raise CutError(f"positions: node {bad[0]} has a non-finite coordinate")
        return x

    def transfer(self, field: np.ndarray) -> np.ndarray:
        """Carry a point field (n_nodes_old, ...) of the mesh this one was cut from onto this one.

        Every new node takes the value of the node it was split from, so displacement and
        velocity fields stay continuous where material stays connected.
        """
        field = np.asarray(field)
        return field[self.node_origin]

    def carve(self, closed_surface) -> EmbeddedMesh:
        """Keep only the material inside a closed, consistently oriented surface (at rest; a
        closed polyline for a 2D mesh).

        The surface cuts the mesh; every resulting piece is then kept or removed according to
        the exact winding number of the surface around a point inside it.
        """
        with collector_paused():
            pts, cells, winding, where = self._carve_input(closed_surface)
            cut = self._cut(pts, cells, None)
            first = np.unique(cut.pieces, return_index=True)[1]    # first copy of each piece
            keep = np.array([winding(centroid(list(cut.state(int(cut.element_parent[k]))
                                                   .cell_pieces(int(cut.copy_cell[k]))[0]
                                                   .verts))) != 0
                             for k in first], dtype=bool)
            if not keep.any():
                raise SurfaceError(f"{where}: no material of the mesh lies inside it")
            return cut._keep_pieces(keep)

    def _carve_input(self, closed_surface):
        """The validated closed surface ``(points, triangles)``, the exact winding number of it
        around a homogeneous point, and its name for messages."""
        pts, tris = as_triangle_soup(closed_surface, where="carve surface")
        check_closed(pts, tris, where="carve surface")
        return pts, tris, lambda q: winding_number(q, pts, tris), "carve surface"

    def _keep_pieces(self, keep: np.ndarray) -> EmbeddedMesh:
        """This mesh with the material of every piece where ``keep`` is False removed (its
        cells re-flagged, exact volumes kept); origins point into this mesh's origins."""
        states = removed_states(self, keep)
        out = self._derived(states)
        out.copy_origin = self.copy_origin[out.copy_origin]
        out.node_origin = self.node_origin[out.node_origin]
        out.changed = np.union1d(self.changed, out.changed)
        return out

    def save_state(self, path: str | os.PathLike) -> None:
        """Save the exact cutting state (see :func:`cutfem.cutting.state_io.save_state`)."""
        state_io.save_state(self, path)

    @classmethod
    def load_state(cls, path: str | os.PathLike) -> EmbeddedMesh:
        """Load a state written by :meth:`save_state`."""
        return state_io.load_state(path, cls)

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
        return fragments(self)

    def material_surface(self) -> MaterialSurface:
        """The triangulated boundary of the material with its embedding (cached)."""
        if self._surface is None:
            self._surface = extract_surface(self)
        return self._surface

    def locate(self, points) -> tuple[np.ndarray, np.ndarray]:
        """The copy whose material holds each rest-space point, and the point's barycentrics.

        Decided exactly; a point on a boundary between copies, tetrahedra or cells belongs to
        the lowest-numbered copy whose closed material cell holds it (the rule of
        :mod:`cutfem.cutting.locate`). Raises :class:`CutError` for a point in no material.

        Returns
        -------
        elements : ndarray (n,)
        bary : ndarray (n, 4)
            ``x = sum_i bary[i] * x[mesh.t[i, element]]``.
        """
        return locate(self, points)

    def surface(self, positions: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(points, triangles)`` of the material boundary, at rest or at ``positions``."""
        s = self.material_surface()
        pts = s.points if positions is None else s.positions(self.check_positions(positions))
        return pts, s.triangles

    def save(self, path: str | os.PathLike, positions: np.ndarray | None = None,
             point_data: dict | None = None, cell_data: dict | None = None) -> tuple[str, str]:
        """Write the simulation mesh (``.vtu``) and the material surface (``_surface.vtp``).

        The volume file has cell data ``piece``, ``parent`` and ``material_fraction`` (and
        ``cell_data``, arrays over the copies); both files have point data ``displacement``
        when ``positions`` are given. Files are written atomically. Returns the two paths.
        """
        x = None if positions is None else self.check_positions(positions)
        return write_embedded(path, self, x, point_data, cell_data)

    def __repr__(self) -> str:
        return (f"EmbeddedMesh({len(self._topology.T)} tetrahedra, {len(self._states)} cut; "
                f"{self.n_elements} elements, {self.n_nodes} nodes, {self.n_pieces} pieces)")


EmbeddedMesh.register_dimension(EmbeddedMesh)
