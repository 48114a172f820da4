"""Material contiguity across tetrahedron faces (paper section 3.4) and node collapse."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..geometry.planar import convex_overlap, projection, to2d


def face_facets(state, key) -> list[tuple[int, list, tuple, bool]]:
    """Material facets of a state on a face plane: (cell, polygon2d, bbox, covered)."""
    proj = projection(key)
    out = []
    for pc, cell in zip(state.pieces, state.piece_cell, strict=True):
        facet = pc.facets.get(key)
        if facet is None or not state.cell_material[cell]:
            continue
        poly = [to2d(pc.verts[i], proj) for i in pc.facet_polygon(key)]
        out.append((cell, poly, pc.bbox(), facet.covered))
    return out


def contiguous_cells(state1, state2, key) -> set[tuple[int, int]]:
    """Pairs (cell of 1, cell of 2) of material cells sharing an uncovered polygon on a face."""
    f1, f2 = face_facets(state1, key), face_facets(state2, key)
    pairs = set()
    for c1, p1, (lo1, hi1), cov1 in f1:
        if cov1:
            continue
        for c2, p2, (lo2, hi2), cov2 in f2:
            if cov2 or (c1, c2) in pairs:
                continue
            if (lo1 > hi2).any() or (lo2 > hi1).any():
                continue
            if convex_overlap(p1, p2):
                pairs.add((c1, c2))
    return pairs


def collapse_nodes(n_copies: int, pair_a: np.ndarray, pair_b: np.ndarray,
                   local_a: np.ndarray, local_b: np.ndarray) -> np.ndarray:
    """Union-find of (copy, local vertex) over glued copy pairs.

    ``pair_a[k]`` and ``pair_b[k]`` are glued copies; ``local_a[k], local_b[k]`` (3 each) are the
    local indices of their three shared vertices. Returns the node of every (copy, local vertex)
    as an (n_copies, 4) array, nodes numbered in order of first appearance.
    """
    n = 4 * n_copies
    if len(pair_a):
        rows = (4 * pair_a[:, None] + local_a).ravel()
        cols = (4 * pair_b[:, None] + local_b).ravel()
    else:
        rows = cols = np.zeros(0, dtype=np.int64)
    g = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(g, directed=False)
    return labels.reshape(n_copies, 4)


def copy_pieces(n_copies: int, pair_a: np.ndarray, pair_b: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected pieces of the simulation mesh from the glued copy pairs."""
    g = sp.coo_matrix((np.ones(len(pair_a)), (pair_a, pair_b)), shape=(n_copies, n_copies))
    return connected_components(g, directed=False)
