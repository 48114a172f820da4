"""The material boundary in 2D: oriented segments around the material, with their embedding.

Boundary segments are the covered edges of material pieces (both sides of a cut), edges on the
mesh boundary, and the parts of interior edges where the neighbour holds no material (after
carving). Every segment runs counter-clockwise around the material (material on its left). Each
vertex is keyed by its exact rest position and the simulation nodes that carry it, so the two
sides of a cut stay distinct and move apart. In 1D no conforming step is needed: a boundary
vertex inside another boundary segment of the same piece changes no in- or out-degree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.polygon import direction, param
from .boundary_vertices import EmbeddedVertices, VertexKeys
from .topology2d import EDGE_CCW


@dataclass
class MaterialBoundary(EmbeddedVertices):
    """The material boundary as segments, with its embedding in the simulation mesh.

    Attributes
    ----------
    points : ndarray (n, 2)
        Rest positions of the boundary vertices.
    segments : ndarray (m, 2)
        Vertex indices; the material lies on the left of each segment.
    segment_element : ndarray (m,)
        Copy (element of the simulation mesh) that holds each segment.
    segment_bary : ndarray (m, 2, 3)
        Barycentric coordinates of the segment's ends in ``segment_element``.
    segment_piece : ndarray (m,)
        Piece label of each segment.
    segment_cut : ndarray (m,) of bool
        Whether the segment lies on a cut (a covered edge) rather than on the mesh boundary or
        against carved-away material.

    and the vertex embedding of :class:`~cutfem.cutting.boundary_vertices.EmbeddedVertices`
    (triangles: ``vertex_bary`` (n, 3), ``exact_points`` (X, Y, W)).
    """

    points: np.ndarray
    segments: np.ndarray
    segment_element: np.ndarray
    segment_bary: np.ndarray
    segment_piece: np.ndarray
    segment_cut: np.ndarray

    def length(self) -> float:
        """Total rest length."""
        d = self.points[self.segments[:, 1]] - self.points[self.segments[:, 0]]
        return float(np.linalg.norm(d, axis=1).sum())

    def normals(self) -> np.ndarray:
        """Outward unit normals (m, 2) of the segments at rest (the material is on the left)."""
        d = self.points[self.segments[:, 1]] - self.points[self.segments[:, 0]]
        n = np.column_stack([d[:, 1], -d[:, 0]])
        return n / np.linalg.norm(n, axis=1, keepdims=True)


def _void_parts(p, q, key, nst) -> list[tuple]:
    """The parts of segment ``p -> q`` on line ``key`` that face non-material pieces of the
    neighbour's state ``nst``, each directed like ``p -> q``."""
    d = direction(key)
    tp, tq = param(d, p), param(d, q)
    forward = tp < tq
    lo, hi = (tp, tq) if forward else (tq, tp)
    ends = {tp: p, tq: q}
    parts = []
    for pc, cell in zip(nst.pieces, nst.piece_cell, strict=True):
        if nst.cell_material[cell] or key not in pc.lines:
            continue
        r, s = pc.edge(key)
        tr, ts = param(d, r), param(d, s)
        ends.setdefault(tr, r)
        ends.setdefault(ts, s)
        a, b = max(lo, min(tr, ts)), min(hi, max(tr, ts))
        if a < b:
            parts.append((ends[a], ends[b]) if forward else (ends[b], ends[a]))
    return parts


def _exact_segments(emb, reg) -> list[tuple[int, int, int, bool]]:
    """(copy, i, j, on a cut) for the boundary segments of cut triangles and of uncut triangles
    that face carved-away material."""
    top = emb.topology
    states = emb.states
    out = []
    todo = [(t, st) for t, st in states.items()]
    for t in _uncut_next_to_void(emb):
        todo.append((t, None))
    for t, st in todo:
        keys = [top.face_key(t, i) for i in range(3)]
        if st is None:
            items = [(top.tri_piece(t), 0, True)]
        else:
            items = [(pc, c, st.cell_material[c]) for pc, c in zip(st.pieces, st.piece_cell,
                                                                   strict=True)]
        for pc, cell, material in items:
            if not material:
                continue
            copy = emb.copy_of(t, cell)
            n = len(pc.verts)
            for k, key in enumerate(pc.lines):
                facet = pc.sides[k]
                p, q = pc.verts[k], pc.verts[(k + 1) % n]
                parts = []
                if facet.covered:
                    parts = [(p, q, True)]
                elif key in keys:
                    nb = int(top.neighbor[t, keys.index(key)])
                    if nb < 0:
                        if st is not None:               # uncut boundary edges come vectorised
                            parts = [(p, q, False)]
                    elif nb in states:
                        parts = [(a, b, False) for a, b in _void_parts(p, q, key, states[nb])]
                for a, b, on_cut in parts:
                    out.append((copy, reg.get(copy, a), reg.get(copy, b), on_cut))
    return out


def _uncut_next_to_void(emb) -> list[int]:
    """Uncut triangles with a neighbour that holds carved-away material."""
    top = emb.topology
    states = emb.states
    void = [t for t, st in states.items() if not all(st.cell_material)]
    if not void:
        return []
    nbs = top.neighbor[np.array(void)].ravel()
    nbs = np.unique(nbs[nbs >= 0])
    return [int(t) for t in nbs if int(t) not in states]


def _uncut_boundary_edges(emb, reg) -> tuple[np.ndarray, np.ndarray]:
    """Segments (vertex ids) and copies of the mesh-boundary edges of uncut triangles."""
    top = emb.topology
    bt, bi = np.nonzero(top.boundary_face)
    keep = ~emb.cut_mask()[bt]
    bt, bi = bt[keep], bi[keep]
    local = EDGE_CCW[bi]                                                # (m, 2)
    copies = emb.copy_offset[bt].astype(np.int64)
    return reg.node_vertices(copies, local), copies


def extract_boundary(emb) -> MaterialBoundary:
    """Build the :class:`MaterialBoundary` of a 2D embedded mesh."""
    reg = VertexKeys(emb)
    exact = _exact_segments(emb, reg)
    plain, plain_copies = _uncut_boundary_edges(emb, reg)
    segs = np.array([(i, j) for _, i, j, _ in exact], dtype=np.int64).reshape(-1, 2)
    elem = np.array([c for c, _, _, _ in exact], dtype=np.int64)
    cut = np.array([on for _, _, _, on in exact], dtype=bool)
    segs = np.vstack([segs, plain])
    elem = np.concatenate([elem, plain_copies])
    cut = np.concatenate([cut, np.zeros(len(plain_copies), dtype=bool)])
    bary = reg.cell_bary(segs, elem)
    pts = reg.float_points()
    return MaterialBoundary(
        points=pts, segments=segs, segment_element=elem, segment_bary=bary,
        segment_piece=emb.pieces[elem] if len(elem) else np.zeros(0, dtype=np.int64),
        segment_cut=cut, vertex_element=np.array(reg.elem, dtype=np.int64),
        vertex_bary=np.array(reg.bary).reshape(-1, 3), element_nodes=emb.copy_nodes,
        exact_points=list(reg.points))
