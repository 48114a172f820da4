"""Per-tetrahedron subdivision: convex pieces refined by cutting triangles.

Each tetrahedron holds a partition of itself into exact convex pieces. A cutting triangle
splits the pieces it passes through by its plane and then by planes through its edges, so that
every facet on the triangle's plane is either wholly inside the batch's triangles (a *covered*
facet: a cut) or wholly outside them. Material connectivity is decided afterwards from the
facets alone (:mod:`cutfem.cutting.components`). Splitting by the whole plane, not just the
triangle, is what makes the result independent of the order in which triangles arrive: the
partition changes, the material cells it defines do not.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property

import numpy as np

from ..geometry.planar import centroid, convex_overlap, inside_closed, projection, to2d
from ..geometry.polyhedron import ConvexPiece, Facet, evaluate
from .triangle import CutTriangle


def _overlaps_triangle(piece: ConvexPiece, tri: CutTriangle) -> bool:
    return convex_overlap(piece.facet2d(tri.key), list(tri.tri2d))


def _clearly_inside(piece: ConvexPiece, tri: CutTriangle) -> bool:
    """Float filter: is the piece's facet on the triangle's plane clearly inside the triangle,
    on the positive side of every splitting edge plane and of every prism plane?"""
    verts = [piece.fverts[i] for i in piece.facet_vertices(tri.key)]
    for a, b, c, d in tri.fsplits + tri.fedges:
        # the margin is far above the rounding error of the evaluation (see _outside_prism)
        for x, y, z in verts:
            if a * x + b * y + c * z + d <= 1e-9 * (abs(a * x) + abs(b * y) + abs(c * z)
                                                    + abs(d)):
                return False
    return True


def _covered(piece: ConvexPiece, tri: CutTriangle) -> ConvexPiece:
    """The piece with its facet on the triangle's plane marked covered (the facet lies inside
    the triangle, and no edge plane splits it)."""
    facet = piece.facets[tri.key]
    return piece if facet.covered else piece.with_facet(tri.key, Facet(facet.side, True))


def _refine_by_edges(piece: ConvexPiece, tri: CutTriangle) -> list[ConvexPiece]:
    """Split a piece with a facet on the triangle's plane until that facet is in or out."""
    if _clearly_inside(piece, tri):
        return [_covered(piece, tri)]
    stack = [piece]
    for edge in tri.edge_planes:
        if edge is None:
            continue
        plane, key = edge
        nxt = []
        for pc in stack:
            on = pc.facet_vertices(tri.key)
            vals = [evaluate(plane, pc.verts[i]) for i in on]
            if any(v > 0 for v in vals) and any(v < 0 for v in vals):
                nxt.extend(h for h in pc.split(plane, key) if h is not None)
            else:
                nxt.append(pc)
        stack = nxt
    # a facet wholly inside this one triangle is covered whatever else the batch holds; the
    # rest is decided against the union of the batch (see _mark_covered)
    tri2d = list(tri.tri2d)
    proj = projection(tri.key)
    out = []
    for pc in stack:
        facet = pc.facets[tri.key]
        if not facet.covered and all(inside_closed(tri2d, to2d(pc.verts[i], proj))
                                     for i in pc.facet_vertices(tri.key)):
            pc = pc.with_facet(tri.key, Facet(facet.side, True))
        out.append(pc)
    return out


def _outside_prism(piece: ConvexPiece, tri: CutTriangle) -> bool:
    """Float filter: is the piece clearly outside the prism over the triangle's edges?"""
    verts = piece.fverts
    for a, b, c, d in tri.fedges:
        # scale bounds the terms' magnitudes; 1e-9 of it is far above the rounding error
        if all(a * x + b * y + c * z + d < -1e-9 * (abs(a * x) + abs(b * y) + abs(c * z) + abs(d))
               for x, y, z in verts):
            return True
    return False


def insert_triangle(piece: ConvexPiece, tri: CutTriangle) -> list[ConvexPiece] | None:
    """Refine one piece by one triangle; None when the triangle does not touch it in 2D."""
    if _outside_prism(piece, tri):
        return None
    vals = [evaluate(tri.plane, v) for v in piece.verts]
    pos = any(v > 0 for v in vals)
    neg = any(v < 0 for v in vals)
    if pos and neg:
        plus, minus = piece.split(tri.plane, tri.key, vals)
        # the halves share their facet on the plane: one inside test serves both
        if _clearly_inside(plus, tri):
            return [_covered(plus, tri), _covered(minus, tri)]
        if not _overlaps_triangle(plus, tri):
            return None
        return _refine_by_edges(plus, tri) + _refine_by_edges(minus, tri)
    if tri.key in piece.facets and _overlaps_triangle(piece, tri):
        return _refine_by_edges(piece, tri)
    return None


