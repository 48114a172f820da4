"""Shared helpers for the cutting tests."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from cutfem import merge_surfaces as merge  # noqa: F401  (re-exported for the tests)
from cutfem.examples import plane_square


def square(axis: int, x: float, lo: float = -1.0, hi: float = 3.0):
    """Two triangles spanning the plane ``coord[axis] = x`` over [lo, hi]^2 (exact corners for
    dyadic inputs)."""
    centre = np.full(3, 0.5 * (lo + hi))
    centre[axis] = x
    return plane_square(centre, np.eye(3)[axis], 0.5 * (hi - lo))


def octahedron(c, r):
    """Closed, outward oriented octahedron of centre c and radius r."""
    c = np.asarray(c, float)
    p = np.array([[r, 0, 0], [-r, 0, 0], [0, r, 0], [0, -r, 0], [0, 0, r], [0, 0, -r]]) + c
    t = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                  [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return p, t


def mesh_from_args(args):
    """Box mesh of the unit cube from a (pattern, cells per edge, perturb, seed) tuple."""
    import cutfem

    pattern, n, perturb, seed = args
    return cutfem.box_mesh((1, 1, 1), (n, n, n), pattern, perturb=perturb, seed=seed)


def soup_of(tris):
    """(points, triangles) of a list of triangles given by their three vertices."""
    pts = np.array([p for t in tris for p in t], float)
    return pts, np.arange(len(pts)).reshape(-1, 3)


def triangle_areas(tri) -> np.ndarray:
    """Areas of the triangles of a ``skfem.MeshTri``."""
    X = tri.p[:, tri.t]
    u, v = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    return 0.5 * np.abs(u[0] * v[1] - u[1] * v[0])


def dcb_problem(emb):
    """The double cantilever beam of the validation report on a cut mesh (P2, fragment
    integration, aluminium E = 70000 MPa, nu = 0, clamped at x-, opening load)."""
    from cutfem.fem import LinearElastic
    from cutfem.validation.cases import _common, dcb

    pb = _common.problem(emb, LinearElastic.from_E_nu(70000.0, 0.0), 2, "fragment")
    pb.add_dirichlet("x-")
    dcb.load(pb)
    return pb


def dcb_energy_error(pb, u, energy_norm: float) -> float:
    """The exact energy-norm error of a DCB solution ``u`` from the work of the load on the
    exact solution: ``|u* - u|^2 = W* - 2 f.u + |u|^2`` (Galerkin)."""
    from cutfem.validation.cases import dcb

    return float(np.sqrt(dcb.WORK_REFERENCE - 2 * pb.load_vector() @ u + energy_norm**2))


def nodes_from_scratch(emb):
    """Node of every copy slot and parent of every node, by union-find over all glued faces
    (the plain computation the incremental node numbering is compared with)."""
    top = emb.topology
    plain, (cpa, cpb, cla, clb) = emb.glue_pairs()
    off = emb.copy_offset
    pa = np.concatenate([off[top.pair_t1[plain]], cpa])
    pb = np.concatenate([off[top.pair_t2[plain]], cpb])
    la = np.concatenate([top.local1[plain], cla])
    lb = np.concatenate([top.local2[plain], clb])
    n = 4 * emb.n_elements
    rows, cols = (4 * pa[:, None] + la).ravel(), (4 * pb[:, None] + lb).ravel()
    _, labels = connected_components(sp.coo_matrix((np.ones(len(rows)), (rows, cols)),
                                                   shape=(n, n)), directed=False)
    _, first = np.unique(labels, return_index=True)
    parent = top.T[emb.element_parent].ravel()[first]
    order = np.lexsort((first, parent))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[labels.reshape(-1, 4)], parent[order]


def check_face_planes_one_per_face(mesh, seed: int):
    """A mesh's face planes (however they were made) against ``plane_through`` of each face's
    ascending nodes: the same keys, the same orientation of each key, and the per-tetrahedron
    ids and sides of the one-face-at-a-time ``face_ids``. Returns the topology checked."""
    from cutfem.cutting.rest_topology import FACE_VERTICES, RestTopology
    from cutfem.geometry.exact import plane_key, plane_through
    fast, plain = RestTopology(mesh), RestTopology(mesh)
    tets = np.random.default_rng(seed).permutation(fast.n_tets)
    ids, sides, sigma = fast.face_ids_many(tets)
    for k, tet in enumerate(tets.tolist()):
        ids2, sides2, sigma2 = plain.face_ids(tet)
        assert [fast.planes.keys[i] for i in ids[k]] == [plain.planes.keys[i] for i in ids2]
        assert sides[k].tolist() == sides2 and sigma[k] == sigma2
    nodes = np.sort(fast.T[:, FACE_VERTICES], axis=2).reshape(-1, 3)
    for f, (a, b, c) in zip(fast.tet_face.ravel().tolist(), nodes.tolist(), strict=True):
        p = plane_through(fast.hvert(a), fast.hvert(b), fast.hvert(c))
        key = fast.planes.keys[fast._face_gid[f]]
        assert key == plane_key(p) and fast._face_orient[f] == (1 if key == p else -1)
        assert fast._face_keys[f] == key and fast.planes.keys[fast._face_ids[f]] == key
    return fast


def origins_from_scratch(old, new):
    """Copy and node of ``old`` that every copy and node of ``new`` comes from, by the cell
    origins of every cut tetrahedron and a scatter over every slot (the plain computation the
    derived mesh's origins are compared with)."""
    origin = old.copy_offset[new.element_parent].astype(np.int64)
    for k in range(new.n_elements):
        t, c = int(new.element_parent[k]), int(new.copy_cell[k])
        st = new.states.get(t)
        if st is not None and old.states.get(t) is not st:
            c = st.cell_origin[c]
        if t in old.states:
            origin[k] = old.copy_of(t, c)
    nodes = np.empty(new.n_nodes, dtype=np.int64)
    nodes[new.copy_nodes.ravel()] = old.copy_nodes[origin].ravel()
    return origin, nodes
