"""The fast paths of the first cut (building the embedded mesh of a large box and cutting it
once) give what the plain paths they replace give.

Each is compared with the plain one: the compiled union-find with scipy's connected components,
the compiled face pairing with the sort of packed face keys, the copy of a mesh cutfem checked
with the checks run again (and a mesh changed since is checked, and rejected when invalid), the
face planes of axis-aligned faces with one exact plane per face, the per-state classification
of the glue with the per-face one; and the whole first cut with every fast path on against every
one off: piece counts, exact volumes, element_parent, the glued node numbering and origins.
"""

from __future__ import annotations

import numpy as np
import pytest
import skfem
from conftest import check_face_planes_one_per_face

import cutfem
import cutfem.cutting.gc_pause as gc_pause
import cutfem.cutting.glue as glue
import cutfem.cutting.nodes as nodes
import cutfem.cutting.rest_topology as rest_topology
import cutfem.cutting.simplex_topology as simplex_topology
import cutfem.mesh_input as mesh_input
from cutfem.cutting.checks import check_invariants
from cutfem.cutting.compiled import available
from cutfem.cutting.rest_topology import FACE_VERTICES
from cutfem.cutting.topology2d import EDGE_VERTICES
from cutfem.errors import MeshError
from cutfem.examples import plane_square

needs_kernel = pytest.mark.skipif(not available(), reason="the compiled kernel is not built")


