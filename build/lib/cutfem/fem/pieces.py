"""Connected pieces of the simulation mesh and their support in a static problem.

A static problem has a unique equilibrium only if the constraints (Dirichlet DOFs and springs)
remove the six rigid-body modes of every piece. This is checked before any linear solve, on the
rigid modes only: for a group of pieces coupled by springs, the Gram matrix of the constraints
restricted to the groups' rigid modes must be non-singular; the pieces that take part in its null
space are reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components


def element_components(mesh) -> tuple[int, np.ndarray]:
    """Connected components of elements sharing nodes: ``(n, label per element)``."""
    t = mesh.t
    n_nodes = mesh.p.shape[1]
    rows = np.repeat(t[0], 3)
    cols = t[1:].T.ravel()
    A = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n_nodes, n_nodes))
    n, node_label = connected_components(A, directed=False)
    el = node_label[t[0]]
    # renumber by first element so labels are deterministic
    _, first = np.unique(el, return_index=True)
    order = np.argsort(first)
    remap = np.empty(len(order), dtype=np.int64)
    remap[order] = np.arange(len(order))
    el = remap[el]
    return len(order), el


def piece_labels(emb) -> np.ndarray:
    """Piece label of each element: ``emb.pieces`` if it agrees with the connectivity.

    If ``emb.pieces`` merges pieces that share no node (e.g. the uncut placeholder on a mesh of
    two disjoint boxes), the connected components are used instead.
    """
    n, comp = element_components(emb.mesh)
    given = np.asarray(getattr(emb, "pieces", np.zeros(len(comp), dtype=np.int64)))
    pairs = np.unique(np.column_stack([given, comp]), axis=0)
    if len(pairs) == n and len(np.unique(pairs[:, 0])) == n:
        return given.astype(np.int64)
    return comp


def rigid_modes(x: np.ndarray, center: np.ndarray | None = None,
                scale: float | None = None) -> np.ndarray:
    """The six rigid-body modes at points x (n, 3): array (n, 3, 6).

    Translations along x, y, z, then rotations about x, y, z through ``center`` with lever arms
    divided by ``scale``.
    """
    x = np.asarray(x, float)
    c = x.mean(axis=0) if center is None else np.asarray(center, float)
    r = x - c
    s = scale if scale is not None else max(float(np.abs(r).max()), 1e-300)
    r = r / s
    R = np.zeros((len(x), 3, 6))
    R[:, 0, 0] = R[:, 1, 1] = R[:, 2, 2] = 1.0
    R[:, 1, 3], R[:, 2, 3] = -r[:, 2], r[:, 1]
    R[:, 0, 4], R[:, 2, 4] = r[:, 2], -r[:, 0]
    R[:, 0, 5], R[:, 1, 5] = -r[:, 1], r[:, 0]
    return R


def near_null_space(doflocs: np.ndarray) -> np.ndarray:
    """Rigid-body modes of all vector DOFs, (3 n, 6), for the AMG near-null space."""
    return rigid_modes(doflocs).reshape(-1, 6)


@dataclass
class SupportReport:
    """Outcome of the support check.

    Attributes
    ----------
    labels : ndarray (n_elements,)
        Piece label of every element.
    dof_piece : ndarray (n_scalar,)
        Piece of every scalar DOF.
    unsupported : list[int]
        Pieces whose rigid motions are not all removed.
    free_modes : dict[int, int]
        Number of free rigid modes (null-space dimension of the piece's group) per unsupported
        piece.
    """

    labels: np.ndarray
    dof_piece: np.ndarray
    unsupported: list
    free_modes: dict

    def message(self) -> str:
        parts = [f"piece {p} ({self.free_modes[p]} free rigid mode(s))" for p in self.unsupported]
        return ("static problem is singular: not enough Dirichlet support (or springs to a "
                "supported piece) for " + ", ".join(parts))


def check_support(labels: np.ndarray, element_dofs: np.ndarray, doflocs: np.ndarray,
                  fixed_dofs: np.ndarray, springs=()) -> SupportReport:
    """Find the pieces whose rigid modes the constraints do not remove.

    Parameters
    ----------
    labels : (n_elements,) piece of every element
    element_dofs : (n_elements, nloc) scalar DOFs
    doflocs : (n_scalar, 3)
    fixed_dofs : constrained vector DOFs
    springs : iterable of (point_a (n,3), piece_a (n,), point_b (n,3), piece_b (n,), k (n,))
    """
    n_scalar = len(doflocs)
    dof_piece = np.full(n_scalar, -1, dtype=np.int64)
    dof_piece[element_dofs.ravel()] = np.repeat(labels, element_dofs.shape[1])
    pieces = np.unique(labels)
    index = {int(p): i for i, p in enumerate(pieces)}
    P = len(pieces)
    centers = np.zeros((P, 3))
    scales = np.ones(P)
    for i, p in enumerate(pieces):
        x = doflocs[dof_piece == p]
        centers[i] = x.mean(axis=0)
        scales[i] = max(float(np.abs(x - centers[i]).max()), 1e-300)
    # Dirichlet: block-diagonal Gram matrices
    fixed = np.asarray(fixed_dofs, dtype=np.int64)
    s, c = fixed // 3, fixed % 3
    pi = np.array([index[int(p)] for p in dof_piece[s]], dtype=np.int64) if len(s) else s
    R = rigid_modes(doflocs[s], center=np.zeros(3), scale=1.0) if len(s) else np.zeros((0, 3, 6))
    # lever arms per piece
    if len(s):
        r = (doflocs[s] - centers[pi]) / scales[pi][:, None]
        R = rigid_modes(r, center=np.zeros(3), scale=1.0)
    rows = R[np.arange(len(s)), c]                                     # (nfix, 6)
    G = np.zeros((P, 6, 6))
    np.add.at(G, pi, rows[:, :, None] * rows[:, None, :])
    # springs couple pieces: union-find
    parent = list(range(P))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    spring_rows = []
    for pa, qa, pb, qb, k in springs:
        for j in range(len(pa)):
            if k[j] <= 0:
                continue
            ia, ib = index[int(qa[j])], index[int(qb[j])]
            Ra = rigid_modes(((pa[j] - centers[ia]) / scales[ia])[None], np.zeros(3), 1.0)[0]
            Rb = rigid_modes(((pb[j] - centers[ib]) / scales[ib])[None], np.zeros(3), 1.0)[0]
            spring_rows.append((ia, ib, Ra, Rb))
            parent[find(ia)] = find(ib)
    groups: dict[int, list[int]] = {}
    for i in range(P):
        groups.setdefault(find(i), []).append(i)
    unsupported, free = [], {}
    for members in groups.values():
        loc = {m: j for j, m in enumerate(members)}
        n = 6 * len(members)
        Gg = np.zeros((n, n))
        for m in members:
            j = loc[m]
            Gg[6 * j:6 * j + 6, 6 * j:6 * j + 6] += G[m]
        for ia, ib, Ra, Rb in spring_rows:
            if ia in loc:
                row = np.zeros((3, n))
                row[:, 6 * loc[ia]:6 * loc[ia] + 6] += Ra
                row[:, 6 * loc[ib]:6 * loc[ib] + 6] -= Rb
                Gg += row.T @ row
        w, V = np.linalg.eigh(Gg)
        null = w <= 1e-10 * max(1.0, float(w.max()))
        if not np.any(null):
            continue
        Vn = V[:, null]
        for m in members:
            j = loc[m]
            if np.abs(Vn[6 * j:6 * j + 6]).max() > 1e-8:
                p = int(pieces[m])
                unsupported.append(p)
                free[p] = int(null.sum())
    return SupportReport(labels, dof_piece, sorted(unsupported), free)
