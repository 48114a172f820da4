"""Material-component finder: connected components of the pieces of one tetrahedron.

Two pieces of the same previous cell are connected when they lie on opposite sides of a common
plane, their facets there overlap with positive area, and no cutting triangle covers the shared
part (coverage is recorded per facet and is the same on both sides). Components are found with
union-find; the result is exact and independent of piece order.
"""

from __future__ import annotations

from collections import defaultdict

from ..geometry.planar import convex_overlap


def find(parent: list, i: int) -> int:
    """The root of ``i`` in the union-find forest ``parent`` (halving the path on the way)."""
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def cell_labels(parent: list, old_cells) -> tuple[list[int], list[int]]:
    """``(labels, origin)`` of the components of the forest ``parent``: each element's new
    cell, numbered in order of first appearance, and the old cell of each new cell."""
    labels, origin, seen = [], [], {}
    for i in range(len(parent)):
        r = find(parent, i)
        if r not in seen:
            seen[r] = len(origin)
            origin.append(old_cells[i])
        labels.append(seen[r])
    return labels, origin


def material_cells(pieces, old_cells) -> tuple[list[int], list[int]]:
    """Label pieces by connected material cell.

    Parameters
    ----------
    pieces : list of ConvexPiece
    old_cells : list of int
        Cell of each piece before the refinement; pieces of different old cells never join.

    Returns
    -------
    labels : list of int
        New cell of each piece, numbered in order of first appearance.
    origin : list of int
        Old cell of each new cell.
    """
    n = len(pieces)
    parent = list(range(n))
    by_plane = defaultdict(list)
    for i, pc in enumerate(pieces):
        for key, facet in pc.facets.items():
            by_plane[key, old_cells[i]].append((i, facet))
    for (key, _), entries in by_plane.items():
        pos = [(i, f) for i, f in entries if f.side > 0 and not f.covered]
        neg = [(i, f) for i, f in entries if f.side < 0 and not f.covered]
        if not pos or not neg:
            continue
        rings = {i: pieces[i].facet_polygon(key) for i, _ in pos + neg}

        for i, _ in pos:
            for j, _ in neg:
                if find(parent, i) == find(parent, j) or pieces[i].box_apart(pieces[j]):
                    continue
                if set(pieces[i].verts[k] for k in rings[i]) == set(
                        pieces[j].verts[k] for k in rings[j]) or convex_overlap(
                        pieces[i].facet2d(key), pieces[j].facet2d(key)):
                    parent[find(parent, i)] = find(parent, j)
    return cell_labels(parent, old_cells)
