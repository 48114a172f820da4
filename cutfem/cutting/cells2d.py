"""Per-triangle subdivision in 2D: convex polygons refined by cutting segments, and the material
cells they form.

The 2D twin of :mod:`cutfem.cutting.cells` and :mod:`cutfem.cutting.components`. Each cut
triangle holds an exact partition of itself into convex polygons. A segment splits the
polygons it overlaps (with positive length) by its whole line, and then, where an edge on that
line reaches past an end of the segment, by the end's bounding line, so that every edge on the
line is wholly inside the segment (a *covered* edge: a cut) or wholly outside it. Splitting by
the whole line is what makes the cells independent of the order in which segments arrive.

Material cells are the connected components of the polygons of one previous cell, two polygons
being connected when they lie on opposite sides of a common line and their edges there overlap
with positive length outside covered parts.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..geometry.polygon import ConvexPolygon, ranks_along, value
from ..geometry.polyhedron import Facet
from .cell_partition import CellPartition
from .components import cell_labels, find
from .glue2d import overlapping_pairs
from .segments import CutSegment


@dataclass(frozen=True)
class TriCells(CellPartition):
    """The material cells of one triangle (the 2D counterpart of ``TetCells``).

    The attributes of :class:`~cutfem.cutting.cell_partition.CellPartition`, the pieces
    :class:`~cutfem.geometry.polygon.ConvexPolygon` objects.
    """

    pieces: tuple
    piece_cell: tuple
    cell_material: tuple
    cell_origin: tuple

    def _with_flags(self, material: tuple, origin: tuple) -> TriCells:
        return TriCells(self.pieces, self.piece_cell, material, origin)

    @staticmethod
    def _piece_measure(piece: ConvexPolygon) -> Fraction:
        return piece.area()

    @property
    def volume_floats(self) -> tuple[float, ...]:
        """The area of each cell, the exact value rounded to nearest (what the 3D cells give
        the embedded mesh, :attr:`cutfem.cutting.cells.TetCells.volume_floats`)."""
        return tuple(float(a) for a in self.cell_volumes)


def initial_cells(piece: ConvexPolygon) -> TriCells:
    """An uncut triangle: one piece, one material cell."""
    return TriCells((piece,), (0,), (True,), (0,))


def _chord_values(piece: ConvexPolygon, line_values: tuple, lines: tuple) -> list[tuple]:
    """Values of ``lines`` at the two ends of the piece's section by a line (the line crosses
    the piece or holds one of its edges), from :meth:`ConvexPolygon.line_values` of that line.

    An end is a vertex on the line or the crossing ``|v_p| q + |v_q| p`` of an edge ``pq``
    whose ends are on opposite sides, so a line's value there is ``|v_p| E(q) + |v_q| E(p)``:
    no new point is made."""
    vals, meets, _ = line_values
    verts = piece.verts
    n = len(verts)
    ends = []
    for i, is_vertex in meets:
        if is_vertex:
            ends.append(tuple(value(e, verts[i]) for e in lines))
        else:
            j = (i + 1) % n
            p, q, vi, vj = verts[i], verts[j], abs(vals[i]), abs(vals[j])
            ends.append(tuple(vi * value(e, q) + vj * value(e, p) for e in lines))
    return ends


def _covered(piece: ConvexPolygon, key) -> ConvexPolygon:
    facet = piece.facet(key)
    return piece if facet.covered else piece.with_facet(key, Facet(facet.side, True))


def _bound_by_ends(piece: ConvexPolygon, seg: CutSegment) -> list[ConvexPolygon]:
    """Split a piece with an edge on the segment's line at the segment's ends, then mark the
    edges that lie within the segment covered.

    An end line passes through the segment's end and is positive towards the segment, so an
    edge on the segment's line reaches past the end exactly when its ends have values of
    opposite signs, and lies within the segment when no value is negative.
    """
    stack = [piece]
    for line, key in seg.ends:
        nxt = []
        for pc in stack:
            p, q = pc.edge(seg.key)
            vp, vq = value(line, p), value(line, q)
            if (vp > 0 > vq) or (vp < 0 < vq):
                nxt.extend(h for h in pc.split(line, key) if h is not None)
            else:
                nxt.append(pc)
        stack = nxt
    out = []
    for pc in stack:
        p, q = pc.edge(seg.key)
        inside = all(value(line, x) >= 0 for line, _ in seg.ends for x in (p, q))
        out.append(_covered(pc, seg.key) if inside else pc)
    return out


def _box_sides(piece: ConvexPolygon, seg: CutSegment) -> bool | None:
    """Float filter on the piece's box: None when it is clearly off the segment's line or
    clearly beyond one of its ends (the segment misses the piece), True when it is clearly
    between the two end lines (whatever the section, it lies within the segment), else False.

    The margin, 1e-9 of the terms' magnitudes over the box, is far above the rounding of the
    float coefficients and of the evaluation; the 1e-300 covers underflow.
    """
    (lx, ly), (hx, hy) = piece.lo, piece.hi
    big = max(abs(lx), abs(ly), abs(hx), abs(hy))
    a, b, c = seg.fline
    m = 1e-9 * ((abs(a) + abs(b)) * big + abs(c)) + 1e-300
    if (c + min(a * lx, a * hx) + min(b * ly, b * hy) > m
            or c + max(a * lx, a * hx) + max(b * ly, b * hy) < -m):
        return None
    between = True
    for a, b, c in seg.fends:
        m = 1e-9 * ((abs(a) + abs(b)) * big + abs(c)) + 1e-300
        if c + max(a * lx, a * hx) + max(b * ly, b * hy) < -m:
            return None
        between = between and c + min(a * lx, a * hx) + min(b * ly, b * hy) > m
    return between


def insert_segment(piece: ConvexPolygon, seg: CutSegment) -> list[ConvexPolygon] | None:
    """Refine one piece by one segment; None when the segment does not overlap it with
    positive length."""
    if (piece.lo[0] > seg.hi[0] or piece.lo[1] > seg.hi[1] or seg.lo[0] > piece.hi[0]
            or seg.lo[1] > piece.hi[1]):
        return None
    side = _box_sides(piece, seg)
    if side is None:
        return None
    key = seg.key
    lv = piece.line_values(key)
    crossed = lv[2]
    if not crossed and key not in piece.lines:
        return None                               # the line meets the piece in a point or not
    if side:                                      # the box lies between the end lines
        halves = piece.split(key, key, lv) if crossed else (piece,)
        return [_covered(h, key) for h in halves]
    ends = _chord_values(piece, lv, (seg.ends[0][0], seg.ends[1][0]))
    # the section overlaps the segment with positive length when it reaches past both of the
    # segment's end lines (each positive towards the segment)
    if max(e[0] for e in ends) <= 0 or max(e[1] for e in ends) <= 0:
        return None
    halves = piece.split(key, key, lv) if crossed else (piece,)
    if min(min(e) for e in ends) >= 0:            # the section lies within the segment
        return [_covered(h, key) for h in halves]
    return [pc for h in halves for pc in _bound_by_ends(h, seg)]


def edge_ranks(pieces, key) -> dict:
    """Exact ranks along ``key`` of the ends of the pieces' edges on it."""
    return ranks_along(key, [x for pc in pieces for x in pc.edge(key)])


