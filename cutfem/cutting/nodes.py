"""Node collapse: the simulation nodes of a virtual-node mesh, found incrementally.

Every copy of an element (a tetrahedron, or a triangle in 2D) has a corner *slot* per vertex;
two slots are one node when a chain of glued faces joins them (union-find over glued copy
pairs). The slots at an original node are joined only through faces that contain the node,
between elements around it. So when a cut changes some elements, only the slots at their nodes
can group differently: those are grouped anew over the elements around those nodes, and every
other node keeps its group and its rank, its number only moving by the nodes added before it.
The work is proportional to the changed region, plus one pass over the node array.

Nodes are numbered by original node, then by the first slot (in copy order) that uses them; an
uncut mesh keeps its own numbering.
"""

from __future__ import annotations

import numpy as np

from .copies import member, ranges
from .glue import graph_components, kernel_module


def node_elements(T: np.ndarray, n_nodes: int,
                  compiled: bool | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The elements around each node: ``(start, elements)``, those at node ``v`` being
    ``elements[start[v]:start[v + 1]]`` in the order of their slots. By the compiled kernel's
    counting sort where it is built (``compiled`` None or True), else by a stable argsort of the
    slots (``compiled=False``, the reference): the same arrays."""
    m, k = T.shape
    mod = None if compiled is False else kernel_module()
    if mod is None and compiled:
        raise ImportError("node_elements: the compiled kernel is not built")
    if mod is not None:
        start, elements = np.empty(n_nodes + 1, np.int64), np.empty(m * k, np.int64)
        mod.node_elements(np.ascontiguousarray(T), n_nodes, start, elements)
        return start, elements
    order = np.argsort(T.ravel(), kind="stable")
    return np.r_[0, np.cumsum(np.bincount(T.ravel(), minlength=n_nodes))], order // k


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


def _first_uses(labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(labels, return_index=True, return_inverse=True)[1:]``. Component labels
    usually come numbered in the order of their first slot (scipy's labelling does): then the
    first uses are where a label exceeds all before it and the labels are their own ranks,
    without a sort; checked, else the sort."""
    if len(labels):
        new = np.empty(len(labels), dtype=bool)
        new[0] = True
        new[1:] = labels[1:] > np.maximum.accumulate(labels)[:-1]
        first = np.flatnonzero(new)
        if labels[0] == 0 and labels.min() >= 0 and np.array_equal(labels[first],
                                                                  np.arange(len(first))):
            return first, labels
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    return first, inverse.reshape(-1)


def _groups(labels: np.ndarray, slot_parent: np.ndarray, slot_index: np.ndarray):
    """Per slot: rank of its group within its parent node; per parent: number of groups."""
    first_pos, inverse = _first_uses(labels)
    first = slot_index[first_pos]              # slot_index is increasing: first use in order
    rank, parents, counts = _rank_within_parent(slot_parent[first_pos], first)
    return rank[inverse.reshape(-1)], parents, counts


class NodeCollapse:
    """Slot grouping of the uncut mesh, computed once, and the collapse of any cut version.

    Parameters
    ----------
    T : ndarray (m, k)
        Original elements (k = 4 tetrahedra, k = 3 triangles).
    n_nodes : int
        Number of original nodes.
    pair_t1, pair_t2 : ndarray (F,)
        Tetrahedra on both sides of each interior face.
    local1, local2 : ndarray (F, k - 1)
        Local indices of the face's vertices in each of the two tetrahedra (matching order).
    tet_pair : ndarray (m, k)
        Interior face of each (tetrahedron, local face), or -1 on the boundary.
    """

    def __init__(self, T, n_nodes, pair_t1, pair_t2, local1, local2, tet_pair):
        self.T, self.n_nodes = T, n_nodes
        self.pair_t1, self.pair_t2, self.local1, self.local2 = pair_t1, pair_t2, local1, local2
        self.k = T.shape[1]
        self._node_start, self._node_tets = node_elements(T, n_nodes)
        self.base_rank, self.base_count = self._uncut_groups()
        self._TT = np.ascontiguousarray(T.T)
        self._rank_T = np.ascontiguousarray(self.base_rank.T)
        self._tet_pairs = tet_pair

    def _uncut_groups(self) -> tuple[np.ndarray, np.ndarray]:
        """Rank of every slot's group within its node, and the groups at each node, of the
        uncut mesh (slots joined across every interior face). A slot is only ever joined to
        slots at its own node, so there are at least as many groups as used nodes; when there
        are exactly as many and every node is used (a mesh whose node stars are connected
        through faces), each node has one group and every rank is 0, without ranking them."""
        m, k = self.T.shape
        rows = (k * self.pair_t1[:, None] + self.local1).ravel()
        cols = (k * self.pair_t2[:, None] + self.local2).ravel()
        n_groups, labels = graph_components(k * m, rows, cols)
        if n_groups == self.n_nodes and np.all(np.diff(self._node_start) > 0):
            return np.zeros((m, k), dtype=np.int64), np.ones(self.n_nodes, dtype=np.int64)
        rank, parents, counts = _groups(labels, self.T.ravel(), np.arange(k * m))
        base_count = np.zeros(self.n_nodes, dtype=np.int64)
        base_count[parents] = counts
        return rank.reshape(m, k), base_count

    def tets_around(self, nodes: np.ndarray) -> np.ndarray:
        """Tetrahedra that have a vertex among ``nodes`` (sorted, unique)."""
        s = self._node_start[nodes]
        return np.unique(self._node_tets[ranges(s, self._node_start[nodes + 1] - s)])

    def uncut(self) -> tuple[np.ndarray, np.ndarray]:
        """(k, m) nodes of the uncut mesh and the number of nodes at each original node."""
        start = np.r_[0, np.cumsum(self.base_count)[:-1]]
        return start[self._TT] + self._rank_T, self.base_count.copy()

    def uncut_ranks(self) -> np.ndarray:
        """(k, m) rank of every corner among the nodes at its original node, uncut."""
        return self._rank_T

    def numbered(self, node_count: np.ndarray, element_parent: np.ndarray,
                 rank: np.ndarray) -> np.ndarray:
        """(k, n) node of every copy corner: the nodes are numbered by original node, then by
        rank (``rank`` (k, n), as :meth:`regroup` keeps them)."""
        start = np.r_[0, np.cumsum(node_count)[:-1]]
        nodes = start[np.take(self._TT, element_parent, axis=1)]
        nodes += rank
        return nodes

    def regroup(self, changed: np.ndarray, layout, old_layout, cut_pairs: tuple,
                old_nodes, origin: dict) -> tuple:
        """The slot groups around the tetrahedra whose copies changed, and what moved.

        Only the slots at the nodes of ``changed`` tetrahedra can group differently: they are
        grouped anew over the copies of the tetrahedra around those nodes (the *region*); every
        other slot keeps its rank among the nodes at its original node, so its node number
        only moves by the nodes added before it.

        Parameters
        ----------
        changed : ndarray
            Tetrahedra whose copies changed (increasing).
        layout, old_layout : CopyLayout
            The copies after and before (:class:`cutfem.cutting.copies.CopyLayout`; the new one
            without its ranks yet).
        cut_pairs : (pa, pb, la, lb)
            Glued copy pairs across faces with a cut tetrahedron on either side (new copy
            numbers), with the local indices of the shared vertices.
        old_nodes : CopyCounts
            Nodes at each original node before (:class:`cutfem.cutting.copies.CopyCounts`
            over the original nodes: their counts and first numbers).
        origin : dict
            Changed tetrahedron -> for each of its new copies, the old copy (local index) it
            comes from.

        Returns
        -------
        nodes : CopyCounts
            Nodes at each original node now.
        ranks : dict
            Region tetrahedron -> its corner ranks, as ``(block, first, n)``: columns
            ``first:first + n`` of a (k, r) block.
        origins : (new, old)
            (k, r) node of every corner of the region's copies, and the node of the same
            corner of the copy it comes from in the old numbering.
        """
        if len(changed) == 0:
            empty = np.zeros((self.k, 0), dtype=np.int64)
            return old_nodes, {}, (empty, empty)
        c = layout.copies
        affected = np.unique(self.T[changed].ravel())
        region = self.tets_around(affected)
        counts = c.counts_of(region)
        region_copies = ranges(c.offsets_of(region), counts)
        labels, slots = self._region_components(region, c, counts, cut_pairs, region_copies)
        parent = self.T[np.repeat(region, counts)].ravel()
        hit = np.isin(parent, affected)
        rank, parents, counts_at = _groups(labels[hit], parent[hit], slots[hit])
        at = np.zeros(len(affected), dtype=np.int64)
        at[np.searchsorted(affected, parents)] = counts_at
        nodes = old_nodes.updated(affected, at)
        old_rank = [old_layout.ranks_of(t) for t in region.tolist()]
        old_rank = np.concatenate([r if t not in origin else r[:, origin[t]]
                                   for t, r in zip(region.tolist(), old_rank, strict=True)],
                                  axis=1) if len(region) else np.zeros((self.k, 0), np.int64)
        new_rank = old_rank.T.copy()             # (copies, k): the slot order
        new_rank.ravel()[hit] = rank
        new_rank = np.ascontiguousarray(new_rank.T)
        corner_parent = parent.reshape(-1, self.k).T
        # (block, first column, columns) per tetrahedron: views of one block, no split
        ranks = {t: (new_rank, s, n) for t, s, n in zip(
            region.tolist(), np.r_[0, np.cumsum(counts)[:-1]].tolist(), counts.tolist(),
            strict=True)}
        origins = (nodes.offsets_of(corner_parent) + new_rank,
                   old_nodes.offsets_of(corner_parent) + old_rank)
        return nodes, ranks, origins

    def _region_components(self, region, copies, counts, cut_pairs, region_copies):
        """Slot groups of the region's copies, over the faces glued inside the region."""
        t1, t2 = self.pair_t1, self.pair_t2
        faces = np.unique(self._tet_pairs[region].ravel())
        faces = faces[faces >= 0]
        a, b = t1[faces], t2[faces]
        pa, in_a = member(region, a)
        pb, in_b = member(region, b)
        keep = in_a & in_b & ~copies.is_cut_of(a) & ~copies.is_cut_of(b)
        first = np.r_[0, np.cumsum(counts)[:-1]]       # first region copy of each region tet
        cpa, cpb, cla, clb = cut_pairs
        pos_a, in_a = member(region_copies, cpa)
        pos_b, in_b = member(region_copies, cpb)
        both = in_a & in_b
        ra = np.concatenate([first[pa[keep]], pos_a[both]])
        rb = np.concatenate([first[pb[keep]], pos_b[both]])
        k = self.k
        la = np.concatenate([self.local1[faces[keep]], cla.reshape(-1, k - 1)[both]])
        lb = np.concatenate([self.local2[faces[keep]], clb.reshape(-1, k - 1)[both]])
        # the slots of the region, renumbered 0..n-1 in copy order
        slots = (k * region_copies[:, None] + np.arange(k)).ravel()
        labels = graph_components(len(slots), (k * ra[:, None] + la).ravel(),
                                  (k * rb[:, None] + lb).ravel())[1]
        return labels, slots
