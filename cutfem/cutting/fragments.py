"""Fragments: simplices tiling the material of every copy of an embedded mesh.

The fragment quadrature integrates over the material of each copy only; it needs the material
as simplices in rest space. An uncut element is its own fragment; the material pieces of a cut
one are fanned into tetrahedra (3D convex pieces) or triangles (2D convex polygons).
"""

from __future__ import annotations

import numpy as np

from ..geometry.polygon import ConvexPolygon
from ..geometry.polyhedron import signed_tet_volume


def fragments(emb) -> tuple[np.ndarray, np.ndarray]:
    """Simplices tiling the material of every copy.

    Returns
    -------
    elements : ndarray (k,)
        Copy (element of ``emb.mesh``) that each simplex belongs to.
    vertices : ndarray (k, d + 1, d)
        Rest-space vertices of the simplices, positively oriented.
    """
    top = emb.topology
    cut = np.zeros(emb.n_elements, dtype=bool)
    elems, verts = [], []
    for t, st in emb.states.items():
        for c in st.material_cells():
            k = emb.copy_of(t, c)
            cut[k] = True
            for pc in st.cell_pieces(c):
                simplices = polygon_triangles(pc) if isinstance(pc, ConvexPolygon) else (
                    piece_tets(pc))
                elems.extend([k] * len(simplices))
                verts.extend(simplices)
    plain = np.flatnonzero(~cut)
    e = np.concatenate([plain, np.array(elems, dtype=np.int64)])
    v = top.X[top.T[emb.element_parent[plain]]]
    if verts:
        v = np.concatenate([v, np.array(verts)])
    return e, v


def piece_tets(pc) -> list[np.ndarray]:
    """A convex piece fanned into positively oriented tetrahedra (float vertices)."""
    apex = pc.verts[0]
    out = []
    fa = np.array([apex[0] / apex[3], apex[1] / apex[3], apex[2] / apex[3]])
    for key in pc.facets:
        if key in pc.vplanes[0]:
            continue
        ring = [pc.verts[i] for i in pc.facet_polygon(key)]
        rf = [np.array([v[0] / v[3], v[1] / v[3], v[2] / v[3]]) for v in ring]
        for k in range(1, len(ring) - 1):
            tet = np.array([fa, rf[0], rf[k], rf[k + 1]])
            if signed_tet_volume(apex, ring[0], ring[k], ring[k + 1]) < 0:
                tet = tet[[0, 2, 1, 3]]
            out.append(tet)
    return out


def polygon_triangles(pc: ConvexPolygon) -> list[np.ndarray]:
    """A convex polygon fanned from its first vertex into counter-clockwise triangles."""
    f = np.asarray(pc.fverts)
    return [f[[0, j, j + 1]] for j in range(1, len(f) - 1)]