def rank_interval(ranks: dict, pc: ConvexPolygon, key) -> tuple[int, int]:
    """The piece's edge on ``key`` as an interval of ranks."""
    p, q = pc.edge(key)
    a, b = ranks[p], ranks[q]
    return (a, b) if a < b else (b, a)


def material_cells(pieces, old_cells) -> tuple[list[int], list[int]]:
    """Label pieces by connected material cell (union-find over shared, uncovered edges).

    Returns the new cell of each piece (numbered in order of first appearance) and the old cell
    of each new cell. Pieces of different old cells never join.
    """
    n = len(pieces)
    parent = list(range(n))

    by_line = defaultdict(lambda: ([], []))
    for i, pc in enumerate(pieces):
        for key, facet in zip(pc.lines, pc.sides, strict=True):
            if not facet.covered:
                by_line[key, old_cells[i]][facet.side < 0].append(i)
    for (key, _), (pos, neg) in by_line.items():
        if not pos or not neg:
            continue
        if len(pos) == 1 and len(neg) == 1:
            joined = [(pos[0], neg[0])] if _edges_overlap(pieces[pos[0]], pieces[neg[0]],
                                                          key) else []
        else:
            ranks = edge_ranks([pieces[i] for i in pos + neg], key)
            joined = overlapping_pairs(
                [(i, *rank_interval(ranks, pieces[i], key)) for i in pos],
                [(i, *rank_interval(ranks, pieces[i], key)) for i in neg])
        for i, j in joined:
            ri, rj = find(parent, i), find(parent, j)
            if ri != rj:
                parent[ri] = rj
    return cell_labels(parent, old_cells)


