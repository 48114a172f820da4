"""Node collapse: the simulation nodes of a virtual-node mesh, found incrementally.

Every copy of a tetrahedron has four corner *slots*; two slots are one node when a chain of
glued faces joins them (union-find over glued copy pairs). Around an original node that no cut
tetrahedron touches, every tetrahedron is uncut and glued as in the original mesh, so its slots
group exactly as they do there. Only the slots at nodes of cut tetrahedra are grouped anew, which
makes the work proportional to the cut region, not to the mesh.

Nodes are numbered by original node, then by the first slot (in copy order) that uses them; an
uncut mesh keeps its own numbering.
"""

from __future__ import annotations

import numpy as np

from .glue import graph_components


def _rank_within_parent(parent: np.ndarray, first: np.ndarray):
    """Rank of each group among the groups of its parent node (by first slot); the parents
    that have groups, and how many each."""
    order = np.lexsort((first, parent))
    sorted_parent = parent[order]
    starts = np.flatnonzero(np.r_[True, sorted_parent[1:] != sorted_parent[:-1]])
    group_start = np.repeat(starts, np.diff(np.r_[starts, len(order)]))
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order)) - group_start
    return rank, sorted_parent[starts], np.diff(np.r_[starts, len(order)])


def _groups(labels: np.ndarray, slot_parent: np.ndarray, slot_index: np.ndarray):
    """Per slot: rank of its group within its parent node; per parent: number of groups."""
    _, first_pos, inverse = np.unique(labels, return_index=True, return_inverse=True)
    first = slot_index[first_pos]              # slot_index is increasing: first use in order
    rank, parents, counts = _rank_within_parent(slot_parent[first_pos], first)
    return rank[inverse.reshape(-1)], parents, counts