def _random_graph(seed: int):
    rng = np.random.default_rng(seed)
    n = int(rng.choice([0, 1, 7, 300, 5000]))
    e = int(rng.integers(0, 2 * n + 1)) if n else 0
    a, b = rng.integers(0, max(n, 1), e), rng.integers(0, max(n, 1), e)
    if e:
        a[: e // 5] = b[: e // 5]                        # self-loops
        a[e // 5: e // 4], b[e // 5: e // 4] = b[:e // 4 - e // 5], a[:e // 4 - e // 5]  # both ways
    return n, a, b


@needs_kernel
@pytest.mark.parametrize("seed", range(12))
def test_compiled_components_equal_scipy(seed):
    """Union-find labels against scipy's on random graphs (empty, isolated vertices,
    self-loops, duplicate and reversed edges, long chains): the same count, the same label of
    every vertex (components numbered by least vertex)."""
    n, a, b = _random_graph(seed)
    if seed % 3 == 2 and n > 1:                          # a long chain in random order
        perm = np.random.default_rng(seed).permutation(n)
        a, b = perm[:-1], perm[1:]
    count, labels = glue.graph_components(n, a, b, compiled=True)
    want_count, want = glue.graph_components(n, a, b, compiled=False)
    assert count == want_count
    assert np.array_equal(labels, want)


def _tet_meshes():
    yield "6tet", cutfem.box_mesh((1.0, 0.7, 1.3), (4, 3, 5), "6tet")
    yield "5tet", cutfem.box_mesh((1, 1, 1), (3, 4, 2), "5tet")
    yield "bcc", cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")
    yield "perturbed", cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet", perturb=0.2, seed=3)


@needs_kernel
@pytest.mark.parametrize("name", ["6tet", "5tet", "bcc", "perturbed"])
def test_compiled_face_structure_equals_sorted_keys(name):
    """The compiled face pairing against the sort of packed face keys: every array equal
    (values, dtype, shape), on the mesh, its elements shuffled, and as int64."""
    mesh = dict(_tet_meshes())[name]
    T = np.ascontiguousarray(mesh.t.T)
    shuffled = T[np.random.default_rng(0).permutation(len(T))]
    for elements in (T, shuffled, shuffled.astype(np.int64)):
        _same_faces(elements, FACE_VERTICES, mesh.p.shape[1])


@needs_kernel
def test_compiled_face_structure_in_2d_and_odd_meshes():
    """Triangles, a face shared by three tetrahedra (neither boundary nor pair), a lone
    element, an unused node and one node in very many elements (a large bucket)."""
    tri = cutfem.box_mesh((1, 1), (5, 4))
    _same_faces(np.ascontiguousarray(tri.t.T), EDGE_VERTICES, tri.p.shape[1])
    _same_faces(np.array([[0, 1, 2, 3], [0, 1, 2, 4], [1, 0, 2, 5], [5, 6, 7, 9]]),
                FACE_VERTICES, 10)
    fan = 300
    ring = np.arange(1, fan + 1)
    _same_faces(np.column_stack([np.zeros(fan, int), ring, np.roll(ring, -1),
                                 np.full(fan, fan + 1)]), FACE_VERTICES, fan + 2)


@needs_kernel
@pytest.mark.parametrize("name", ["6tet", "bcc", "2d", "odd"])
def test_compiled_node_elements_equal_a_stable_sort(name):
    """The elements around each node by the compiled counting sort against the stable sort
    of the slots (an unused node, int32 and int64 elements)."""
    if name == "2d":
        T, n = np.ascontiguousarray(cutfem.box_mesh((1, 1), (4, 3)).t.T), 20
    elif name == "odd":
        T, n = np.array([[0, 1, 2, 3], [0, 1, 2, 4], [1, 0, 2, 5], [5, 6, 7, 9]]), 11
    else:
        mesh = dict(_tet_meshes())[name]
        T, n = np.ascontiguousarray(mesh.t.T), mesh.p.shape[1]
    for elements in (T, T[::-1].astype(np.int64)):
        got = nodes.node_elements(elements, n, compiled=True)
        want = nodes.node_elements(elements, n, compiled=False)
        for x, y in zip(got, want, strict=True):
            assert x.dtype == y.dtype and np.array_equal(x, y)


def _same_faces(T, face_vertices, n_nodes):
    got = simplex_topology.face_structure(T, face_vertices, n_nodes, compiled=True)
    want = simplex_topology.face_structure(T, face_vertices, n_nodes, compiled=False)
    for x, y in zip(got, want, strict=True):
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y)


@pytest.mark.parametrize("pattern", ["6tet", "5tet", "bcc"])
def test_checked_mesh_is_copied_as_the_checks_would_return_it(pattern):
    """A mesh cutfem built valid is taken without the checks: the same arrays (values, types)
    as the checks give, in a copy (no memory shared with the caller's mesh)."""
    mesh = cutfem.box_mesh((1, 1, 1), (3, 2, 2), pattern)
    assert mesh_input.is_checked(mesh)
    fast = mesh_input.as_tet_mesh(mesh)
    plain = mesh_input.make_tet_mesh(mesh.p.T, mesh.t.T)
    for a, b in ((fast.p, plain.p), (fast.t, plain.t)):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert not np.shares_memory(fast.p, mesh.p) and not np.shares_memory(fast.t, mesh.t)
    tri = cutfem.box_mesh((1, 1), (3, 2))
    assert mesh_input.is_checked(tri)
    assert np.array_equal(mesh_input.as_tri_mesh(tri).t, mesh_input.make_tri_mesh(
        tri.p.T, tri.t.T).t)


def _inverted(mesh):
    mesh.t[[2, 3], 5] = mesh.t[[3, 2], 5]


def _flat(mesh):
    a, b, c, _ = mesh.t[:, 0]
    mesh.p[:, mesh.t[3, 0]] = (mesh.p[:, a] + mesh.p[:, b]) / 2 + 0 * mesh.p[:, c]


def _out_of_range(mesh):
    mesh.t[0, 0] = mesh.p.shape[1] + 3


def _replaced(mesh):
    t = mesh.t.copy()
    t[[1, 2], 0] = t[[2, 1], 0]
    object.__setattr__(mesh, "t", t)


@pytest.mark.parametrize("change", [_inverted, _flat, _out_of_range, _replaced])
def test_box_mesh_changed_by_the_user_is_checked_again(change):
    """A box mesh whose arrays the user changed after box_mesh (in place, or replaced) is no
    longer taken as checked: EmbeddedMesh rejects it as the checks do."""
    mesh = cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet")
    change(mesh)
    assert not mesh_input.is_checked(mesh)
    with pytest.raises(MeshError):
        cutfem.EmbeddedMesh(mesh)


def test_a_mesh_the_user_built_is_checked():
    """An skfem mesh built by the user (never checked by cutfem) is checked, even when its
    arrays equal those of a checked mesh; and a checked mesh restored to its checked arrays
    is taken again."""
    good = cutfem.box_mesh((1, 1, 1), (2, 2, 2), "6tet")
    t = good.t.copy()
    t[[2, 3], 1] = t[[3, 2], 1]
    user = skfem.MeshTet(good.p.copy(), t, validate=False)
    assert not mesh_input.is_checked(user)
    with pytest.raises(MeshError, match="inverted"):
        cutfem.EmbeddedMesh(user)
    same = skfem.MeshTet(good.p.copy(), good.t.copy(), validate=False)
    assert not mesh_input.is_checked(same)
    saved = good.t.copy()
    _inverted(good)
    assert not mesh_input.is_checked(good)
    good.t[...] = saved
    assert mesh_input.is_checked(good)


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (0.1, -0.37, 1 / 3)])
def test_axis_aligned_face_planes_equal_one_plane_per_face(origin):
    """Face planes of faces whose nodes share one coordinate, made once per value, against
    plane_through of every face's nodes: the same key and the same orientation for every face
    (the 6tet grid has many such faces, in every axis), and the ids and sides of face_ids."""
    mesh = cutfem.box_mesh((1.0, 0.7, 1.3), (4, 3, 3), "6tet", origin=origin)
    fast = check_face_planes_one_per_face(mesh, seed=5)
    nodes = np.sort(fast.T[:, FACE_VERTICES], axis=2).reshape(-1, 3)
    axis = rest_topology._shared_axis(fast.X, nodes)
    assert all((axis == a).sum() > 10 for a in range(3)) and (axis < 0).sum() > 10