def _edges_overlap(a: ConvexPolygon, b: ConvexPolygon, key) -> bool:
    """Do the two pieces' edges on ``key`` overlap with positive length?"""
    ea, eb = a.edge(key), b.edge(key)
    if set(ea) == set(eb):
        return True
    ranks = ranks_along(key, ea + eb)
    lo1, hi1 = sorted(ranks[x] for x in ea)
    lo2, hi2 = sorted(ranks[x] for x in eb)
    return max(lo1, lo2) < min(hi1, hi2)


def _near(lo: np.ndarray, hi: np.ndarray, seg: CutSegment) -> np.ndarray:
    """Pieces whose (widened) boxes meet the segment's box."""
    return np.flatnonzero((lo[:, 0] <= seg.hi[0]) & (lo[:, 1] <= seg.hi[1])
                          & (hi[:, 0] >= seg.lo[0]) & (hi[:, 1] >= seg.lo[1]))


def _splice(pieces: list, cells: list, boxes, replaced: dict):
    """The piece list with each replaced piece swapped for its parts, in place of it (and the
    box arrays with it, when there are any)."""
    new_pieces, new_cells, parts_lo, parts_hi, prev = [], [], [], [], 0
    for i in sorted(replaced):
        out = replaced[i]
        new_pieces += pieces[prev:i]
        new_pieces += out
        new_cells += cells[prev:i]
        new_cells += [cells[i]] * len(out)
        if boxes is not None:
            parts_lo += [boxes[0][prev:i], np.array([p.lo for p in out])]
            parts_hi += [boxes[1][prev:i], np.array([p.hi for p in out])]
        prev = i + 1
    new_pieces += pieces[prev:]
    new_cells += cells[prev:]
    if boxes is not None:
        boxes = (np.concatenate(parts_lo + [boxes[0][prev:]]),
                 np.concatenate(parts_hi + [boxes[1][prev:]]))
    return new_pieces, new_cells, boxes


#: With more pieces than this, the pieces a segment may touch are found with array filters.
VECTOR_MIN_PIECES = 16


def refine_cells(state: TriCells, insertions: list[tuple[CutSegment, int]]) -> TriCells | None:
    """Insert segments, each into one cell of ``state``, and recompute the cells.

    Returns None when no piece was touched (the state is unchanged).
    """
    pieces = list(state.pieces)
    cells = list(state.piece_cell)
    boxes = None
    touched = False
    for seg, cell in insertions:
        if not state.cell_material[cell]:
            continue
        if len(pieces) > VECTOR_MIN_PIECES:
            if boxes is None:
                boxes = (np.array([p.lo for p in pieces]), np.array([p.hi for p in pieces]))
            cand = _near(*boxes, seg).tolist()
        else:
            cand = range(len(pieces))
        replaced = {}
        for i in cand:
            if cells[i] == cell:
                out = insert_segment(pieces[i], seg)
                if out is not None:
                    replaced[i] = out
        if not replaced:
            continue
        touched = True
        pieces, cells, boxes = _splice(pieces, cells, boxes, replaced)
    if not touched:
        return None
    labels, origin = material_cells(pieces, cells)
    material = tuple(state.cell_material[o] for o in origin)
    return TriCells(tuple(pieces), tuple(labels), material, tuple(origin))