class NodeCollapse:
    """Slot grouping of the uncut mesh, computed once, and the collapse of any cut version.

    Parameters
    ----------
    T : ndarray (m, 4)
        Original tetrahedra.
    n_nodes : int
        Number of original nodes.
    pair_t1, pair_t2 : ndarray (F,)
        Tetrahedra on both sides of each interior face.
    local1, local2 : ndarray (F, 3)
        Local indices of the face's vertices in each of the two tetrahedra (matching order).
    """

    def __init__(self, T, n_nodes, pair_t1, pair_t2, local1, local2):
        self.T, self.n_nodes = T, n_nodes
        self.pair_t1, self.pair_t2, self.local1, self.local2 = pair_t1, pair_t2, local1, local2
        m = len(T)
        rows = (4 * pair_t1[:, None] + local1).ravel()
        cols = (4 * pair_t2[:, None] + local2).ravel()
        labels = graph_components(4 * m, rows, cols)[1]
        rank, parents, counts = _groups(labels, T.ravel(), np.arange(4 * m))
        self.base_rank = rank.reshape(m, 4)
        self._TT = np.ascontiguousarray(T.T)
        self._rank_T = np.ascontiguousarray(self.base_rank.T)
        self.base_count = np.zeros(n_nodes, dtype=np.int64)
        self.base_count[parents] = counts
        self._tet_pairs = -np.ones((m, 4), dtype=np.int64)         # interior face of (t, i)
        self._tet_pairs[pair_t1, _local_index(local1)] = np.arange(len(pair_t1))
        self._tet_pairs[pair_t2, _local_index(local2)] = np.arange(len(pair_t2))
        order = np.argsort(T.ravel(), kind="stable")
        self._node_tets = order // 4                               # tets around each node ...
        self._node_start = np.searchsorted(T.ravel()[order], np.arange(n_nodes + 1))  # ... CSR

    def tets_around(self, nodes: np.ndarray) -> np.ndarray:
        """Tetrahedra that have a vertex among ``nodes`` (sorted, unique)."""
        s = self._node_start[nodes]
        return np.unique(self._node_tets[_ranges(s, self._node_start[nodes + 1] - s)])

    def collapse(self, cut_tets: np.ndarray, counts: np.ndarray, offset: np.ndarray,
                 cut_pairs: tuple) -> tuple[np.ndarray, np.ndarray]:
        """Nodes of every copy slot and the original node of every node.

        Parameters
        ----------
        cut_tets : ndarray
            Tetrahedra that hold cuts.
        counts, offset : ndarray
            Copies per tetrahedron and the index of each tetrahedron's first copy.
        cut_pairs : (pa, pb, la, lb)
            Glued copy pairs across faces with a cut tetrahedron on either side, with the local
            indices of the shared vertices.

        Returns
        -------
        element_nodes : ndarray (4, n_copies)
            Node of each corner of each copy (scikit-fem's layout; C-contiguous).
        node_parent : ndarray (n_sim_nodes,)
        """
        T = self.T
        node_count = self.base_count.copy()
        if len(cut_tets) == 0:
            return self._numbered(node_count, counts), np.repeat(np.arange(self.n_nodes),
                                                                 node_count)
        affected = np.unique(T[cut_tets].ravel())
        region = self.tets_around(affected)
        t1, t2 = self.pair_t1, self.pair_t2
        faces = np.unique(self._tet_pairs[region].ravel())
        faces = faces[faces >= 0]
        inside = np.isin(t1[faces], region) & np.isin(t2[faces], region)
        plain = ~np.isin(t1[faces], cut_tets) & ~np.isin(t2[faces], cut_tets)
        keep = faces[inside & plain]
        pa = np.concatenate([offset[t1[keep]], cut_pairs[0]])
        pb = np.concatenate([offset[t2[keep]], cut_pairs[1]])
        la = np.concatenate([self.local1[keep], cut_pairs[2].reshape(-1, 3)])
        lb = np.concatenate([self.local2[keep], cut_pairs[3].reshape(-1, 3)])
        # the slots of the region, renumbered 0..n-1 in copy order
        region_copies = _ranges(offset[region], counts[region])
        rows = (4 * np.searchsorted(region_copies, pa)[:, None] + la).ravel()
        cols = (4 * np.searchsorted(region_copies, pb)[:, None] + lb).ravel()
        slots = (4 * region_copies[:, None] + np.arange(4)).ravel()
        labels = graph_components(len(slots), rows, cols)[1]
        region_tet = np.repeat(region, counts[region])
        parent = T[region_tet].ravel()
        hit = np.isin(parent, affected)
        rank, parents, counts_at = _groups(labels[hit], parent[hit], slots[hit])
        node_count[affected] = 0
        node_count[parents] = counts_at
        nodes = self._numbered(node_count, counts)
        start = np.r_[0, np.cumsum(node_count)[:-1]]
        nodes[slots[hit] % 4, slots[hit] // 4] = start[parent[hit]] + rank
        return nodes, np.repeat(np.arange(self.n_nodes), node_count)

    def _numbered(self, node_count: np.ndarray, counts: np.ndarray) -> np.ndarray:
        """(4, n_copies) nodes of every copy as if grouped as in the uncut mesh."""
        start = np.r_[0, np.cumsum(node_count)[:-1]]
        per_tet = start[self._TT] + self._rank_T                       # (4, m)
        if len(counts) == per_tet.shape[1] and np.all(counts == 1):
            return per_tet
        return np.repeat(per_tet, counts, axis=1)


def _ranges(starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Concatenation of ``arange(s, s + n)`` over the pairs (vectorised)."""
    lengths = np.asarray(lengths, dtype=np.int64)
    shift = np.asarray(starts, dtype=np.int64) - np.r_[0, np.cumsum(lengths)[:-1]]
    return np.repeat(shift, lengths) + np.arange(int(lengths.sum()))


def _local_index(local: np.ndarray) -> np.ndarray:
    """Local index of the vertex opposite a face given the face's three local vertices."""
    return 6 - local.sum(axis=1)