def test_side_kinds_equal_the_per_face_classification():
    """The glue's classification of each face's two states, one per distinct state, against
    the per-face test it replaces (carved: no material; flat: uncut or a flat state of the
    mesh's plane table; other)."""
    mesh = cutfem.box_mesh((1, 1, 1), (5, 5, 5), "6tet")
    emb = cutfem.EmbeddedMesh(mesh).cut(plane_square([0.51, 0.5, 0.5], [1, 0.2, 0.1], 2.0))
    top = emb.topology
    box = np.array([[0.3, 0.3, 0.3], [0.7, 0.7, 0.7]])
    emb = emb.carve(_box_soup(*box))
    faces = np.arange(len(top.pair_t1))
    sa = [emb.states.get(int(t)) for t in top.pair_t1[faces]]
    sb = [emb.states.get(int(t)) for t in top.pair_t2[faces]]
    kind_a, kind_b = glue._side_kinds(top, sa, sb)

    def plain(st):
        if st is not None and not any(st.cell_material):
            return glue._CARVED
        if st is None or (st.flat is not None and st.flat.table is top.planes):
            return glue._FLAT
        return glue._OTHER
    assert kind_a.tolist() == [plain(s) for s in sa]
    assert kind_b.tolist() == [plain(s) for s in sb]
    assert set(kind_a.tolist()) | set(kind_b.tolist()) >= {glue._CARVED, glue._FLAT}


def _box_soup(lo, hi):
    """A closed axis-aligned box surface (outward triangles)."""
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                  for z in (lo[2], hi[2])], float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = [t for a, b, c2, d in quads for t in ((a, b, c2), (a, c2, d))]
    return c, np.array(tris)


def _plain_paths(monkeypatch):
    """Every fast path of the first cut off: scipy components, the sorted face keys, the
    checks run on every mesh, no axis-aligned face planes."""
    monkeypatch.setattr(glue, "kernel_module", lambda: None)
    monkeypatch.setattr(simplex_topology, "kernel_module", lambda: None)
    monkeypatch.setattr(nodes, "kernel_module", lambda: None)
    monkeypatch.setattr(mesh_input, "is_checked", lambda mesh: False)
    monkeypatch.setattr(rest_topology, "_shared_axis",
                        lambda X, nodes: np.full(len(nodes), -1, dtype=np.int64))


def _first_cut(pattern, surface):
    mesh = cutfem.box_mesh((1, 1, 1), (5, 4, 4), pattern)
    emb = cutfem.EmbeddedMesh(mesh)
    return emb, emb.cut(surface)


@needs_kernel
@pytest.mark.parametrize("pattern", ["6tet", "5tet", "bcc"])
@pytest.mark.parametrize("surface", [([0.5037, 0.5, 0.5], [1.0, 0.1, 0.05], 2.0),
                                     ([0.5, 0.5, 0.5], [1.0, 0.0, 0.0], 2.0)])
def test_first_cut_with_every_fast_path_equals_every_plain_path(pattern, surface, monkeypatch):
    """The uncut mesh and its first cut (a tilted plane, and a plane on grid faces), built with
    the fast paths and with the plain ones: the same pieces, element_parent, cells, exact
    volume of every copy, glued node numbering, node parents, origins and topology."""
    fast = _first_cut(pattern, plane_square(*surface))
    with monkeypatch.context() as m:
        _plain_paths(m)
        plain = _first_cut(pattern, plane_square(*surface))
    for a, b in zip(fast, plain, strict=True):
        assert a.n_elements == b.n_elements and a.n_pieces == b.n_pieces
        for attr in ("element_parent", "copy_cell", "copy_nodes", "node_parent", "pieces",
                     "material_volume", "copy_origin", "node_origin", "changed"):
            assert np.array_equal(getattr(a, attr), getattr(b, attr)), attr
        assert [a.material_volume_exact(c) for c in range(a.n_elements)] == [
            b.material_volume_exact(c) for c in range(b.n_elements)]
        assert np.array_equal(a.mesh.p, b.mesh.p) and np.array_equal(a.mesh.t, b.mesh.t)
        ta, tb = a.topology, b.topology
        for attr in ("tet_face", "boundary_face", "pair_t1", "pair_i1", "pair_t2", "pair_i2",
                     "local1", "local2", "tet_pair", "neighbor", "volume"):
            assert np.array_equal(getattr(ta, attr), getattr(tb, attr)), attr
        assert check_invariants(a) == []
    assert fast[1].n_elements > fast[0].n_elements


