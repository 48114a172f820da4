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

from fractions import Fraction

import numpy as np

from ..geometry.planar import centroid, inside_closed, projection, to2d
from ..geometry.polyhedron import ConvexPiece, Facet, evaluate
from .cell_partition import CellPartition
from .components import material_cells
from .triangle import CutTriangle, float_plane


def _clearly_inside(piece: ConvexPiece, tri: CutTriangle) -> bool:
    """Float filter: is the piece's facet on the triangle's plane clearly inside the triangle,
    on the positive side of every splitting edge plane and of every prism plane?"""
    verts = [piece.fverts[i] for i in piece.facet_vertices(tri.key)]
    for a, b, c, d in tri.fsplits + tri.fedges:
        # the margin is far above the rounding error of the evaluation (see _clearly_below)
        for x, y, z in verts:
            if a * x + b * y + c * z + d <= 1e-9 * (abs(a * x) + abs(b * y) + abs(c * z)
                                                    + abs(d)) + 1e-300:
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
    return any(_clearly_below(plane, piece.fverts) for plane in tri.fedges)


def _clearly_below(plane: tuple, points) -> bool:
    """Float filter: is every rounded point clearly on the negative side of a float plane?

    The margin, 1e-9 of the terms' magnitudes, is far above the rounding error of the
    evaluation; the 1e-300 covers underflow.
    """
    a, b, c, d = plane
    return all(a * x + b * y + c * z + d < -1e-9 * (abs(a * x) + abs(b * y) + abs(c * z)
                                                    + abs(d)) - 1e-300 for x, y, z in points)


def _margin(a: float, b: float, c: float, d: float, big: float) -> float:
    """A bound far above the rounding error of a float plane at points with coordinates up
    to ``big`` in magnitude (the 1e-300 covers underflow)."""
    return 1e-9 * ((abs(a) + abs(b) + abs(c)) * big + abs(d)) + 1e-300


def _section_side(piece: ConvexPiece, vals: list, tri: CutTriangle) -> int:
    """Float filter: is the piece's section by the triangle's plane clearly outside one prism
    plane (-1: it misses the triangle), clearly inside all of them (1: it overlaps the
    triangle with positive area; 2: the piece's whole box is also clearly inside every
    splitting edge plane, so the facet on the plane is covered, as :func:`_clearly_inside`
    would find), or neither (0)?

    ``vals`` are the exact plane values at the vertices. The section is the convex hull of
    the vertices on the plane and of the crossings of every segment between vertices on
    opposite sides; a crossing is interpolated in float with ``t = f_i / (f_i - f_j)``, which
    has no cancellation since ``f_i`` and ``f_j`` have opposite signs. The section (or the
    facet on the plane, when the plane does not cross the piece) has positive area.
    """
    # interpolation errors scale with the coordinates, not with the point: margins from the
    # largest coordinate of the piece
    (lx, ly, lz), (hx, hy, hz) = piece.lo, piece.hi
    big = max(abs(lx), abs(ly), abs(lz), abs(hx), abs(hy), abs(hz))
    # the common case of a piece small against the triangle: its box is inside the prism
    # and inside every splitting edge plane, so the facet(s) on the plane will be covered
    if all(d + min(a * lx, a * hx) + min(b * ly, b * hy) + min(c * lz, c * hz)
           > _margin(a, b, c, d, big) for a, b, c, d in tri.fbounds):
        return 2
    fv, verts = piece.fverts, piece.verts
    pos = [i for i, v in enumerate(vals) if v > 0]
    neg = [i for i, v in enumerate(vals) if v < 0]
    pts = [fv[i] for i, v in enumerate(vals) if v == 0]
    for i in pos:
        (xi, yi, zi), vi, wi = fv[i], vals[i], verts[i][3]
        for j in neg:
            # t = f_i / (f_i - f_j) with f = value / W, as one correctly rounded integer
            # ratio in (0, 1): no overflow whatever the magnitudes
            a = vi * verts[j][3]
            t = a / (a - vals[j] * wi)
            xj, yj, zj = fv[j]
            pts.append((xi + t * (xj - xi), yi + t * (yj - yi), zi + t * (zj - zi)))
    inside = True
    for a, b, c, d in tri.fedges:
        margin = _margin(a, b, c, d, big)
        # all() and not max(), so that a NaN decides nothing
        values = [a * x + b * y + c * z + d for x, y, z in pts]
        if all(v < -margin for v in values):
            return -1
        inside = inside and all(v > margin for v in values)
    return 1 if inside else 0


def _triangle_clearly_outside(piece: ConvexPiece, tri: CutTriangle) -> bool:
    """Float filter: is the triangle clearly outside one facet plane of the piece?

    The dual of :func:`_outside_prism`: with both, a section and a triangle that are apart in
    the plane are told apart by one of their edges (the separating axis theorem in 2D).
    """
    for key, facet in piece.facets.items():
        if key == tri.key:
            continue
        plane = float_plane(key)
        if facet.side < 0:
            plane = tuple(-v for v in plane)
        if _clearly_below(plane, tri.fverts):
            return True
    return False


