"""Material contiguity across tetrahedron faces (paper section 3.4) and connected pieces.

Two paths, with the same answers (:func:`glued_pairs`): states held flat (the compiled
kernel's) are glued by the kernel on plane ids (:func:`cutfem.cutting.compiled.face_pairs`:
identical facets by their vertices' defining planes, the others by a separating axis test with
certified signs); the others here, from exact vertices (:func:`face_pairs`). With
``CUTFEM_KERNEL=check`` both run on flat states and
:class:`~cutfem.cutting.kernels.KernelMismatch` is raised where they differ.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..geometry.planar import convex_overlap
from .gc_pause import collector_paused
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


def _checked(fast: set, ref: set, face: int) -> None:
    if fast != ref:
        raise KernelMismatch(f"glue across the face {face}: compiled {sorted(fast)}, "
                             f"reference {sorted(ref)}")


def uncovered_cells(state, key) -> set[int]:
    """Material cells with an uncovered facet on a face (glued to an uncut neighbour, whose
    single piece covers the whole face)."""
    return {c for c, covered in state.facets_on(key)
            if state.cell_material[c] and not covered}


def face_pairs(top, f: int, sa, sb) -> set[tuple[int, int]]:
    """Cell pairs glued across interior face ``f`` of ``top`` between the states ``sa`` and
    ``sb`` of its tetrahedra (None: uncut, one cell 0), from exact vertices."""
    if any(st is not None and not any(st.cell_material) for st in (sa, sb)):
        return set()                    # one side holds no material (carved away)
    a, b = int(top.pair_t1[f]), int(top.pair_t2[f])
    if sa is not None and sb is not None:
        return contiguous_cells(sa, sb, top.face_key(a, int(top.pair_i1[f])))
    if sa is not None:
        return {(c, 0) for c in uncovered_cells(sa, top.face_key(a, int(top.pair_i1[f])))}
    return {(0, c) for c in uncovered_cells(sb, top.face_key(b, int(top.pair_i2[f])))}


#: How :func:`glued_pairs` glues a face by the state on one side: no material on it (nothing
#: glued), uncut or flat on the mesh's plane table (the compiled kernel can), other (exact
#: vertices).
_CARVED, _FLAT, _OTHER = 0, 1, 2


def _side_kinds(top, states_a: list, states_b: list) -> tuple[np.ndarray, np.ndarray]:
    """The kind (``_CARVED``, ``_FLAT``, ``_OTHER``) of every face's state on each side, each
    distinct state classified once (a state borders up to four faces)."""
    def kind(st) -> int:
        if st is None:
            return _FLAT
        if not any(st.cell_material):
            return _CARVED
        return _FLAT if st.flat is not None and st.flat.table is top.planes else _OTHER

    kinds = {id(st): kind(st) for st in {*states_a, *states_b}}
    return (np.fromiter(map(kinds.__getitem__, map(id, states_a)), np.int8, len(states_a)),
            np.fromiter(map(kinds.__getitem__, map(id, states_b)), np.int8, len(states_b)))


def glued_pairs(top, faces: list[int], states_a: list, states_b: list) -> list[set]:
    """:func:`face_pairs` of many faces: where both sides are flat states (or uncut) of the
    mesh's plane table, decided by the compiled kernel in one call
    (:func:`cutfem.cutting.compiled.face_pairs`), and also from exact vertices, compared, with
    ``CUTFEM_KERNEL=check``; elsewhere from exact vertices."""
    with collector_paused():
        return _glued_pairs(top, faces, states_a, states_b)


def _glued_pairs(top, faces: list[int], states_a: list, states_b: list) -> list[set]:
    out: list = [None] * len(faces)
    kind_a, kind_b = _side_kinds(top, states_a, states_b)
    carved = (kind_a == _CARVED) | (kind_b == _CARVED)
    for k in np.flatnonzero(carved).tolist():
        out[k] = set()
    for k in np.flatnonzero(~carved & ((kind_a == _OTHER) | (kind_b == _OTHER))).tolist():
        out[k] = face_pairs(top, faces[k], states_a[k], states_b[k])
    fast = np.flatnonzero(~carved & (kind_a == _FLAT) & (kind_b == _FLAT)).tolist()
    if not fast:
        return out
    from .compiled import face_pairs as compiled_pairs

    sa = [states_a[k] for k in fast]
    sb = [states_b[k] for k in fast]
    both = [a is not None and b is not None for a, b in zip(sa, sb, strict=True)]
    gids, traces = top.face_planes([faces[k] for k in fast], both)
    got = compiled_pairs([None if s is None else s.flat for s in sa],
                         [None if s is None else s.flat for s in sb], gids,
                         [None if s is None else s.cell_material for s in sa],
                         [None if s is None else s.cell_material for s in sb], traces)
    check = kernel_name() == "check"
    for k, a, b, pairs in zip(fast, sa, sb, got, strict=True):
        if a is None:
            pairs = {(0, c) for c in pairs}
        elif b is None:
            pairs = {(c, 0) for c in pairs}
        if check:
            _checked(pairs, face_pairs(top, faces[k], a, b), faces[k])
        out[k] = pairs
    return out


def contiguous_cells(state1, state2, key) -> set[tuple[int, int]]:
    """Pairs (cell of 1, cell of 2) of material cells sharing an uncovered polygon on a face,
    from exact vertices and polygons (the reference of :func:`glued_pairs`)."""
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


def graph_components(n: int, a: np.ndarray, b: np.ndarray,
                     compiled: bool | None = None) -> tuple[int, np.ndarray]:
    """Connected components of the undirected graph on ``n`` vertices with edges ``a[k] - b[k]``:
    their number and each vertex's label, components numbered in the order of their least
    vertex (scipy's labelling).

    By the compiled kernel's union-find where it is built (``compiled`` None or True), else by
    scipy (``compiled=False``, the reference): the same labels.
    """
    a = np.ascontiguousarray(a, dtype=np.int64)
    b = np.ascontiguousarray(b, dtype=np.int64)
    if compiled is not False:
        mod = kernel_module()
        if mod is not None:
            labels = np.empty(n, dtype=np.int64)
            return mod.components(n, a, b, labels), labels
        if compiled:
            raise ImportError("graph_components: the compiled kernel is not built")
    # one direction per edge in CSR form: weak connectivity is the undirected one, and this
    # skips scipy's duplicate summing of a COO graph
    order = np.argsort(a, kind="stable")
    indptr = np.r_[0, np.cumsum(np.bincount(a, minlength=n))]
    g = sp.csr_matrix((np.ones(len(order), dtype=np.int8), b[order], indptr), shape=(n, n))
    return connected_components(g, directed=True, connection="weak")


def kernel_module():
    """The compiled extension module, or None where it is not built or was built from older
    sources without the mesh-topology functions (no warning here: the first cut says so)."""
    try:
        from .compiled import ckernel
        mod = ckernel()
    except ImportError:
        return None
    return mod if all(hasattr(mod, f) for f in _TOPOLOGY_FUNCTIONS) else None


#: The functions of the compiled kernel the mesh topology uses (src/ckernel/glue.c).
_TOPOLOGY_FUNCTIONS = ("components", "face_topology", "node_elements")


def copy_pieces(n_copies: int, pair_a: np.ndarray, pair_b: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected pieces of the simulation mesh from the glued copy pairs."""
    return graph_components(n_copies, pair_a, pair_b)
