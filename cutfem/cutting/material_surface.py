"""The material surface: boundary polygons of material, made conforming and triangulated.

Boundary polygons are the covered facets of material pieces (both sides of a cut), facets on
the mesh boundary, and the parts of interior faces where the neighbour holds no material (after
carving). Each polygon vertex is keyed by its exact rest position and the simulation nodes that
carry it, so points on both sides of a cut stay distinct. Collinear polygon edges are split at
each other's vertices (no T-junctions), then every polygon is triangulated: a fan from a corner
when it is strictly convex, a fan from its centroid when split vertices made it not so.
"""

from __future__ import annotations

from bisect import bisect_right
from collections import defaultdict
from dataclasses import dataclass
from fractions import Fraction
from math import gcd

import numpy as np

from ..geometry.exact import canonical, homogeneous_from_floats
from ..geometry.planar import centroid, projection
from ..geometry.polyhedron import evaluate
from .boundary_vertices import EmbeddedVertices, VertexKeys


@dataclass
class MaterialSurface(EmbeddedVertices):
    """The triangulated material surface with its embedding in the simulation mesh.

    Attributes
    ----------
    points : ndarray (n, 3)
        Rest positions of the surface vertices.
    triangles : ndarray (m, 3)
        Vertex indices, counter-clockwise seen from outside the material.
    triangle_element : ndarray (m,)
        Copy (element of the simulation mesh) that holds each triangle.
    triangle_bary : ndarray (m, 3, 4)
        Barycentric coordinates of the triangle's vertices in ``triangle_element``.
    triangle_piece : ndarray (m,)
        Piece label of each triangle.

    and the vertex embedding of :class:`~cutfem.cutting.boundary_vertices.EmbeddedVertices`
    (tetrahedra: ``vertex_bary`` (n, 4), ``exact_points`` (X, Y, Z, W)).
    """

    points: np.ndarray
    triangles: np.ndarray
    triangle_element: np.ndarray
    triangle_bary: np.ndarray
    triangle_piece: np.ndarray

    def area(self) -> float:
        """Total rest area."""
        a = self.points[self.triangles]
        return float(np.linalg.norm(np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]), axis=1).sum()
                     / 2)


def _oriented_ring(pc, key) -> list:
    """Facet vertices counter-clockwise seen from outside the piece."""
    ring = [pc.verts[i] for i in pc.facet_polygon(key)]
    ccw_from_plus = projection(key)[2] > 0
    # the piece lies on side s; outside is -s. Keep the order when it is ccw from outside.
    side = pc.facets[key].side
    outside_plus = side < 0
    if ccw_from_plus != outside_plus:
        ring.reverse()
    return ring


def _clip(ring: list, pc_other) -> list:
    """Clip a convex ring by the half-spaces of the facets of another piece (exactly)."""
    for q, f in pc_other.facets.items():
        if len(ring) < 3:
            return []
        plane = q if f.side > 0 else tuple(-v for v in q)
        vals = [evaluate(plane, h) for h in ring]
        if all(v >= 0 for v in vals):
            continue
        out = []
        n = len(ring)
        for k in range(n):
            a, b = ring[k], ring[(k + 1) % n]
            va, vb = vals[k], vals[(k + 1) % n]
            if va >= 0:
                out.append(a)
            if (va > 0 and vb < 0) or (va < 0 and vb > 0):
                if va < 0:
                    h = canonical(tuple(vb * a[i] - va * b[i] for i in range(4)))
                else:
                    h = canonical(tuple(va * b[i] - vb * a[i] for i in range(4)))
                out.append(h)
        ring = out
    return ring if len(ring) >= 3 else []


_FACE_ORDER = np.array([(1, 2, 3), (0, 3, 2), (0, 1, 3), (0, 2, 1)])   # outward, face i


