"""The vectorised construction of the rest topology against plain references: face ranks as
``np.unique(axis=0)`` gives them, and the face pairing, neighbours and shared-vertex indices
worked out face by face in Python."""

import numpy as np
import pytest

import cutfem
from cutfem.cutting.rest_topology import FACE_VERTICES, RestTopology
from cutfem.cutting.simplex_topology import SimplexTopology, _face_ranks
from cutfem.cutting.topology2d import EDGE_VERTICES


def _plain_topology(T: np.ndarray, face_vertices: np.ndarray) -> dict:
    """Faces, pairs and neighbours by a dict of sorted vertex tuples, element by element."""
    m, k = T.shape
    seen: dict[tuple, list] = {}
    for t in range(m):
        for i in range(k):
            seen.setdefault(tuple(sorted(T[t, face_vertices[i]].tolist())), []).append((t, i))
    rank = {f: r for r, f in enumerate(sorted(seen))}
    tet_face = np.array([[rank[tuple(sorted(T[t, face_vertices[i]].tolist()))]
                          for i in range(k)] for t in range(m)])
    pairs = sorted((seen[f] for f in sorted(seen) if len(seen[f]) == 2),
                   key=lambda s: s[0][0])                 # by first element, then by rank
    neighbor = -np.ones((m, k), dtype=np.int64)
    local2 = []
    for (a, i), (b, j) in pairs:
        neighbor[a, i], neighbor[b, j] = b, a
        local2.append([T[b].tolist().index(v) for v in T[a, face_vertices[i]].tolist()])
    return {"tet_face": tet_face, "neighbor": neighbor,
            "pair_t1": np.array([p[0][0] for p in pairs]),
            "pair_i1": np.array([p[0][1] for p in pairs]),
            "pair_t2": np.array([p[1][0] for p in pairs]),
            "pair_i2": np.array([p[1][1] for p in pairs]),
            "local2": np.array(local2).reshape(-1, k - 1),
            "boundary_face": np.array([[len(seen[tuple(sorted(T[t, face_vertices[i]].tolist()))])
                                        == 1 for i in range(k)] for t in range(m)])}


MESHES = {
    "6tet": lambda: cutfem.box_mesh((1, 1, 1), (3, 2, 4), "6tet"),
    "5tet": lambda: cutfem.box_mesh((1, 2, 1), (3, 3, 2), "5tet"),
    "bcc": lambda: cutfem.box_mesh((1, 1, 1), (2, 3, 2), "bcc"),
    "perturbed": lambda: cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet", perturb=0.1, seed=1),
    "2tri-alt": lambda: cutfem.box_mesh((1, 1), (4, 3), "2tri-alt"),
    "4tri": lambda: cutfem.box_mesh((2, 1), (3, 2), "4tri"),
}


@pytest.mark.parametrize("name", sorted(MESHES))
def test_topology_equals_the_plain_face_by_face_construction(name):
    mesh = MESHES[name]()
    three = mesh.t.shape[0] == 4
    top = RestTopology(mesh) if three else SimplexTopology(mesh, EDGE_VERTICES)
    ref = _plain_topology(top.T, FACE_VERTICES if three else EDGE_VERTICES)
    for key, want in ref.items():
        assert np.array_equal(getattr(top, key), want), key
    assert np.array_equal(top.local1, (FACE_VERTICES if three else EDGE_VERTICES)[top.pair_i1])
    assert np.array_equal(top.lo, top.X[top.T].min(axis=1))
    assert np.array_equal(top.hi, top.X[top.T].max(axis=1))


def test_face_ranks_are_those_of_unique_rows():
    """Random sorted rows with repeats (up to four of a face), ranks and counts against
    np.unique(axis=0), the order grouping the faces by rank; and the fallback for node
    counts too large for one int64 key."""
    rng = np.random.default_rng(5)
    faces = np.sort(rng.integers(0, 40, size=(3000, 3)), axis=1)
    faces = np.vstack([faces, faces[:500], faces[:100], faces[:50]])
    _, inv, counts = np.unique(faces, axis=0, return_inverse=True, return_counts=True)
    for n_nodes in (40, 2 ** 22):
        got_inv, got_counts, order = _face_ranks(faces, n_nodes)
        assert np.array_equal(got_inv, inv.reshape(-1))
        assert np.array_equal(got_counts, counts)
        assert np.all(np.diff(got_inv[order]) >= 0)
        assert sorted(order.tolist()) == list(range(len(faces)))
