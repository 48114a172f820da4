"""The copy layout of a virtual-node mesh, and its update when a few tetrahedra change.

The copies (elements) of a cut mesh are numbered tetrahedron by tetrahedron: the copies of
tetrahedron ``t`` are ``offset[t] .. offset[t + 1] - 1``. A cut changes the copies of the
tetrahedra it touches and no others, so every per-copy array of the new mesh is the old array
with a few segments replaced. :func:`splice` builds it with one copy of the untouched runs, which
keeps a cut step proportional to the touched tetrahedra plus a memory copy of the mesh.
"""

from __future__ import annotations

import numpy as np


def splice(old: np.ndarray, offset: np.ndarray, tets: np.ndarray, values,
           lengths: np.ndarray) -> np.ndarray:
    """``old`` (per copy along its last axis) with the copies of ``tets`` replaced.

    Parameters
    ----------
    old : ndarray (..., n_copies)
        A per-copy array of the old mesh.
    offset : ndarray (m + 1,)
        First copy of every tetrahedron in the old mesh.
    tets : ndarray (k,)
        Changed tetrahedra, increasing.
    values : array_like (..., sum(lengths))
        The new per-copy values of the changed tetrahedra, one after the other.
    lengths : ndarray (k,)
        How many copies each changed tetrahedron has now (zero included).

    Returns
    -------
    ndarray (..., n_copies_new)
        The untouched runs moved as slices when few tetrahedra change (up to
        :data:`RUNS_MAX`), else in one masked copy, and the new values put between them.
    """
    tets = np.asarray(tets, dtype=np.int64)
    lengths = np.asarray(lengths, dtype=np.int64)
    values = np.asarray(values, dtype=old.dtype).reshape(old.shape[:-1] + (-1,))
    start, had = offset[tets], offset[tets + 1] - offset[tets]
    if len(tets) <= RUNS_MAX:
        return _splice_runs(old, start, had, values, lengths)
    return _splice_masked(old, start, had, values, lengths)


#: Up to this many changed tetrahedra (a blade step, a small cut) the untouched runs are moved
#: as slices (memory copies); beyond it, where a slice per run costs more in Python than it
#: saves, by two boolean masks over the whole array.
RUNS_MAX = 2000


def _splice_runs(old, start, had, values, lengths) -> np.ndarray:
    """:func:`splice` by slices: the runs between changed tetrahedra, then their values."""
    out = np.empty(old.shape[:-1] + (old.shape[-1] - int(had.sum()) + int(lengths.sum()),),
                   dtype=old.dtype)
    src = dst = used = 0
    for s, h, n in zip(start.tolist(), had.tolist(), lengths.tolist(), strict=True):
        out[..., dst:dst + s - src] = old[..., src:s]
        dst += s - src
        out[..., dst:dst + n] = values[..., used:used + n]
        dst, used, src = dst + n, used + n, s + h
    out[..., dst:] = old[..., src:]
    return out


def _splice_masked(old, start, had, values, lengths) -> np.ndarray:
    """:func:`splice` by two boolean masks (many changed tetrahedra)."""
    n_old = old.shape[-1]
    new_start = start + np.r_[0, np.cumsum(lengths - had)[:-1]]
    keep = np.ones(n_old, dtype=bool)
    keep[ranges(start, had)] = False
    fresh = np.zeros(n_old - int(had.sum()) + int(lengths.sum()), dtype=bool)
    fresh[ranges(new_start, lengths)] = True
    out = np.empty(old.shape[:-1] + fresh.shape, dtype=old.dtype)
    out[..., ~fresh] = old[..., keep]
    out[..., fresh] = values
    return out