def _uncut_boundary_faces(emb, near: bool):
    """Mesh-boundary faces (tet, local face) of uncut tetrahedra that share a vertex with a cut
    tetrahedron (``near``) or do not (``not near``)."""
    base = emb.topology
    bt, bi = np.nonzero(base.boundary_face)
    cut = emb.cut_mask()
    touched = np.zeros(len(base.X), dtype=bool)
    touched[base.T[cut].ravel()] = True
    close = np.any(touched[base.T[bt]], axis=1)
    keep = ~cut[bt] & (close if near else ~close)
    return bt[keep], bi[keep]


def _polygons(emb):
    """(copy, ring of homogeneous points) for every boundary polygon of the material."""
    base = emb.topology
    polys = []
    for t, st in emb.states.items():
        face_keys = [base.face_key(t, i) for i in range(4)]
        for pc, cell in zip(st.pieces, st.piece_cell, strict=True):
            if not st.cell_material[cell]:
                continue
            copy = emb.copy_of(t, cell)
            for key, facet in pc.facets.items():
                if key in face_keys:
                    i = face_keys.index(key)
                    nb = int(base.neighbor[t, i])
                    ring = _oriented_ring(pc, key)
                    if nb < 0 or facet.covered:
                        polys.append((copy, ring))
                    elif nb in emb.states:
                        nst = emb.states[nb]
                        for npc, ncell in zip(nst.pieces, nst.piece_cell, strict=True):
                            if nst.cell_material[ncell] or key not in npc.facets:
                                continue
                            part = _clip(ring, npc)
                            if part:
                                polys.append((copy, part))
                elif facet.covered:
                    polys.append((copy, _oriented_ring(pc, key)))
    # boundary faces of uncut tetrahedra next to a cut one (their edges may need splitting)
    bt, bi = _uncut_boundary_faces(emb, near=True)
    for t, i in zip(bt, bi, strict=True):
        copy = emb.copy_of(int(t), 0)
        ring = [base.hvert(int(base.T[t, j])) for j in _FACE_ORDER[int(i)]]
        polys.append((copy, ring))
    return polys


