"""Material surface for the FE layer, with a fast path for uncut meshes.

``EmbeddedMesh.material_surface()`` works in exact arithmetic and costs seconds on meshes of
10^4 elements; for a mesh without cuts the material surface is the boundary of the mesh, built
here with numpy in the same :class:`~cutfem.embedded.MaterialSurface` form.
"""

from __future__ import annotations

import numpy as np


def _is_uncut(emb) -> bool:
    try:
        if len(emb.cut_tetrahedra()) > 0:
            return False
    except AttributeError:
        return False
    frac = np.asarray(emb.material_fraction, dtype=float)
    return bool(np.all(frac == 1.0)) and emb.mesh.t.shape[1] == len(emb.element_parent)


def material_surface(emb):
    """``emb.material_surface()``, computed directly from the boundary facets if uncut."""
    if not _is_uncut(emb):
        return emb.material_surface()
    from ..embedded import MaterialSurface

    mesh = emb.mesh
    t = mesh.t.T
    p = mesh.p.T
    facets = mesh.boundary_facets()
    elem = mesh.f2t[0, facets]
    tri = mesh.facets[:, facets].T.copy()
    local = np.argmax(t[elem][:, None, :] == tri[:, :, None], axis=2)
    opp = t[elem][np.arange(len(elem)), 6 - local.sum(axis=1)]
    n = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])
    flip = np.einsum("ij,ij->i", n, p[opp] - p[tri[:, 0]]) > 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    local[flip] = local[flip][:, [0, 2, 1]]
    bary = np.zeros((len(elem), 3, 4))
    bary[np.arange(len(elem))[:, None], np.arange(3)[None, :], local] = 1.0
    used, inv = np.unique(tri, return_inverse=True)
    inv = inv.reshape(tri.shape)
    v_elem = np.empty(len(used), dtype=np.int64)
    v_bary = np.empty((len(used), 4))
    v_elem[inv.ravel()] = np.repeat(elem, 3)
    v_bary[inv.ravel()] = bary.reshape(-1, 4)
    pieces = np.asarray(emb.pieces)[elem]
    return MaterialSurface(p[used], inv, elem, bary, pieces, v_elem, v_bary, t)
