"""Distribution of a cutting triangle soup to the tetrahedra it may cross.

A cut at rest merges coplanar triangles into polygons (:mod:`cutfem.cutting.coplanar`) and hands
each polygon to every material cell of every tetrahedron the broad phase keeps. A cut placed
against deformed positions hands every triangle to each copy it may cross, mapped into that copy's
rest space through the copy's own exact affine map (current tetrahedron to rest tetrahedron), so
each copy is cut where the deformed material was. The result is, per original tetrahedron, the
list of ``(cut triangle, cell)`` insertions that :func:`cutfem.cutting.parallel.refine_many`
applies.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from ..errors import CutError
from ..geometry.exact import float_to_fraction, homogeneous_from_floats, homogeneous_from_fractions
from .affine import integer_affine_map
from .broadphase import candidates, candidates_many
from .coplanar import merge_coplanar
from .soup import edge_partners, triangle_keys
from .triangle import SoupPlanes, make_cut_triangle

Matrix3 = list[list[Fraction]]


def soup_insertions(emb, pts: np.ndarray, tris: np.ndarray,
                    positions: np.ndarray | None = None) -> dict[int, list]:
    """Per original tetrahedron, the ``(cut triangle, cell)`` pairs a soup inserts.

    Parameters
    ----------
    emb : EmbeddedMesh
        The mesh being cut (read through its interface for the cutting modules).
    pts, tris : ndarray (k, 3), (s, 3)
        A validated triangle soup (:func:`cutfem.cutting.soup.as_triangle_soup`).
    positions : ndarray (n_nodes, 3), optional
        Checked current positions of the simulation nodes; at rest when omitted.
    """
    hp = [homogeneous_from_floats(p) for p in pts]
    keys = triangle_keys(hp, tris)
    partners = edge_partners(hp, tris, keys)
    if positions is None:
        return _rest_insertions(emb, pts, tris, hp, partners, keys)
    return _deformed_insertions(emb, pts, tris, partners, positions)


def _rest_insertions(emb, pts, tris, hp, partners, keys) -> dict[int, list]:
    """Coplanar triangles merged into polygons, each given to every cell it may cross (the
    broad phase of all polygons in one batch; the planes polygons share made once)."""
    top = emb.topology
    polys = merge_coplanar(hp, tris, partners, keys)
    planes = SoupPlanes(hp, {tuple(sorted(tri)): key
                             for tri, key in zip(tris.tolist(), keys, strict=True)})
    which, near = _polygon_candidates(top, pts, [ring for ring, _, _ in polys])
    bounds = np.searchsorted(which, np.arange(len(polys) + 1)).tolist()
    near = near.tolist()
    insertions: dict[int, list] = {}
    for i, (ring, specs, s) in enumerate(polys):
        if bounds[i] == bounds[i + 1]:
            continue                                    # it meets no tetrahedron
        tri = planes.polygon(ring, specs, s)
        for t in near[bounds[i]:bounds[i + 1]]:
            st = emb.states.get(t)
            cells = st.material_cells() if st is not None else [0]
            insertions.setdefault(t, []).extend((tri, c) for c in cells)
    return insertions


def _polygon_candidates(top, pts: np.ndarray, rings: list) -> tuple[np.ndarray, np.ndarray]:
    """``(polygon, element)`` pairs of the broad phase, sorted by polygon, then element.

    A polygon whose box may hold a good share of the mesh (a plane through it) scans the
    element boxes, with its plane's side worked out per node, so that no spatial index is
    built for it; the others are filtered in one batch over the spatial index. Either way the
    same certified superset (:mod:`cutfem.cutting.broadphase`).
    """
    if not rings:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    lengths = np.fromiter(map(len, rings), np.int64, len(rings))
    corners = pts[np.concatenate(rings)]
    starts = np.r_[0, np.cumsum(lengths)[:-1]]
    scan = top.scans(np.minimum.reduceat(corners, starts, axis=0),
                     np.maximum.reduceat(corners, starts, axis=0))
    parts_p, parts_e = [], []
    batched = np.flatnonzero(~scan)
    if len(batched):
        which, near = candidates_many(top.lo, top.hi, top.XT,
                                      [pts[rings[i]] for i in batched.tolist()], top.index)
        parts_p.append(batched[which])
        parts_e.append(near)
    for i in np.flatnonzero(scan).tolist():
        near = candidates(top.lo, top.hi, top.XT, pts[rings[i]], None, (top.X, top.T))
        parts_p.append(np.full(len(near), i, np.int64))
        parts_e.append(near)
    p, e = np.concatenate(parts_p), np.concatenate(parts_e)
    order = np.lexsort((e, p))
    return p[order], e[order]


def copies_meeting_box(copy_nodes: np.ndarray, x: np.ndarray, lo: np.ndarray,
                       hi: np.ndarray) -> np.ndarray:
    """Copies whose bounding box at node positions ``x`` meets the box ``[lo, hi]``, in
    increasing order.

    The same float comparisons as a test of every copy's bounding box (a copy's lowest corner
    is at most ``hi`` along an axis exactly when one of its nodes is), made once per node: six
    flags per node, packed in a byte, or-ed over each copy's nodes. One pass over the positions
    and a gather of one byte per corner, instead of the copies' corner coordinates and their
    reductions.

    Parameters
    ----------
    copy_nodes : ndarray (n_copies, k)
        Nodes of every copy.
    x : ndarray (n_nodes, d)
        Node positions.
    lo, hi : ndarray (d,)
        Corners of the box.
    """
    d = x.shape[1]
    flags = np.zeros(len(x), dtype=np.uint8)
    for i in range(d):
        flags |= (x[:, i] <= hi[i]).view(np.uint8) << i
        flags |= (x[:, i] >= lo[i]).view(np.uint8) << (d + i)
    seen = flags[copy_nodes[:, 0]].copy()
    for j in range(1, copy_nodes.shape[1]):
        seen |= flags[copy_nodes[:, j]]
    return np.flatnonzero(seen == (1 << (2 * d)) - 1)


def _deformed_insertions(emb, pts, tris, partners, x) -> dict[int, list]:
    """Every triangle mapped into the rest space of each copy it may cross at ``x``.

    Only the copies whose current bounding box meets the soup's are gathered (a superset of
    those each triangle's own box meets, so the candidates are those of a scan of all copies).
    """
    near = copies_meeting_box(emb.copy_nodes, x, pts.min(axis=0), pts.max(axis=0))
    cur = x[emb.copy_nodes[near]]                                 # (n_near, 4, 3)
    lo, hi = cur.min(axis=1), cur.max(axis=1)
    maps = {}
    insertions: dict[int, list] = {}
    for s, (a, b, c) in enumerate(tris):
        for j in candidates(lo, hi, cur, pts[[a, b, c]]).tolist():
            k = int(near[j])
            if k not in maps:
                maps[k] = world_to_rest(emb, k, cur[j])
            how = [w if w is None or isinstance(w, str) else maps[k](pts[w])
                   for w in partners[s]]
            tri = make_cut_triangle([maps[k](pts[v]) for v in (a, b, c)], s, how)
            if tri is None:
                continue
            t = int(emb.element_parent[k])
            insertions.setdefault(t, []).append((tri, int(emb.copy_cell[k])))
    return insertions


def world_to_rest(emb, copy: int, current: np.ndarray, homogeneous: bool = False):
    """Exact affine map from the copy's current element (tetrahedron, or triangle in 2D) to its
    rest element.

    Returns a function of a float point (of an exact homogeneous point when ``homogeneous``)
    giving the exact homogeneous rest point. Raises :class:`CutError` when the current element
    is flat (no such map exists).
    """
    top = emb.topology
    d = top.dim
    el = top.T[emb.element_parent[copy]]
    if d == 3 and not homogeneous:                   # the same map, in integers
        fast = integer_affine_map(top.X[el].tolist(), np.asarray(current, float).tolist())
        if fast is not None:
            return fast
    rest = [[float_to_fraction(v) for v in top.X[i]] for i in el]
    cur = [[float_to_fraction(v) for v in p] for p in current]
    D = [[cur[j + 1][i] - cur[0][i] for j in range(d)] for i in range(d)]
    R = [[rest[j + 1][i] - rest[0][i] for j in range(d)] for i in range(d)]
    inv = inverse3(D) if d == 3 else inverse2(D)
    if inv is None:
        kind = "tetrahedron" if d == 3 else "triangle"
        raise CutError(f"element {copy} ({kind} {emb.element_parent[copy]}) is flat in "
                       "the given positions; cannot place a cut in it")
    M = [[sum(R[i][k] * inv[k][j] for k in range(d)) for j in range(d)] for i in range(d)]

    def apply(p):
        x = ([Fraction(p[i], p[d]) for i in range(d)] if homogeneous
             else [float_to_fraction(v) for v in p])
        q = [x[i] - cur[0][i] for i in range(d)]
        return homogeneous_from_fractions(
            [rest[0][i] + sum(M[i][j] * q[j] for j in range(d)) for i in range(d)])

    return apply


def inverse2(D: Matrix3) -> Matrix3 | None:
    """Exact inverse of a 2x2 rational matrix; None if singular."""
    det = D[0][0] * D[1][1] - D[0][1] * D[1][0]
    if det == 0:
        return None
    return [[D[1][1] / det, -D[0][1] / det], [-D[1][0] / det, D[0][0] / det]]


def inverse3(D: Matrix3) -> Matrix3 | None:
    """Exact inverse of a 3x3 rational matrix (cofactors over the determinant); None if
    singular."""
    det = (D[0][0] * (D[1][1] * D[2][2] - D[1][2] * D[2][1])
           - D[0][1] * (D[1][0] * D[2][2] - D[1][2] * D[2][0])
           + D[0][2] * (D[1][0] * D[2][1] - D[1][1] * D[2][0]))
    if det == 0:
        return None
    cof = [[(D[(j + 1) % 3][(i + 1) % 3] * D[(j + 2) % 3][(i + 2) % 3]
             - D[(j + 1) % 3][(i + 2) % 3] * D[(j + 2) % 3][(i + 1) % 3]) for j in range(3)]
           for i in range(3)]
    return [[cof[i][j] / det for j in range(3)] for i in range(3)]
