"""The copy layout of a virtual-node mesh, and its update when a few tetrahedra change.

The copies (elements) of a cut mesh are numbered tetrahedron by tetrahedron: the copies of
tetrahedron ``t`` are ``offset[t] .. offset[t + 1] - 1``. A cut changes the copies of the
tetrahedra it touches and no others, so every per-copy array of the new mesh is the old array
with a few segments replaced. :func:`splice` builds it with one copy of the untouched runs, which
keeps a cut step proportional to the touched tetrahedra plus a memory copy of the mesh.
"""

from __future__ import annotations

import numpy as np


def splice(old: np.ndarray, offset: np.ndarray, tets: np.ndarray, segments: list) -> np.ndarray:
    """``old`` (per copy along its last axis) with the copies of ``tets`` replaced.

    Parameters
    ----------
    old : ndarray (..., n_copies)
        A per-copy array of the old mesh.
    offset : ndarray (m + 1,)
        First copy of every tetrahedron in the old mesh.
    tets : ndarray (k,)
        Changed tetrahedra, increasing.
    segments : list of k arrays (..., n_new_copies_of_t)
        The new per-copy values of each changed tetrahedron (any length, zero included).

    Returns
    -------
    ndarray (..., n_copies_new)
    """
    parts, prev = [], 0
    for t, seg in zip(tets.tolist(), segments, strict=True):
        parts.append(old[..., prev:offset[t]])
        parts.append(np.asarray(seg, dtype=old.dtype).reshape(old.shape[:-1] + (-1,)))
        prev = int(offset[t + 1])
    parts.append(old[..., prev:])
    return np.concatenate(parts, axis=-1)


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
