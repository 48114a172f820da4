"""Material contiguity across tetrahedron faces (paper section 3.4) and connected pieces.

Two paths, with the same answers: states held flat (the compiled kernel's) are glued by the
kernel on plane ids (:func:`cutfem.cutting.compiled.face_pairs`: identical facets by their
vertices' defining planes, the others by a separating axis test with certified signs); the
others here, from exact vertices. With ``CUTFEM_KERNEL=check`` both run on flat states and
:class:`~cutfem.cutting.kernels.KernelMismatch` is raised where they differ.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..geometry.planar import convex_overlap
from .kernels import KernelMismatch, kernel_name


def face_facets(state, key) -> list[tuple[int, list, tuple, bool]]:
    """Material facets of a state on a face plane: (cell, polygon2d, bbox, covered)."""
    out = []
    for pc, cell in zip(state.pieces, state.piece_cell, strict=True):
        facet = pc.facets.get(key)
        if facet is None or not state.cell_material[cell]:
            continue
        out.append((cell, pc.facet2d(key), pc.bbox(), facet.covered))
    return out


def _open_facets(state, key) -> list[tuple[int, int, frozenset]]:
    """``(piece, cell, exact vertices)`` of the uncovered material facets on a face."""
    return [(n, c, verts) for n, c, covered, verts in state.face_facets(key)
            if state.cell_material[c] and not covered]


def _single_cell(state, key) -> int | None:
    """The one material cell covering a whole face, if the face holds no cut and no void."""
    cell = None
    for c, covered in state.facets_on(key):
        if covered or not state.cell_material[c] or (cell is not None and c != cell):
            return None
        cell = c
    return cell


def _compiled(state1, state2, key, traces=()):
    """The kernel's answer for flat states (None where a state is not held flat)."""
    flats = [None if st is None else st.flat for st in (state1, state2)]
    if any(st is not None and f is None for st, f in zip((state1, state2), flats, strict=True)):
        return None
    from .compiled import face_pairs

    return face_pairs(flats[0], flats[1], key, None if state1 is None else state1.cell_material,
                      None if state2 is None else state2.cell_material, traces)


def _checked(fast, ref, key):
    if fast is not None and fast != ref:
        raise KernelMismatch(f"glue across the face on plane {key}: compiled {sorted(fast)}, "
                             f"reference {sorted(ref)}")
    return ref


def uncovered_cells(state, key) -> set[int]:
    """Material cells with an uncovered facet on a face (glued to an uncut neighbour, whose
    single piece covers the whole face)."""
    fast = _compiled(state, None, key)
    if fast is not None and kernel_name() != "check":
        return fast
    return _checked(fast, {c for c, covered in state.facets_on(key)
                           if state.cell_material[c] and not covered}, key)


def contiguous_cells(state1, state2, key, traces=()) -> set[tuple[int, int]]:
    """Pairs (cell of 1, cell of 2) of material cells sharing an uncovered polygon on a face.

    ``traces``: pairs of plane keys with the same trace on the face (the faces of the two
    tetrahedra through each of its edges, :meth:`RestTopology.face_traces`); optional, they
    spare the compiled path exact signs.
    """
    fast = _compiled(state1, state2, key, traces)
    if fast is not None and kernel_name() != "check":
        return fast
    return _checked(fast, _contiguous_exact(state1, state2, key), key)


def _contiguous_exact(state1, state2, key) -> set[tuple[int, int]]:
    """:func:`contiguous_cells` from exact vertices and polygons (the reference)."""
    c1, c2 = _single_cell(state1, key), _single_cell(state2, key)
    if c1 is not None and c2 is not None:
        return {(c1, c2)}   # the pieces of each side tile the face: they overlap
    pairs = set()
    side2 = _open_facets(state2, key)
    by_vertices = {}
    for _, c2, v2 in side2:
        by_vertices.setdefault(v2, set()).add(c2)
    for n1, c1, v1 in _open_facets(state1, key):
        same = by_vertices.get(v1)
        if same is not None:
            # an identical facet (the usual case: both sides split by the same planes) overlaps,
            # and no other: the facets of one side have disjoint interiors
            pairs.update((c1, c2) for c2 in same)
            continue
        p1 = state1.pieces[n1]
        for n2, c2, _ in side2:
            if (c1, c2) in pairs:
                continue
            p2 = state2.pieces[n2]
            if p1.box_apart(p2):
                continue
            if convex_overlap(p1.facet2d(key), p2.facet2d(key)):
                pairs.add((c1, c2))
    return pairs


def graph_components(n: int, a: np.ndarray, b: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of the undirected graph on ``n`` vertices with edges ``a[k] - b[k]``.

    One direction per edge in CSR form: weak connectivity is the undirected one, and this skips
    scipy's duplicate summing of a COO graph.
    """
    order = np.argsort(a, kind="stable")
    indptr = np.searchsorted(a[order], np.arange(n + 1))
    g = sp.csr_matrix((np.ones(len(order), dtype=np.int8), b[order], indptr), shape=(n, n))
    return connected_components(g, directed=True, connection="weak")


def copy_pieces(n_copies: int, pair_a: np.ndarray, pair_b: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected pieces of the simulation mesh from the glued copy pairs."""
    return graph_components(n_copies, pair_a, pair_b)