def _line_key(a, b):
    """Exact identity of the line through two homogeneous points: canonical integer direction
    and moment (a x d, over a's W), reduced by their gcd."""
    d = [b[k] * a[3] - a[k] * b[3] for k in range(3)]
    g = gcd(*d)
    d = [v // g for v in d]
    for v in d:
        if v != 0:
            if v < 0:
                d = [-x for x in d]
            break
    m = (a[1] * d[2] - a[2] * d[1], a[2] * d[0] - a[0] * d[2], a[0] * d[1] - a[1] * d[0], a[3])
    return tuple(d), canonical(m)


def _param(h, d):
    return Fraction(h[0] * d[0] + h[1] * d[1] + h[2] * d[2], h[3])


def _uncut_surface(emb):
    """The boundary of an uncut mesh, vectorised (no exact work needed)."""
    base = emb.topology
    bt, bi = np.nonzero(base.boundary_face)
    local = _FACE_ORDER[bi]                                           # (m, 3) local vertex ids
    copies = emb.copy_offset[bt]
    nodes = emb.copy_nodes[copies[:, None], local]
    used, inv = np.unique(nodes, return_inverse=True)
    tris = inv.reshape(nodes.shape)
    bary = np.zeros((len(bt), 3, 4))
    bary[np.arange(len(bt))[:, None], np.arange(3)[None, :], local] = 1.0
    v_elem = np.empty(len(used), dtype=np.int64)
    v_bary = np.empty((len(used), 4))
    v_elem[tris.ravel()] = np.repeat(copies, 3)
    v_bary[tris.ravel()] = bary.reshape(-1, 4)
    pts = emb.mesh.p.T[used]
    return MaterialSurface(points=pts, triangles=tris, triangle_element=copies,
                           triangle_bary=bary, triangle_piece=emb.pieces[copies],
                           vertex_element=v_elem, vertex_bary=v_bary,
                           element_nodes=emb.copy_nodes,
                           exact_points=[homogeneous_from_floats(q) for q in pts])


def _far_triangles(emb, reg):
    """Boundary faces of uncut tetrahedra away from every cut, vectorised.

    Their edges are shared only with other uncut tetrahedra, so no vertex can lie inside them;
    their vertices are mesh nodes, keyed ``(rest point, (node,))`` like everywhere else.
    """
    bt, bi = _uncut_boundary_faces(emb, near=False)
    local = _FACE_ORDER[bi]                                           # (m, 3)
    copies = emb.copy_offset[bt].astype(np.int64)
    tris = reg.node_vertices(copies, local)
    bary = np.zeros((len(bt), 3, 4))
    bary[np.arange(len(bt))[:, None], np.arange(3)[None, :], local] = 1.0
    return tris, copies, bary


def extract_surface(emb):
    """Build the :class:`MaterialSurface` of an embedded mesh."""
    if not emb.states:
        return _uncut_surface(emb)
    reg = VertexKeys(emb)
    polys = []
    for copy, ring in _polygons(emb):
        polys.append((copy, [reg.get(copy, h) for h in ring]))
    far = _far_triangles(emb, reg)
    # group edges by supporting line; sort each line's vertices once by their parameter
    on_line = defaultdict(dict)
    edge_line = {}
    for _, ids in polys:
        n = len(ids)
        for k in range(n):
            a, b = ids[k], ids[(k + 1) % n]
            lk = _line_key(reg.points[a], reg.points[b])
            edge_line[a, b] = lk
            for v in (a, b):
                if v not in on_line[lk]:
                    on_line[lk][v] = _param(reg.points[v], lk[0])
    sorted_line = {lk: sorted((t, v) for v, t in vs.items()) for lk, vs in on_line.items()
                   if len(vs) > 2}
    tris, tri_elem = [], []
    for copy, ids in polys:
        n = len(ids)
        full, split = [], False
        for k in range(n):
            a, b = ids[k], ids[(k + 1) % n]
            full.append(a)
            lk = edge_line[a, b]
            line = sorted_line.get(lk)
            if line is None:
                continue
            ta, tb = on_line[lk][a], on_line[lk][b]
            lo, hi = min(ta, tb), max(ta, tb)
            start = bisect_right(line, (lo, float("inf")))
            mids = []
            for tv, v in line[start:]:
                if tv >= hi:
                    break
                if reg.index.get(reg.key(copy, reg.points[v])) == v:
                    mids.append((tv, v))
            if mids:
                split = True
                if ta > tb:
                    mids.reverse()
                full.extend(v for _, v in mids)
        if split:
            c = reg.get(copy, centroid([reg.points[v] for v in ids]))
            m = len(full)
            for k in range(m):
                tris.append((c, full[k], full[(k + 1) % m]))
                tri_elem.append(copy)
        else:
            for k in range(1, n - 1):
                tris.append((ids[0], ids[k], ids[k + 1]))
                tri_elem.append(copy)
    pts = reg.float_points()
    tris = np.array(tris, dtype=np.int64).reshape(-1, 3)
    tri_elem = np.array(tri_elem, dtype=np.int64)
    tri_bary = reg.cell_bary(tris, tri_elem)
    far_tris, far_elem, far_bary = far
    tris = np.vstack([tris, far_tris])
    tri_elem = np.concatenate([tri_elem, far_elem])
    tri_bary = np.concatenate([tri_bary, far_bary])
    return MaterialSurface(
        points=pts, triangles=tris, triangle_element=tri_elem, triangle_bary=tri_bary,
        triangle_piece=emb.pieces[tri_elem] if len(tri_elem) else np.zeros(0, dtype=np.int64),
        vertex_element=np.array(reg.elem, dtype=np.int64),
        vertex_bary=np.array(reg.bary).reshape(-1, 4), element_nodes=emb.copy_nodes,
        exact_points=list(reg.points))

