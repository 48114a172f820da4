"""EmbeddedMesh in 2D: a triangle mesh cut by segment soups (virtual-node mesh).

The same method and bookkeeping as the tetrahedral :class:`~cutfem.EmbeddedMesh` (copies per
material cell, glue across shared edges, node collapse, origins for :meth:`transfer`), with the
2D geometry: each cut triangle holds an exact partition into convex polygons
(:mod:`cutfem.cutting.cells2d`), glue is decided on shared edges (:mod:`cutfem.cutting.glue2d`)
and the material boundary is a set of oriented segments (:mod:`cutfem.cutting.boundary2d`).
A cut given against deformed positions is mapped into each touched copy through that copy's
exact affine map (current triangle to rest triangle).
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import CutError
from ..geometry.exact import homogeneous_from_floats
from ..geometry.polygon import winding_number
from ..io.vtk import write_embedded
from ..mesh_input import as_tri_mesh
from .boundary2d import MaterialBoundary, extract_boundary
from .cells2d import TriCells, initial_cells, refine_cells
from .distribution import world_to_rest
from .embedded import EmbeddedMesh
from .footprint import building_embedded
from .fragments import fragments
from .glue2d import contiguous_cells, uncovered_cells
from .segments import (
    as_segment_soup,
    candidates,
    candidates_many,
    check_closed_polyline,
    make_cut_segment,
    prepare_soup,
)
from .topology2d import RestTopology2D

#: Above this many triangles the broad phase queries a spatial index instead of scanning.
INDEX_MIN_ELEMENTS = 20_000


class EmbeddedMesh2D(EmbeddedMesh):
    """A triangle mesh with cuts embedded in it (virtual-node mesh in 2D).

    Parameters
    ----------
    mesh : skfem.MeshTri | meshio.Mesh | (points (n, 2), triangles (m, 3))
        The original mesh at rest; validated by :func:`cutfem.mesh_input.check_tri_mesh`.

    Attributes
    ----------
    mesh : skfem.MeshTri
        Simulation mesh at rest; nodes are duplicated across cuts.
    element_parent, node_parent, copy_origin, node_origin : ndarray
        As for the tetrahedral mesh.
    material_volume : ndarray (n_elements,)
        Rest *area* of material in each copy (the exact value, correctly rounded).
    pieces : ndarray (n_elements,)
        Label of the connected piece of each copy.
    """

    dim = 2

    def __init__(self, mesh):
        with building_embedded(mesh, self.dim):
            self._set_uncut(RestTopology2D(as_tri_mesh(mesh)))

    # ------------------------------------------------------------------ dimension-specific
    def face_pairs(self, f: int, a: int, b: int) -> set:
        """Cell pairs glued across interior edge ``f`` between triangles ``a`` and ``b``."""
        top = self.topology
        sa, sb = self._states.get(a), self._states.get(b)
        if any(st is not None and not any(st.cell_material) for st in (sa, sb)):
            return set()                    # one side holds no material (carved away)
        key = top.face_key(a, int(top.pair_i1[f]))
        if sa is not None and sb is not None:
            return contiguous_cells(sa, sb, key)
        if sa is not None:
            return {(c, 0) for c in uncovered_cells(sa, key)}
        return {(0, c) for c in uncovered_cells(sb, key)}

    def state(self, t: int) -> TriCells:
        """The cells of triangle ``t`` (an uncut triangle has one)."""
        st = self._states.get(t)
        return st if st is not None else initial_cells(self.topology.tri_piece(t))

    def cut_triangles(self) -> list[int]:
        """Original triangles that hold cuts."""
        return sorted(self._states)

    # ------------------------------------------------------------------ cutting
    _as_soup = staticmethod(as_segment_soup)

    def _cut(self, pts, segs, positions) -> EmbeddedMesh2D:
        x = None if positions is None else self.check_positions(positions)
        insertions = self._insertions(pts, segs, x)
        changed = {}
        for t in sorted(insertions):
            new = refine_cells(self.state(t), insertions[t])
            if new is not None:
                changed[t] = new
        return self._derived(changed)

    def _insertions(self, pts, segs, x) -> dict[int, list]:
        """Triangle -> [(CutSegment in its rest space, cell)] for a soup."""
        top = self.topology
        hp, merged, partners = prepare_soup(pts, segs)
        out: dict[int, list] = {}
        if x is None:
            P = pts[[i for i, _, _ in merged]]
            Q = pts[[j for _, j, _ in merged]]
            if len(top.T) < INDEX_MIN_ELEMENTS:
                cands = candidates_many(top.lo, top.hi, top.XT, P, Q)
            else:
                # the spatial index pays for short segments; a long one scans the boxes
                reach = 0.05 * np.linalg.norm(top.X.max(axis=0) - top.X.min(axis=0))
                cands = [candidates(top.lo, top.hi, top.XT, p, q,
                                    top.index if np.linalg.norm(q - p) < reach else None)
                         for p, q in zip(P, Q, strict=True)]
            for (i, j, src), (wi, wj), near in zip(merged, partners, cands, strict=True):
                seg = make_cut_segment(hp[i], hp[j], src, (wi, wj))
                for t in near.tolist():
                    st = self._states.get(t)
                    cells = st.material_cells() if st is not None else [0]
                    out.setdefault(t, []).extend((seg, c) for c in cells)
            return out
        cur = x[self.copy_nodes]                                     # (n_el, 3, 2)
        lo, hi = cur.min(axis=1), cur.max(axis=1)
        maps = {}
        for (i, j, src), (wi, wj) in zip(merged, partners, strict=True):
            for k in candidates(lo, hi, cur, pts[i], pts[j]).tolist():
                if k not in maps:
                    maps[k] = world_to_rest(self, k, cur[k], homogeneous=True)
                f = maps[k]
                seg = make_cut_segment(f(hp[i]), f(hp[j]), src,
                                       tuple(None if w is None else f(w) for w in (wi, wj)))
                if seg is not None:
                    t = int(self.element_parent[k])
                    out.setdefault(t, []).append((seg, int(self.copy_cell[k])))
        return out

    def _carve_input(self, closed_polyline):
        """The validated closed polyline ``(points, segments)``, its exact winding number
        around a homogeneous point, and its name for messages."""
        pts, segs = as_segment_soup(closed_polyline, where="carve polyline")
        check_closed_polyline(pts, segs, where="carve polyline")
        hp = [homogeneous_from_floats(p) for p in pts]
        pairs = segs.tolist()
        return pts, segs, lambda q: winding_number(q, hp, pairs), "carve polyline"

    # ------------------------------------------------------------------ geometry out
    def material_boundary(self) -> MaterialBoundary:
        """The material boundary as oriented segments with their embedding (cached)."""
        if self._surface is None:
            self._surface = extract_boundary(self)
        return self._surface

    material_surface = material_boundary

    def surface(self, positions: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(points, segments)`` of the material boundary, at rest or at ``positions``."""
        s = self.material_boundary()
        pts = s.points if positions is None else s.positions(np.asarray(positions, float))
        return pts, s.segments

    def fragment_triangles(self) -> tuple[np.ndarray, np.ndarray]:
        """Sub-triangles tiling the material of every copy.

        Returns
        -------
        elements : ndarray (k,)
            Copy (element of ``mesh``) that each sub-triangle belongs to.
        vertices : ndarray (k, 3, 2)
            Rest-space vertices of the sub-triangles, counter-clockwise.
        """
        return fragments(self)

    def fragment_embedding(self) -> tuple[np.ndarray, np.ndarray]:
        """The material as triangles embedded in the copies: ``(elements (k,), bary (k, 3,
        3))``, vertex ``v`` of triangle ``j`` at ``sum_i bary[j, v, i] x[mesh.t[i,
        elements[j]]]`` for node positions ``x`` (2D, or 3D for a sheet in space)."""
        el, verts = self.fragment_triangles()
        tri = self.mesh.p.T[self.copy_nodes[el]]                       # (k, 3, 2) rest corners
        A = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]], axis=2)
        lam = np.linalg.solve(A[:, None], (verts - tri[:, :1])[..., None])[..., 0]
        return el, np.concatenate([1 - lam.sum(axis=-1, keepdims=True), lam], axis=-1)

    def save(self, path: str | os.PathLike, positions: np.ndarray | None = None,
             point_data: dict | None = None) -> tuple[str, str]:
        """Write the simulation mesh (``.vtu``, triangle cells) and the material boundary
        (``_boundary.vtp``, line cells with cell data ``piece``, ``cut`` and ``parent``).

        ``positions`` may be 2D (n_nodes, 2) or, for a sheet in space, 3D (n_nodes, 3); files
        hold 3D points (z = 0 at rest). See :func:`cutfem.io.vtk.write_embedded`.
        """
        x = None if positions is None else self._sheet_positions(positions)
        return write_embedded(path, self, x, point_data)

    def _sheet_positions(self, positions) -> np.ndarray:
        x = np.asarray(positions, dtype=float)
        if x.ndim != 2 or x.shape[0] != self.n_nodes or x.shape[1] not in (2, 3):
            raise CutError(f"positions must have shape ({self.n_nodes}, 2) or "
                           f"({self.n_nodes}, 3), got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise CutError("positions: a node has a non-finite coordinate")
        return x

    def __repr__(self) -> str:
        return (f"EmbeddedMesh({len(self.topology.T)} triangles, {len(self._states)} cut; "
                f"{self.n_elements} elements, {self.n_nodes} nodes, {self.n_pieces} pieces)")



EmbeddedMesh.register_dimension(EmbeddedMesh2D)