def _beyond_an_edge_plane(piece: ConvexPiece, tri: CutTriangle) -> bool:
    """Does the piece have a facet on one of the triangle's splitting edge planes, on the side
    away from the triangle? (Exact, by plane keys: the common case of a piece made by a
    neighbouring triangle, whose plane is the edge plane of the edge the two share.)"""
    facets = piece.facets
    for edge in tri.edge_planes:
        if edge is not None:
            facet = facets.get(edge[1])
            if facet is not None and edge[1] != tri.key and (
                    facet.side if edge[0] == edge[1] else -facet.side) < 0:
                return True
    return False


def _apart(piece: ConvexPiece, vals: list, tri: CutTriangle) -> bool:
    """Exact: do the piece's section by the triangle's plane and the triangle have no overlap
    of positive area? (What :func:`~cutfem.geometry.planar.convex_overlap` of the split
    piece's facet and the triangle would deny, without making the split.)

    The separating axis theorem over the edge lines of both polygons, taken in 3D: the
    triangle's edge lines are the traces of its ``prism`` planes, the section's are traces of
    the piece's facet planes. ``vals`` are the plane's values at the vertices; the section is
    the hull of the vertices on the plane and of the points ``v_i * b - v_j * a`` where the
    segment from vertex ``a`` (``v_i > 0``) to ``b`` (``v_j < 0``) crosses it, so a prism
    plane's value there is ``v_i * E(b) - v_j * E(a)``, with no new vertex made.
    """
    on = [i for i, v in enumerate(vals) if v == 0]
    pos = [i for i, v in enumerate(vals) if v > 0]
    neg = [i for i, v in enumerate(vals) if v < 0]
    verts = piece.verts
    for plane in tri.prism:
        e = [evaluate(plane, h) for h in verts]
        if all(e[i] <= 0 for i in on) and all(vals[i] * e[j] <= vals[j] * e[i]
                                              for i in pos for j in neg):
            return True
    for key, facet in piece.facets.items():
        if key != tri.key and all(facet.side * evaluate(key, h) <= 0 for h in tri.verts):
            return True
    return False


def insert_triangle(piece: ConvexPiece, tri: CutTriangle) -> list[ConvexPiece] | None:
    """Refine one piece by one triangle; None when the triangle does not touch it in 2D."""
    if _beyond_an_edge_plane(piece, tri) or _outside_prism(piece, tri):
        return None
    vals = [evaluate(tri.plane, v) for v in piece.verts]
    pos = any(v > 0 for v in vals)
    neg = any(v < 0 for v in vals)
    crossed = pos and neg
    if not crossed and tri.key not in piece.facets:
        return None                               # the plane does not meet the piece in 2D
    # does the section (or the facet on the plane) miss the triangle? Decided before any
    # split: floats first, the exact test only where they cannot tell
    side = _section_side(piece, vals, tri)
    if side < 0 or side == 0 and (_triangle_clearly_outside(piece, tri)
                                  or _apart(piece, vals, tri)):
        return None
    if not crossed:
        return [_covered(piece, tri)] if side == 2 else _refine_by_edges(piece, tri)
    plus, minus = piece.split(tri.plane, tri.key, vals)
    # the halves share their facet on the plane: one inside test serves both
    if side == 2 or _clearly_inside(plus, tri):
        return [_covered(plus, tri), _covered(minus, tri)]
    return _refine_by_edges(plus, tri) + _refine_by_edges(minus, tri)


def _mark_covered(pieces, cells, insertions):
    """Mark the facets lying inside the union of the batch's triangles on their plane.

    Done once per batch, after all splits: with the edges shared by coplanar triangles left
    unsplit, only the union of a batch's triangles (not each triangle) bounds the facets. A
    plane holding one polygon with every edge split needs nothing more: each of its facets is
    then wholly inside the polygon, and marked by :func:`_refine_by_edges`, or wholly outside.
    """
    by_plane = {}
    for tri, cell in insertions:
        by_plane.setdefault((tri.key, cell), []).append(tri)
    by_plane = {k: [list(t.tri2d) for t in tris] for k, tris in by_plane.items()
                if len(tris) > 1 or None in tris[0].edge_planes}
    if not by_plane:
        return pieces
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


