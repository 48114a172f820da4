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
