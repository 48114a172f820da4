"""Refining many tetrahedra at once, over worker processes when the batch is large.

Each tetrahedron's subdivision depends only on its own state and the triangles inserted into it,
so a large cut splits into independent tasks. Workers are forked after the tasks exist (they
inherit them; only the results travel back), and each takes a contiguous chunk. The result is
the same, tetrahedron for tetrahedron, as refining in this process; small batches never start
workers (forking costs more than it saves).
"""

from __future__ import annotations

import multiprocessing
import os

import numpy as np

from ..errors import CutfemError
from .cells import TetCells, initial_cells, refine_cells
from .kernels import check_states, kernel_name

#: Batches with fewer triangle insertions than this are refined in this process.
PARALLEL_MIN_INSERTIONS = 4_000
#: ... and so are batches with fewer insertions per tetrahedron: their work per tetrahedron is
#: too small to repay sending the result back (a plane through a large mesh, for example).
PARALLEL_MIN_PER_TET = 4

#: The compiled kernel refines batches with fewer insertions than this on one thread
#: (starting threads costs more than it saves).
THREADS_MIN_INSERTIONS = 2_000

_TASKS: list = []


def default_workers() -> int:
    """Worker processes for large batches: ``CUTFEM_WORKERS`` if set, else the usable cores."""
    env = os.environ.get("CUTFEM_WORKERS")
    if env is not None:
        try:
            value = int(env)
        except ValueError:
            value = 0
        if value < 1:
            raise CutfemError(f"CUTFEM_WORKERS must be a positive integer, got {env!r}")
        return value
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:                                   # not on Linux
        return max(1, os.cpu_count() or 1)


def _refine_chunk(bounds: tuple[int, int]) -> list:
    out = [refine_cells(state, ins) for state, ins in _TASKS[bounds[0]:bounds[1]]]
    for new in out:
        if new is not None:
            _ = new.cell_volumes        # exact volumes in the worker too: they travel back cached
    return out


def refine_many(top, states, tets: list[int], insertions: dict,
                workers: int | None = None) -> dict[int, TetCells]:
    """New states of the tetrahedra whose subdivision the insertions change.

    Parameters
    ----------
    top : RestTopology
        The mesh's rest topology.
    states : mapping
        The current states of the cut tetrahedra (the others are uncut).
    tets : list of int
        Tetrahedra to refine, in order.
    insertions : dict
        Tetrahedron -> list of ``(CutTriangle, cell)``.
    workers : int, optional
        Processes (the reference path) or threads (the compiled kernel) for a large batch
        (default :func:`default_workers`).
    """
    name = kernel_name()
    if name != "reference":
        from .compiled import refine_batch

        fast = refine_batch(top, states, tets, insertions,
                            threads=kernel_threads(sum(len(insertions[t]) for t in tets),
                                                   workers))
        if name == "compiled":
            return fast
    ref = _refine_reference(top, states, tets, insertions, workers)
    if name == "check":
        check_states(fast, ref, tets)
        return fast
    return ref


def kernel_threads(n_insertions: int, workers: int | None = None) -> int:
    """Threads for the compiled kernel's batch of ``n_insertions``: ``workers`` (default
    :func:`default_workers`) for a large batch, else one."""
    if n_insertions < THREADS_MIN_INSERTIONS:
        return 1
    return default_workers() if workers is None else workers


def initial_many(top, tets: list[int], material: bool = True) -> dict[int, TetCells]:
    """The cells of the uncut tetrahedra ``tets`` (carved away where ``material`` is False):
    made by the compiled kernel as flat states in one batch (compared with the reference's
    pieces with ``CUTFEM_KERNEL=check``), or :func:`~cutfem.cutting.cells.initial_cells` of
    each one's exact piece on the reference path."""
    if not tets:
        return {}
    name = kernel_name()
    if name != "reference":
        from .compiled import initial_states

        fast = initial_states(top, tets, material)
        if name == "compiled":
            return fast
    ref = {t: initial_cells(top.tet_piece(t)[0]) for t in tets}
    if not material:
        ref = {t: st.with_material((False,)) for t, st in ref.items()}
    if name == "check":
        check_states(fast, ref, tets)
        return fast
    return ref


def removed_states(emb, keep) -> dict[int, TetCells]:
    """The states of the tetrahedra of ``emb`` that hold a copy of a piece where ``keep``
    (per piece) is False, with the material of those copies removed (exact volumes kept); in
    order of first such copy. An uncut tetrahedron gets its one cell carved away from
    :func:`initial_many` in one batch, not from an exact piece of its own."""
    dropped = np.flatnonzero(~keep[emb.pieces])
    tets = emb.element_parent[dropped]
    # (a 2D mesh's triangles have no kernel states: each gets its exact cells below)
    uncut = np.unique(tets[~emb.cut_mask()[tets]]).tolist() if emb.dim == 3 else []
    fresh = initial_many(emb.topology, uncut, False)
    states = {}
    for t, k in zip(tets.tolist(), dropped.tolist(), strict=True):
        if t in fresh:
            states.setdefault(t, None)
        else:
            if t not in states:
                st = emb.state(t)
                states[t] = (st, list(st.cell_material))
            states[t][1][int(emb.copy_cell[k])] = False
    return {t: fresh[t] if got is None else got[0].with_material(got[1])
            for t, got in states.items()}


def _refine_reference(top, states, tets, insertions, workers) -> dict[int, TetCells]:
    """The reference path, over worker processes when the batch is large."""
    global _TASKS
    workers = default_workers() if workers is None else workers
    tasks = [(states.get(t) or initial_cells(top.tet_piece(t)[0]), insertions[t]) for t in tets]
    size = sum(len(ins) for _, ins in tasks)
    if workers < 2 or size < PARALLEL_MIN_INSERTIONS or size < PARALLEL_MIN_PER_TET * len(
            tasks) or "fork" not in multiprocessing.get_all_start_methods():
        results = [refine_cells(state, ins) for state, ins in tasks]
    else:
        _TASKS = tasks
        try:
            chunks = _chunks(tasks, 8 * workers)
            with multiprocessing.get_context("fork").Pool(workers) as pool:
                results = [r for part in pool.map(_refine_chunk, chunks) for r in part]
        finally:
            _TASKS = []
    return {t: new for t, new in zip(tets, results, strict=True) if new is not None}


def _chunks(tasks: list, n: int) -> list[tuple[int, int]]:
    """About ``n`` contiguous ranges of similar work (insertions x pieces)."""
    work = [len(ins) * state.n_pieces for state, ins in tasks]
    total = sum(work) or 1
    out, start, acc = [], 0, 0
    for i, w in enumerate(work):
        acc += w
        if acc >= total * (len(out) + 1) / n:
            out.append((start, i + 1))
            start = i + 1
    if start < len(tasks):
        out.append((start, len(tasks)))
    return out