def test_tet_volumes_equal_the_cross_product_formula():
    """The float volumes with the cross product written out, against ``np.cross`` and
    ``np.einsum`` as before: the same floats (random tetrahedra over many scales, a grid)."""
    from cutfem.cutting.rest_topology import tet_volumes
    rng = np.random.default_rng(7)
    XT = rng.standard_normal((20000, 4, 3)) * 10.0 ** rng.integers(-8, 9, (20000, 1, 1))
    mesh = cutfem.box_mesh((1, 1, 1), (4, 4, 4), "5tet", origin=(0.1, 0.2, 0.3))
    for xt in (XT, mesh.p.T[mesh.t.T]):
        a, b, c, d = (xt[:, i] for i in range(4))
        want = np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) / 6.0
        assert np.array_equal(tet_volumes(xt), want)


def test_collector_paused_restores_the_collector():
    """The garbage collector is off inside the block and as it was after it, also when the
    block raises and when it was off before."""
    import gc
    assert gc.isenabled()
    with gc_pause.collector_paused():
        assert not gc.isenabled()
    assert gc.isenabled()
    with pytest.raises(ValueError), gc_pause.collector_paused():
        raise ValueError
    assert gc.isenabled()
    gc.disable()
    try:
        with gc_pause.collector_paused():
            pass
        assert not gc.isenabled()
    finally:
        gc.enable()


def _collapse_and_reference(T, n_nodes):
    """The uncut slot grouping of NodeCollapse, and the same ranked from scratch: scipy's
    components of the slots joined across every interior face, ranked within their node."""
    T = np.asarray(T)
    k = T.shape[1]
    fv = FACE_VERTICES if k == 4 else EDGE_VERTICES
    _, _, t1, i1, t2, _, local2, tet_pair, _ = simplex_topology.face_structure(
        T, fv, n_nodes, compiled=False)
    got = nodes.NodeCollapse(T, n_nodes, t1, t2, fv[i1], local2, tet_pair)
    rows, cols = (k * t1[:, None] + fv[i1]).ravel(), (k * t2[:, None] + local2).ravel()
    labels = glue.graph_components(k * len(T), rows, cols, compiled=False)[1]
    rank, parents, counts = nodes._groups(labels, T.ravel(), np.arange(T.size))
    count = np.zeros(n_nodes, dtype=np.int64)
    count[parents] = counts
    return got, rank.reshape(T.shape), count


@pytest.mark.parametrize("case", ["6tet", "bcc", "2d", "bowtie", "edge", "bowtie+unused"])
def test_uncut_groups_equal_the_ranked_components(case):
    """One group per node where every node star is joined through faces (box meshes), taken
    without ranking, against the ranked components; meshes whose stars are not joined (two
    tetrahedra on one vertex, on one edge; one with an unused node and as many groups as
    nodes) take the ranking, with the same result."""
    T, n = {"bowtie": ([[0, 1, 2, 3], [0, 4, 5, 6]], 7),
            "edge": ([[0, 1, 2, 3], [0, 1, 4, 5]], 6),
            "bowtie+unused": ([[0, 1, 2, 3], [0, 4, 5, 6]], 8)}.get(case, (None, None))
    if case in ("6tet", "bcc"):
        mesh = cutfem.box_mesh((1, 1, 1), (3, 2, 2), case)
        T, n = mesh.t.T, mesh.p.shape[1]
    elif case == "2d":
        mesh = cutfem.box_mesh((1, 1), (4, 3))
        T, n = mesh.t.T, mesh.p.shape[1]
    got, rank, count = _collapse_and_reference(T, n)
    assert np.array_equal(got.base_rank, rank) and np.array_equal(got.base_count, count)
    assert got.base_rank.dtype == rank.dtype and got.base_count.dtype == count.dtype
    if case in ("bowtie", "edge", "bowtie+unused"):
        assert count.max() == 2


def test_a_cut_leaves_the_collector_as_it_was():
    """A cut holds the collector off while it runs and restores it, also when it fails."""
    import gc
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (2, 2, 2), "6tet"))
    emb.cut(plane_square([0.5, 0.5, 0.5], [1.0, 0.2, 0.1], 2.0))
    assert gc.isenabled()
    with pytest.raises(cutfem.errors.CutfemError):
        emb.cut((np.zeros((3, 3)), np.array([[0, 1, 5]])))
    assert gc.isenabled()
