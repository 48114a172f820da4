"""Connected pieces of the simulation mesh and their support in a static problem.

A static problem has a unique equilibrium only if the constraints (Dirichlet DOFs and springs)
remove the rigid-body modes of every piece (six in 3D and for a membrane moving in space, three
for a plate in its plane). This is checked before any linear solve, on the
rigid modes only: for a group of pieces coupled by springs, the Gram matrix of the constraints
restricted to the groups' rigid modes must be non-singular; the pieces that take part in its null
space are reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from ..cutting.components import find


def element_components(mesh) -> tuple[int, np.ndarray]:
    """Connected components of elements sharing nodes: ``(n, label per element)``."""
    t = mesh.t
    n_nodes = mesh.p.shape[1]
    rows = np.repeat(t[0], t.shape[0] - 1)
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


def n_rigid_modes(components: int) -> int:
    """Rigid-body modes of a body whose displacement has ``components`` components."""
    return 3 if components == 2 else 6


def rigid_modes(x: np.ndarray, center: np.ndarray | None = None,
                scale: float | None = None, components: int = 3) -> np.ndarray:
    """The rigid-body modes at points x (n, d): array (n, components, modes).

    Three components (3D, or a sheet in space whose points have ``d = 2`` coordinates and
    z = 0): translations along x, y, z, then rotations about x, y, z through ``center``, six
    modes. Two components (a plate in its plane): translations along x, y and the rotation in
    the plane, three modes. Lever arms are divided by ``scale``.
    """
    x = np.asarray(x, float)
    c = x.mean(axis=0) if center is None else np.asarray(center, float)
    r = x - c
    s = scale if scale is not None else max(float(np.abs(r).max()), 1e-300) if len(r) else 1.0
    r = r / s
    if components == 2:
        R = np.zeros((len(x), 2, 3))
        R[:, 0, 0] = R[:, 1, 1] = 1.0
        R[:, 0, 2], R[:, 1, 2] = -r[:, 1], r[:, 0]
        return R
    if r.shape[1] == 2:
        r = np.column_stack([r, np.zeros(len(r))])
    R = np.zeros((len(x), 3, 6))
    R[:, 0, 0] = R[:, 1, 1] = R[:, 2, 2] = 1.0
    R[:, 1, 3], R[:, 2, 3] = -r[:, 2], r[:, 1]
    R[:, 0, 4], R[:, 2, 4] = r[:, 2], -r[:, 0]
    R[:, 0, 5], R[:, 1, 5] = -r[:, 1], r[:, 0]
    return R


def near_null_space(doflocs: np.ndarray, components: int = 3) -> np.ndarray:
    """Rigid-body modes of all vector DOFs, (m n, modes), for the AMG near-null space."""
    return rigid_modes(doflocs, components=components).reshape(-1, n_rigid_modes(components))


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
                  fixed_dofs: np.ndarray, springs=(), components: int = 3) -> SupportReport:
    """Find the pieces whose rigid modes the constraints do not remove.

    Parameters
    ----------
    labels : (n_elements,) piece of every element
    element_dofs : (n_elements, nloc) scalar DOFs
    doflocs : (n_scalar, d)
    fixed_dofs : constrained vector DOFs
    springs : iterable of (point_a (n,d), piece_a (n,), point_b (n,d), piece_b (n,), k (n,))
    components : displacement components per scalar DOF (3; 2 for a plate in its plane)
    """
    m, nm = components, n_rigid_modes(components)
    dim = doflocs.shape[1]
    n_scalar = len(doflocs)
    dof_piece = np.full(n_scalar, -1, dtype=np.int64)
    dof_piece[element_dofs.ravel()] = np.repeat(labels, element_dofs.shape[1])
    pieces = np.unique(labels)
    index = {int(p): i for i, p in enumerate(pieces)}
    P = len(pieces)
    centers = np.zeros((P, dim))
    scales = np.ones(P)
    for i, p in enumerate(pieces):
        x = doflocs[dof_piece == p]
        centers[i] = x.mean(axis=0)
        scales[i] = max(float(np.abs(x - centers[i]).max()), 1e-300)
    # Dirichlet: block-diagonal Gram matrices
    fixed = np.asarray(fixed_dofs, dtype=np.int64)
    s, c = fixed // m, fixed % m
    pi = np.array([index[int(p)] for p in dof_piece[s]], dtype=np.int64) if len(s) else s
    R = np.zeros((0, m, nm))
    # lever arms per piece
    if len(s):
        r = (doflocs[s] - centers[pi]) / scales[pi][:, None]
        R = rigid_modes(r, center=np.zeros(dim), scale=1.0, components=m)
    rows = R[np.arange(len(s)), c]                                     # (nfix, modes)
    G = np.zeros((P, nm, nm))
    np.add.at(G, pi, rows[:, :, None] * rows[:, None, :])
    # springs couple pieces: union-find
    parent = list(range(P))

    spring_rows = []
    for pa, qa, pb, qb, k in springs:
        for j in range(len(pa)):
            if k[j] <= 0:
                continue
            ia, ib = index[int(qa[j])], index[int(qb[j])]
            Ra = rigid_modes(((pa[j] - centers[ia]) / scales[ia])[None], np.zeros(dim), 1.0,
                             m)[0]
            Rb = rigid_modes(((pb[j] - centers[ib]) / scales[ib])[None], np.zeros(dim), 1.0,
                             m)[0]
            spring_rows.append((ia, ib, Ra, Rb))
            parent[find(parent, ia)] = find(parent, ib)
    groups: dict[int, list[int]] = {}
    for i in range(P):
        groups.setdefault(find(parent, i), []).append(i)
    unsupported, free = [], {}
    for members in groups.values():
        loc = {m: j for j, m in enumerate(members)}
        n = nm * len(members)
        Gg = np.zeros((n, n))
        for p_ in members:
            j = loc[p_]
            Gg[nm * j:nm * j + nm, nm * j:nm * j + nm] += G[p_]
        for ia, ib, Ra, Rb in spring_rows:
            if ia in loc:
                row = np.zeros((m, n))
                row[:, nm * loc[ia]:nm * loc[ia] + nm] += Ra
                row[:, nm * loc[ib]:nm * loc[ib] + nm] -= Rb
                Gg += row.T @ row
        w, V = np.linalg.eigh(Gg)
        null = w <= 1e-10 * max(1.0, float(w.max()))
        if not np.any(null):
            continue
        Vn = V[:, null]
        for p_ in members:
            j = loc[p_]
            if np.abs(Vn[nm * j:nm * j + nm]).max() > 1e-8:
                p = int(pieces[p_])
                unsupported.append(p)
                free[p] = int(null.sum())
    return SupportReport(labels, dof_piece, sorted(unsupported), free)
