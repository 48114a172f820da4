"""The vectorised construction of the rest topology against plain references: face ranks as
``np.unique(axis=0)`` gives them, and the face pairing, neighbours and shared-vertex indices
worked out face by face in Python."""

import numpy as np
import pytest
from conftest import check_face_planes_one_per_face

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


def _plain_splice(old, offset, tets, segments):
    """The reference: the untouched runs and the new segments concatenated one by one."""
    parts, prev = [], 0
    for t, seg in zip(tets.tolist(), segments, strict=True):
        parts.append(old[..., prev:offset[t]])
        parts.append(np.asarray(seg, dtype=old.dtype).reshape(old.shape[:-1] + (-1,)))
        prev = int(offset[t + 1])
    parts.append(old[..., prev:])
    return np.concatenate(parts, axis=-1)


@pytest.mark.parametrize("path", ["runs", "masked"])
@pytest.mark.parametrize("seed", range(6))
def test_splice_equals_the_run_by_run_concatenation(seed, path, monkeypatch):
    """Random copy layouts (tetrahedra with 0 to 3 copies), random changed sets (none, the
    first, the last, all), 1D and (4, n) per-copy arrays; by slices (few changed tetrahedra)
    and by masks (many)."""
    from cutfem.cutting import copies
    from cutfem.cutting.copies import splice

    monkeypatch.setattr(copies, "RUNS_MAX", 10**9 if path == "runs" else -1)
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 40))
    counts = rng.integers(0, 4, m)
    offset = np.r_[0, np.cumsum(counts)]
    choice = [np.zeros(0, dtype=np.int64), np.array([0]), np.array([m - 1]), np.arange(m),
              np.flatnonzero(rng.random(m) < 0.3)][seed % 5]
    new_counts = rng.integers(0, 4, len(choice))
    for shape in ((), (4,)):
        old = rng.integers(0, 1000, shape + (int(offset[-1]),))
        segments = [rng.integers(-99, 0, shape + (int(c),)) for c in new_counts]
        flat = (np.concatenate(segments, axis=-1) if segments
                else np.zeros(shape + (0,), dtype=np.int64))
        got = splice(old, offset, choice, flat, new_counts)
        assert np.array_equal(got, _plain_splice(old, offset, choice, segments))


@pytest.mark.parametrize("normal", [(1.0, 0.1, 0.05), (1.0, 0.0, 0.0)])
def test_scan_and_spatial_index_give_the_same_cut(monkeypatch, normal):
    """A cut whose polygons' boxes take the scan, and the same cut through the spatial index
    for every polygon: the same tetrahedra, cells, copies and nodes (a tilted plane, and one
    on a grid plane, which touches element boxes on their sides)."""
    from cutfem.cutting.simplex_topology import SimplexTopology
    from cutfem.examples import plane_square
    mesh = cutfem.box_mesh((1, 1, 1), (6, 6, 6), "6tet")
    centre = [0.5037, 0.5, 0.5] if normal[1] else [0.5, 0.5, 0.5]
    surface = plane_square(centre, list(normal), 2.0)
    got = {}
    for share in (-1.0, 2.0):                     # always scan, never scan
        monkeypatch.setattr(SimplexTopology, "SCAN_FRACTION", share)
        cut = cutfem.EmbeddedMesh(mesh).cut(surface)
        got[share] = cut
    a, b = got[-1.0], got[2.0]
    assert a.cut_tetrahedra() == b.cut_tetrahedra() and len(a.cut_tetrahedra()) > 0
    assert np.array_equal(a.changed, b.changed)
    for key in ("element_parent", "copy_cell", "node_parent", "copy_origin", "node_origin"):
        assert np.array_equal(getattr(a, key), getattr(b, key)), key
    assert np.array_equal(a.mesh.t, b.mesh.t)
    assert [a.material_volume_exact(k) for k in range(a.n_elements)] == [
        b.material_volume_exact(k) for k in range(b.n_elements)]


@pytest.mark.parametrize("labels", [[0, 0, 1, 0, 2, 1], [1, 0, 0], [0, 2, 1, 1], [0, 1, -1],
                                    [3, 3, 0], [0], []])
def test_first_uses_are_those_of_unique(labels):
    """The shortcut for labels numbered by first use, and the sort for any others."""
    from cutfem.cutting.nodes import _first_uses
    labels = np.array(labels, dtype=np.int64)
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    got_first, got_inverse = _first_uses(labels)
    assert np.array_equal(got_first, first) and np.array_equal(got_inverse, inverse.reshape(-1))


@pytest.mark.parametrize("pattern,origin", [("6tet", (0.5037, -0.25, 1.0 / 3.0)),
                                            ("5tet", (0.0, 0.0, 0.0)), ("bcc", (0.1, 0.2, 0.3))])
def test_face_planes_by_coplanar_groups_equal_one_plane_per_face(pattern, origin):
    """Face planes made once per float-coplanar group and checked exactly (grids: many faces
    share a plane, many only look as if they did) against plane_through of each face's
    ascending nodes: the same plane keys, the same orientation of each key, and the
    per-tetrahedron ids and sides of face_ids."""
    check_face_planes_one_per_face(cutfem.box_mesh((1.0, 0.7, 1.3), (5, 4, 3), pattern,
                                                   origin=origin), seed=2)


@pytest.mark.parametrize("seed", range(4))
def test_candidates_per_node_equal_per_element_vertex(seed):
    """The broad phase's plane-side filter worked out per node and gathered, against the same
    filter per element vertex, for random polygons large and small, some on grid planes."""
    from cutfem.cutting.broadphase import candidates
    mesh = cutfem.box_mesh((1, 1, 1), (6, 5, 4), "6tet", perturb=0.1 * (seed % 2), seed=seed)
    top = RestTopology(mesh)
    rng = np.random.default_rng(seed)
    for _ in range(20):
        c, u, v = rng.random(3), rng.standard_normal(3), rng.standard_normal(3)
        if rng.random() < 0.3:
            c[rng.integers(3)], u, v = 0.5, np.eye(3)[[1, 2, 0][seed % 3]], np.eye(3)[seed % 3]
        size = rng.choice([0.05, 0.4, 2.0])
        poly = c + size * np.array([u, v, -u, -v], float)
        a = candidates(top.lo, top.hi, top.XT, poly)
        b = candidates(top.lo, top.hi, top.XT, poly, None, (top.X, top.T))
        assert np.array_equal(a, b)