def _mark_covered(pieces, cells, insertions):
    """Mark the facets lying inside the union of the batch's triangles on their plane.

    Done once per batch, after all splits: with the edges shared by coplanar triangles left
    unsplit, only the union of a batch's triangles (not each triangle) bounds the facets.
    """
    by_plane = {}
    for tri, cell in insertions:
        by_plane.setdefault((tri.key, cell), []).append(list(tri.tri2d))
    out = []
    for pc, cell in zip(pieces, cells, strict=True):
        for key, facet in pc.facets.items():
            tris = by_plane.get((key, cell))
            if tris is None or facet.covered:
                continue
            c = centroid(pc.facet2d(key))
            if any(inside_closed(t, c) for t in tris):
                pc = pc.with_facet(key, Facet(facet.side, True))
        out.append(pc)
    return out


@dataclass(frozen=True)
class TetCells:
    """The material cells of one tetrahedron.

    Attributes
    ----------
    pieces : tuple of ConvexPiece
        Exact convex partition of the tetrahedron.
    piece_cell : tuple of int
        Cell of each piece; cells are numbered 0..n_cells-1 in order of first piece.
    cell_material : tuple of bool
        Whether each cell is material (False for cells removed by carving).
    cell_origin : tuple of int
        Cell of the previous state that each cell came from.
    """

    pieces: tuple
    piece_cell: tuple
    cell_material: tuple
    cell_origin: tuple

    @property
    def n_cells(self) -> int:
        return len(self.cell_material)

    def material_cells(self) -> list[int]:
        return [c for c, m in enumerate(self.cell_material) if m]

    def cell_pieces(self, cell: int) -> list[ConvexPiece]:
        return [p for p, c in zip(self.pieces, self.piece_cell, strict=True) if c == cell]

    @cached_property
    def cell_volumes(self) -> tuple[Fraction, ...]:
        """Exact volume of each cell (computed once per state)."""
        vol = [Fraction(0)] * self.n_cells
        for p, c in zip(self.pieces, self.piece_cell, strict=True):
            vol[c] += p.volume()
        return tuple(vol)


def initial_cells(piece: ConvexPiece) -> TetCells:
    """An uncut tetrahedron: one piece, one material cell."""
    return TetCells((piece,), (0,), (True,), (0,))


def _candidates(lo, hi, tri: CutTriangle) -> np.ndarray:
    """Pieces whose bounding box meets the triangle's and straddles or touches its plane.

    A float filter only: the plane test keeps a piece unless its whole box is on one side by a
    margin far above the rounding error of the evaluation, so no contact is ever missed.
    """
    near = np.flatnonzero(np.all(lo <= tri.hi, axis=1) & np.all(hi >= tri.lo, axis=1))
    if len(near) == 0:
        return near
    n, d = tri.normal, tri.offset
    a, b = lo[near] * n, hi[near] * n
    vmin = d + np.minimum(a, b).sum(axis=1)
    vmax = d + np.maximum(a, b).sum(axis=1)
    scale = abs(d) + np.maximum(np.abs(a), np.abs(b)).sum(axis=1)
    margin = 1e-9 * scale
    return near[(vmin <= margin) & (vmax >= -margin)]


def refine_cells(state: TetCells, insertions: list[tuple[CutTriangle, int]]) -> TetCells | None:
    """Insert triangles, each into one cell of ``state``, and recompute the cells.

    Returns None when no piece was touched (the state is unchanged).
    """
    from .components import material_cells

    pieces = list(state.pieces)
    cells = list(state.piece_cell)
    lo = np.array([p.lo for p in pieces])
    hi = np.array([p.hi for p in pieces])
    touched = False
    for tri, cell in insertions:
        if not state.cell_material[cell]:
            continue
        replaced = {}
        # the vectorised filter pays only when there are many pieces
        cand = _candidates(lo, hi, tri) if len(pieces) > 8 else range(len(pieces))
        for i in cand:
            if cells[i] == cell:
                out = insert_triangle(pieces[i], tri)
                if out is not None:
                    replaced[i] = out
        if not replaced:
            continue
        touched = True
        new_pieces, new_cells = [], []
        for i, (pc, c) in enumerate(zip(pieces, cells, strict=True)):
            out = replaced.get(i)
            if out is None:
                new_pieces.append(pc)
                new_cells.append(c)
            else:
                new_pieces.extend(out)
                new_cells.extend([c] * len(out))
        pieces, cells = new_pieces, new_cells
        lo = np.array([p.lo for p in pieces])
        hi = np.array([p.hi for p in pieces])
    if not touched:
        return None
    pieces = _mark_covered(pieces, cells, insertions)
    labels, origin = material_cells(pieces, cells)
    material = tuple(state.cell_material[o] for o in origin)
    return TetCells(tuple(pieces), tuple(labels), material, tuple(origin))
