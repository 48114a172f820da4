"""Material contiguity across shared triangle edges (2D), decided exactly.

Copies of two neighbouring triangles are glued when their material edges on the common mesh
edge overlap with positive length outside covered (cut) parts: the 1D counterpart of the
polygon overlap test on a common tetrahedron face. Overlaps are found by one sweep along the
edge in exact ranks (:func:`~cutfem.geometry.polygon.ranks_along`).
"""

from __future__ import annotations

from ..geometry.polygon import ranks_along


def edge_facets(state, key) -> list[tuple[int, tuple, tuple, bool]]:
    """Material edges of a state on a line: ``(cell, p, q, covered)`` with the edge's ends."""
    out = []
    for pc, cell in zip(state.pieces, state.piece_cell, strict=True):
        facet = pc.facet(key)
        if facet is None or not state.cell_material[cell]:
            continue
        p, q = pc.edge(key)
        out.append((cell, p, q, facet.covered))
    return out


def uncovered_cells(state, key) -> set[int]:
    """Material cells with an uncovered edge on a mesh edge (glued to an uncut neighbour,
    whose single piece spans the whole edge)."""
    return {c for c, _, _, cov in edge_facets(state, key) if not cov}


def overlapping_pairs(side1: list, side2: list) -> set[tuple]:
    """Pairs (label of 1, label of 2) of intervals ``(label, lo, hi)`` that overlap with
    positive length (one sweep over the sorted ends)."""
    events = sorted([(lo, hi, 0, c) for c, lo, hi in side1] + [(lo, hi, 1, c) for c, lo, hi in
                                                              side2])
    open_ = ([], [])
    pairs = set()
    for lo, hi, s, c in events:
        open_ = tuple([(h, x) for h, x in o if h > lo] for o in open_)
        for _, other in open_[1 - s]:
            pairs.add((c, other) if s == 0 else (other, c))
        open_[s].append((hi, c))
    return pairs


def contiguous_cells(state1, state2, key) -> set[tuple[int, int]]:
    """Pairs (cell of 1, cell of 2) of material cells sharing an uncovered stretch of an edge."""
    side1 = [(c, p, q) for c, p, q, cov in edge_facets(state1, key) if not cov]
    side2 = [(c, p, q) for c, p, q, cov in edge_facets(state2, key) if not cov]
    if not side1 or not side2:
        return set()
    ranks = ranks_along(key, [x for _, p, q in side1 + side2 for x in (p, q)])

    def intervals(side):
        return [(c, *sorted((ranks[p], ranks[q]))) for c, p, q in side]

    return overlapping_pairs(intervals(side1), intervals(side2))