class TetCells(CellPartition):
    """The material cells of one tetrahedron (immutable).

    Held as pieces (:class:`ConvexPiece` objects: the reference path, state files of format 1)
    or as a flat state (:class:`~cutfem.cutting.flat.FlatState`: the compiled kernel); each form
    is made from the other when something asks for it.

    The attributes of :class:`~cutfem.cutting.cell_partition.CellPartition`, the pieces
    :class:`~cutfem.geometry.polyhedron.ConvexPiece` objects.
    """

    def __init__(self, pieces, piece_cell, cell_material, cell_origin, *, flat=None,
                 volume_floats=None):
        self._pieces = None if pieces is None else tuple(pieces)
        self._piece_cell = None if piece_cell is None else tuple(piece_cell)
        self.cell_material = tuple(cell_material)
        self.cell_origin = tuple(cell_origin)
        self._flat = flat
        self._floats = None if volume_floats is None else tuple(volume_floats)
        self._floats_done = False

    @classmethod
    def from_flat(cls, flat, cell_material, cell_origin, volume_floats=None) -> TetCells:
        """Cells held as a flat state; ``volume_floats`` the cells' volumes rounded to nearest
        (NaN where they are to be computed exactly)."""
        return cls(None, None, cell_material, cell_origin, flat=flat, volume_floats=volume_floats)

    @property
    def pieces(self) -> tuple:
        if self._pieces is None:
            self._pieces = self._flat.pieces()
        return self._pieces

    @property
    def piece_cell(self) -> tuple:
        if self._piece_cell is None:
            self._piece_cell = self._flat.piece_cell()
        return self._piece_cell

    @property
    def n_pieces(self) -> int:
        return len(self._pieces) if self._pieces is not None else self._flat.n_pieces

    @property
    def flat(self):
        """The cells' flat state when they are held as one (else None)."""
        return self._flat

    def flat_state(self, table):
        """The cells' flat state, in plane ids of ``table`` (laid out from the pieces the first
        time when they are held as pieces)."""
        if self._flat is None or self._flat.table is not table:
            from .flat import layout

            self._flat = layout(self.pieces, self.piece_cell, table)
        return self._flat

    def facets_on(self, key) -> list[tuple[int, bool]]:
        """``(cell, covered)`` of every piece with a facet on the plane ``key`` (a flat state
        answers from its arrays, without making pieces)."""
        if self._flat is not None:
            return self._flat.facets_on(key)
        return [(c, pc.facets[key].covered) for pc, c in zip(self.pieces, self.piece_cell,
                                                               strict=True) if key in pc.facets]

    def face_facets(self, key) -> list[tuple[int, int, bool, frozenset]]:
        """``(piece, cell, covered, exact vertices)`` of every facet on the plane ``key``, in
        piece order (a flat state makes only these vertices exact, no pieces)."""
        if self._pieces is None:
            return self._flat.face_facets(key)
        return [(n, c, pc.facets[key].covered,
                 frozenset(pc.verts[k] for k in pc.facet_vertices(key)))
                for n, (pc, c) in enumerate(zip(self.pieces, self.piece_cell, strict=True))
                if key in pc.facets]

    def _with_flags(self, material: tuple, origin: tuple) -> TetCells:
        return TetCells(self._pieces, self._piece_cell, material, origin, flat=self._flat,
                        volume_floats=self._floats)

    @staticmethod
    def _piece_measure(piece: ConvexPiece) -> Fraction:
        return piece.volume()

    @property
    def volume_floats(self) -> tuple[float, ...]:
        """The volume of each cell, the exact value rounded to nearest."""
        if not self._floats_done:
            # once per state: a scan per call made reading every cell's volume quadratic
            if self._floats is None or any(v != v for v in self._floats):
                exact = self.cell_volumes
                self._floats = tuple(float(exact[c]) if self._floats is None or v != v else v
                                     for c, v in enumerate(self._floats or exact))
            self._floats_done = True
        return self._floats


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
    margin = 1e-9 * scale + 1e-300          # the 1e-300 covers underflow
    return near[(vmin <= margin) & (vmax >= -margin)]


def refine_cells(state: TetCells, insertions: list[tuple[CutTriangle, int]]) -> TetCells | None:
    """Insert triangles, each into one cell of ``state``, and recompute the cells, in
    pure-Python exact arithmetic (the reference path; the compiled kernel,
    :func:`cutfem.cutting.compiled.refine_batch`, gives identical states).

    Returns None when no piece was touched (the state is unchanged).
    """
    got = _refine_pieces_reference(state, insertions)
    if got is None:
        return None
    return _cells_of(state, got[0], got[1], insertions)


def _cells_of(state: TetCells, pieces: list, cells: list, insertions) -> TetCells:
    """The state made of refined pieces (each with its old cell): coverage by the union of
    the batch, then the material components."""
    pieces = _mark_covered(pieces, cells, insertions)
    labels, origin = material_cells(pieces, cells)
    material = tuple(state.cell_material[o] for o in origin)
    return TetCells(tuple(pieces), tuple(labels), material, tuple(origin))


def _refine_pieces_reference(state: TetCells, insertions) -> tuple[list, list] | None:
    """The refined pieces and their old cells, in pure-Python exact arithmetic (None when no
    piece was touched)."""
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
    return pieces, cells


def holds_cut(st: TetCells) -> bool:
    """Whether a tetrahedron's cells hold a cut (split, or with a cut on a face): read from the
    flat state's piece count and facet coverage flags when the cells are held as one (no piece
    is made), else from the pieces."""
    flat = st.flat
    if flat is not None and FLAT_HOLDS_CUT:
        a = flat.arrays()
        return a.npc > 1 or bool(a.FA[:, 2].any())
    return len(st.pieces) > 1 or any(f.covered for pc in st.pieces for f in pc.facets.values())


#: Answer :func:`holds_cut` from the flat arrays (False: always from the pieces; the tests
#: compare the two).
FLAT_HOLDS_CUT = True