def ranges(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(s, s + n)`` over the pairs (vectorised)."""
    lengths = np.asarray(lengths, dtype=np.int64)
    shift = np.asarray(starts, dtype=np.int64) - np.r_[0, np.cumsum(lengths)[:-1]]
    return np.repeat(shift, lengths) + np.arange(int(lengths.sum()))


def member(sorted_values: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position of each query in ``sorted_values`` and whether it is there."""
    pos = np.searchsorted(sorted_values, query)
    found = np.zeros(len(query), dtype=bool)
    inside = pos < len(sorted_values)
    found[inside] = sorted_values[pos[inside]] == query[inside]
    return pos, found


class CopyCounts:
    """How many copies every tetrahedron has: a shared base array and the tetrahedra whose
    count may differ from it, so that the counts and offsets of a few tetrahedra cost a
    search among those, not a pass over the mesh.

    Parameters
    ----------
    counts, offset, is_cut : ndarray (m,), (m + 1,), (m,)
        The base: copies per tetrahedron, first copy of each, which hold cuts.
    tets : ndarray
        Tetrahedra changed since the base (increasing); all of them hold cuts.
    tet_counts : ndarray
        Their copy counts now.
    """

    def __init__(self, counts, offset, is_cut, tets, tet_counts):
        self.base_counts, self.base_offset, self.base_cut = counts, offset, is_cut
        self.tets = np.asarray(tets, dtype=np.int64)
        self.tet_counts = np.asarray(tet_counts, dtype=np.int64)
        self.delta = np.r_[0, np.cumsum(self.tet_counts - counts[self.tets])]
        self.n = int(offset[-1] + self.delta[-1])

    def counts_of(self, tets: np.ndarray) -> np.ndarray:
        """Copies of each of ``tets``."""
        out = self.base_counts[tets]
        pos, found = member(self.tets, tets)
        out[found] = self.tet_counts[pos[found]]
        return out

    def offsets_of(self, tets: np.ndarray) -> np.ndarray:
        """First copy of each of ``tets`` (``m`` allowed: the number of copies)."""
        return self.base_offset[tets] + self.delta[np.searchsorted(self.tets, tets)]

    def is_cut_of(self, tets: np.ndarray) -> np.ndarray:
        """Whether each of ``tets`` holds a cut."""
        return self.base_cut[tets] | member(self.tets, tets)[1]

    def counts(self) -> np.ndarray:
        """(m,) copies of every tetrahedron (a new array)."""
        out = self.base_counts.copy()
        out[self.tets] = self.tet_counts
        return out

    def offset(self) -> np.ndarray:
        """(m + 1,) first copy of every tetrahedron (a new array)."""
        if len(self.tets) == 0:
            return self.base_offset.copy()
        return np.r_[0, np.cumsum(self.counts())]

    def is_cut(self) -> np.ndarray:
        """(m,) which tetrahedra hold cuts (a new array)."""
        out = self.base_cut.copy()
        out[self.tets] = True
        return out

    @classmethod
    def of(cls, counts: np.ndarray, is_cut: np.ndarray | None = None) -> CopyCounts:
        """A base with nothing changed over it (``is_cut`` None: none)."""
        empty = np.zeros(0, dtype=np.int64)
        return cls(counts, np.r_[0, np.cumsum(counts)], np.zeros(len(counts), dtype=bool)
                   if is_cut is None else is_cut, empty, empty)

    def updated(self, tets: np.ndarray, counts: np.ndarray) -> CopyCounts:
        """These counts with those of ``tets`` (increasing) replaced; a new base once the
        changes outgrow :data:`REBASE_FRACTION` (so a count stays a search among few)."""
        merged = np.union1d(self.tets, tets)
        out = np.empty(len(merged), dtype=np.int64)
        out[np.searchsorted(merged, self.tets)] = self.tet_counts
        out[np.searchsorted(merged, tets)] = counts
        new = CopyCounts(self.base_counts, self.base_offset, self.base_cut, merged, out)
        if len(merged) > max(REBASE_MIN, REBASE_FRACTION * len(self.base_counts)):
            return CopyCounts.of(new.counts(), new.is_cut())
        return new


class CopyLayout:
    """The per-copy arrays of a cut mesh, held as a base (the arrays of an earlier version,
    never modified) and the values of the tetrahedra changed since.

    A cut that changes ``k`` tetrahedra derives a layout in time proportional to ``k`` and to
    the tetrahedra changed since the base (a merge of two dicts), without copying any per-copy
    array; the arrays themselves are assembled (:func:`splice`) only when asked for. Once the
    changed tetrahedra outnumber :data:`REBASE_FRACTION` of the mesh, the derived layout
    assembles its arrays and becomes the base of the next ones (an O(n) step, once in that many
    changes), which bounds the merge.

    Parameters
    ----------
    copies : CopyCounts
    base : (copy_cell, volume, rank)
        The base's per-copy arrays: cell of each copy, material volume, and (k, n) rank of
        each copy's corner among the nodes at its original node
        (:class:`cutfem.cutting.nodes.NodeCollapse`).
    cells : dict
        Changed tetrahedron -> (cell of each copy, material volume of each copy).
    ranks : dict
        Regrouped tetrahedron -> its (k, copies) corner ranks, as ``(block, first, n)``
        (columns ``first:first + n`` of a (k, r) array); includes every key of ``cells``.
    """

    def __init__(self, copies: CopyCounts, base: tuple, cells: dict, ranks: dict):
        self.copies, self.base, self.cells, self.ranks = copies, base, cells, ranks

    @classmethod
    def uncut(cls, volume: np.ndarray, rank: np.ndarray) -> CopyLayout:
        """The layout of an uncut mesh: one copy per tetrahedron, cell 0, ``volume`` (m,) and
        ``rank`` (k, m) (held, not copied: a layout never modifies its arrays)."""
        m = len(volume)
        empty = np.zeros(0, dtype=np.int64)
        copies = CopyCounts(np.ones(m, dtype=np.int64), np.arange(m + 1, dtype=np.int64),
                            np.zeros(m, dtype=bool), empty, empty)
        return cls(copies, (np.zeros(m, dtype=np.int64), volume, rank), {}, {})

    def with_cells(self, cells: dict) -> CopyLayout:
        """This layout with the copies of the tetrahedra of ``cells`` replaced (their ranks
        are given next, by :meth:`with_ranks`)."""
        c = self.copies
        tets = np.array(sorted(cells), dtype=np.int64)
        merged = np.union1d(c.tets, tets)
        counts = np.empty(len(merged), dtype=np.int64)
        counts[np.searchsorted(merged, c.tets)] = c.tet_counts
        counts[np.searchsorted(merged, tets)] = [len(cells[t][0]) for t in tets.tolist()]
        copies = CopyCounts(c.base_counts, c.base_offset, c.base_cut, merged, counts)
        return CopyLayout(copies, self.base, {**self.cells, **cells}, self.ranks)

    def with_ranks(self, ranks: dict) -> CopyLayout:
        """This layout with the corner ranks of the tetrahedra of ``ranks`` replaced; a new
        base when the changes since the base have grown past :data:`REBASE_FRACTION`."""
        out = CopyLayout(self.copies, self.base, self.cells, {**self.ranks, **ranks})
        if len(out.ranks) > max(REBASE_MIN, REBASE_FRACTION * len(self.copies.base_counts)):
            return out.rebased()
        return out

    def rebased(self) -> CopyLayout:
        """The same layout with its arrays assembled as the base (no changes over it)."""
        c = self.copies
        empty = np.zeros(0, dtype=np.int64)
        copies = CopyCounts(c.counts(), c.offset(), c.is_cut(), empty, empty)
        return CopyLayout(copies, (self.copy_cell(), self.volume(), self.rank()), {}, {})

    def ranks_of(self, t: int) -> np.ndarray:
        """(k, copies) corner ranks of the copies of tetrahedron ``t``."""
        got = self.ranks.get(t)
        if got is None:
            got = (self.base[2], int(self.copies.base_offset[t]), int(self.copies.base_counts[t]))
        block, s, n = got
        return block[:, s:s + n]

    def _assembled(self, which: int, values: dict, part: int | None) -> np.ndarray:
        """A base array with the copies of the tetrahedra of ``values`` replaced."""
        c = self.copies
        tets = np.array(sorted(values), dtype=np.int64)
        old = self.base[which]
        if len(tets) == 0:
            return old.copy()
        parts = [values[t][part] if part is not None else self.ranks_of(t)
                 for t in tets.tolist()]
        return splice(old, c.base_offset, tets, np.concatenate(parts, axis=-1),
                      c.counts_of(tets))

    def copy_cell(self) -> np.ndarray:
        """(n,) cell of every copy in its tetrahedron's state."""
        return self._assembled(0, self.cells, 0)

    def volume(self) -> np.ndarray:
        """(n,) material volume of every copy."""
        return self._assembled(1, self.cells, 1)

    def rank(self) -> np.ndarray:
        """(k, n) rank of every copy's corner among the nodes at its original node."""
        return self._assembled(2, self.ranks, None)


#: A layout becomes a base once its changes cover this fraction of the tetrahedra (and at
#: least :data:`REBASE_MIN` of them): small enough that a derived layout's dict merges stay a
#: fraction of a millisecond, large enough that the O(n) rebase is rare.
REBASE_FRACTION = 1 / 64
REBASE_MIN = 1024


def copy_origins(new: CopyCounts, old: CopyCounts, tets: np.ndarray, origin: dict) -> np.ndarray:
    """The copy of the old layout that every copy of the new one comes from: the same copy of
    its tetrahedron, except in the changed ``tets``, where ``origin[t]`` gives, for each new
    copy, the old copy (local index) it comes from."""
    counts = new.counts()
    offset = np.r_[0, np.cumsum(counts)]
    parent = np.repeat(np.arange(len(counts)), counts)
    old_offset = old.offset()
    out = old_offset[parent] + (np.arange(new.n) - offset[parent])
    if len(tets):
        lengths = counts[tets]
        out[ranges(offset[tets], lengths)] = (np.repeat(old_offset[tets], lengths)
                                              + np.concatenate([origin[t] for t in tets.tolist()]))
    return out


def node_origins(nodes: CopyCounts, old_nodes: CopyCounts, region: tuple) -> np.ndarray:
    """The old node of every new node, given the nodes at each original node now and before
    (:class:`CopyCounts` over the original nodes): the untouched ones moved back by how far
    the numbers at their original node moved, then ``old`` for every node ``new`` of
    ``region = (new, old)`` (the corners of the regrouped copies and of the copies they come
    from)."""
    node_count = nodes.counts()
    shift = nodes.offset()[:-1] - old_nodes.offset()[:-1]
    parent = np.repeat(np.arange(len(node_count)), node_count)
    out = np.arange(len(parent)) - shift[parent]
    new, old = region
    out[new] = old
    return out
