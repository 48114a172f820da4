"""The fast paths of the cutting core give what the plain computations give.

Each shortcut taken for speed is compared with an independent, from-scratch computation: the
incremental node collapse with a union-find over every glued slot of the mesh, the facet rings
carried through splits with a fresh exact angular sort, the volumes derived from a parent with
the exact fan volume, the parallel refinement with the serial one.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import nodes_from_scratch, octahedron, origins_from_scratch, square

import cutfem
import cutfem.cutting.parallel as parallel
from cutfem.cutting.checks import check_invariants
from cutfem.geometry.exact import homogeneous_from_floats, plane_key, plane_through
from cutfem.geometry.planar import projection, sort_ccw, to2d


@pytest.fixture(autouse=True)
def _reference_path(monkeypatch):
    """These tests check the shortcuts of the pure-Python path (its filters, carried rings and
    volumes); the compiled kernel is compared with it in tests/test_kernel.py."""
    monkeypatch.setenv("CUTFEM_KERNEL", "reference")


def _blade(k: int):
    x0 = 0.1 + 0.07 * k
    pts = np.array([[x0, 0.52, 0.3], [x0 + 0.07, 0.52, 0.3], [x0 + 0.07, 0.52, 0.7],
                    [x0, 0.52, 0.7]])
    return pts, np.array([[0, 1, 2], [0, 2, 3]])


def _meshes():
    """A sequence of cut meshes: progressive blade steps, crossing planes, a carve and a cut of
    the carved mesh, and a mesh whose two tetrahedra share only a vertex."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (5, 5, 5), "6tet", perturb=0.1, seed=3))
    yield "uncut", emb
    for k in range(4):
        emb = emb.cut(_blade(k))
        yield f"blade step {k}", emb
    sticks = cutfem.merge_surfaces(square(0, 0.4), square(1, 0.55), square(2, 0.45))
    yield "three planes", cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "5tet")).cut(
        sticks)
    carved = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")).carve(
        octahedron([0.51, 0.49, 0.5], 0.4))
    yield "carve", carved
    yield "carve then cut", carved.cut(square(2, 0.5))
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0],
                  [0, 0, -1.0]])
    vertex_only = cutfem.EmbeddedMesh((p, np.array([[0, 1, 2, 3], [0, 4, 6, 5]])))
    yield "vertex contact", vertex_only
    yield "vertex contact, cut", vertex_only.cut(square(0, 0.2))


@pytest.mark.parametrize("name, emb", list(_meshes()), ids=lambda v: v if isinstance(v, str)
                         else "")
def test_incremental_node_collapse_equals_union_find_over_all_faces(name, emb):
    copy_nodes, node_parent = nodes_from_scratch(emb)
    assert np.array_equal(emb.copy_nodes, copy_nodes), name
    assert np.array_equal(emb.node_parent, node_parent), name


def _cut_sequence():
    """Pairs (mesh, the mesh cut from it): blade steps, a cut at deformed positions, a cut
    touching nothing new, and a cut of a carved mesh."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (5, 5, 5), "6tet", perturb=0.1, seed=3))
    for k in range(4):
        nxt = emb.cut(_blade(k))
        yield f"blade step {k}", emb, nxt
        emb = nxt
    x = emb.mesh.p.T.copy()
    x[:, 1] += 0.05 * x[:, 0] ** 2
    yield "deformed", emb, emb.cut(square(0, 0.61), positions=x)
    yield "again", emb, emb.cut(_blade(3))
    carved = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")).carve(
        octahedron([0.51, 0.49, 0.5], 0.4))
    yield "carved, cut", carved, carved.cut(square(2, 0.5))


@pytest.mark.parametrize("name, old, new", list(_cut_sequence()),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_mesh_derived_from_the_previous_equals_the_mesh_built_from_its_states(name, old, new):
    scratch = type(new).from_states(new.topology, new.states)
    for attr in ("element_parent", "copy_cell", "copy_nodes", "node_parent", "material_volume",
                 "pieces", "copy_offset"):
        assert np.array_equal(getattr(new, attr), getattr(scratch, attr)), (name, attr)
    assert new.n_pieces == scratch.n_pieces
    assert np.array_equal(new.mesh.p, scratch.mesh.p) and np.array_equal(new.mesh.t, scratch.mesh.t)
    assert np.array_equal(new.glue_pairs()[0], scratch.glue_pairs()[0])
    got = sorted(zip(*(a.tolist() for a in new.glue_pairs()[1][:2]), strict=True))
    want = sorted(zip(*(a.tolist() for a in scratch.glue_pairs()[1][:2]), strict=True))
    assert got == want, name
    origin, nodes = origins_from_scratch(old, new)
    assert np.array_equal(new.copy_origin, origin), name
    assert np.array_equal(new.node_origin, nodes), name


def test_uncut_mesh_keeps_its_node_numbering():
    mesh = cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")
    emb = cutfem.EmbeddedMesh(mesh)
    assert np.array_equal(emb.copy_nodes, mesh.t.T)
    assert np.array_equal(emb.node_parent, np.arange(mesh.p.shape[1]))


def _fresh_ring(piece, plane):
    idx = piece.facet_vertices(plane)
    proj = projection(plane)
    order = sort_ccw([to2d(piece.verts[i], proj) for i in idx])
    return [idx[k] for k in order]


def test_rings_carried_through_splits_equal_a_fresh_sort():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (2, 2, 2), "bcc")).carve(
        octahedron([0.5, 0.52, 0.49], 0.42)).cut(square(0, 0.47))
    checked = 0
    for st in emb.states.values():
        for pc in st.pieces:
            for q in pc.facets:
                assert pc.facet_polygon(q) == _fresh_ring(pc, q)
                checked += 1
    assert checked > 500


def test_float_vertices_carried_through_splits_equal_the_rounded_exact_ones():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (2, 2, 2), "bcc", perturb=0.1,
                                              seed=2)).carve(
        octahedron([0.5, 0.52, 0.49], 0.42)).cut(square(0, 0.47))
    pieces = [pc for st in emb.states.values() for pc in st.pieces]
    assert len(pieces) > 100
    for pc in pieces:
        assert pc.fverts == tuple((v[0] / v[3], v[1] / v[3], v[2] / v[3]) for v in pc.verts)


def test_volumes_derived_from_the_parent_equal_the_fan_volume():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (1, 1, 1), "5tet"))
    piece = emb.topology.tet_piece(0)[0]
    rng = np.random.default_rng(5)
    derived, pending = 0, [piece]
    while pending and derived < 40:
        pc = pending.pop()
        normal = rng.normal(size=3)
        point = np.mean(pc.fverts, axis=0)
        plane = plane_through(*(homogeneous_from_floats(point + 0.01 * v)
                                for v in np.cross(normal, np.eye(3))))
        plus, minus = pc.split(plane, plane_key(plane))
        for half in (plus, minus):
            if half is None:
                continue
            derived += half._complement is not None
            assert half.volume() == half._exact_volume()
            pending.append(half)
    assert derived >= 20
    assert sum(p.volume() for p in pending) <= piece.volume()


def test_parallel_refinement_equals_serial(monkeypatch):
    surface = octahedron([0.5, 0.49, 0.51], 0.41)
    mesh = cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")
    monkeypatch.setattr(parallel, "PARALLEL_MIN_INSERTIONS", 0)
    monkeypatch.setattr(parallel, "PARALLEL_MIN_PER_TET", 0)
    monkeypatch.setenv("CUTFEM_WORKERS", "1")
    serial = cutfem.EmbeddedMesh(mesh).carve(surface)
    monkeypatch.setenv("CUTFEM_WORKERS", "2")
    forked = cutfem.EmbeddedMesh(mesh).carve(surface)
    assert sorted(serial.states) == sorted(forked.states)
    for t, st in serial.states.items():
        other = forked.states[t]
        assert [p.verts for p in st.pieces] == [p.verts for p in other.pieces]
        assert st.piece_cell == other.piece_cell and st.cell_material == other.cell_material
    assert np.array_equal(serial.copy_nodes, forked.copy_nodes)
    assert [serial.material_volume_exact(k) for k in range(serial.n_elements)] == [
        forked.material_volume_exact(k) for k in range(forked.n_elements)]


def test_workers_setting(monkeypatch):
    monkeypatch.setenv("CUTFEM_WORKERS", "3")
    assert parallel.default_workers() == 3
    for bad in ("none", "0", "-2"):
        monkeypatch.setenv("CUTFEM_WORKERS", bad)
        with pytest.raises(cutfem.CutfemError, match="CUTFEM_WORKERS"):
            parallel.default_workers()


def _strip(n: int, y: float = 0.5031, x0: float = 0.1, width: float = 0.6, depth: float = 0.5):
    """A planar strip of 2n triangles (shared interior edges), like a blade."""
    xs = np.linspace(x0, x0 + width, n + 1)
    top = np.column_stack([xs, np.full(n + 1, y), np.full(n + 1, 0.5 + depth / 2)])
    bot = np.column_stack([xs, np.full(n + 1, y), np.full(n + 1, 0.5 - depth / 2)])
    tris = [[i, i + 1, n + 1 + i] for i in range(n)] + [[i + 1, n + 2 + i, n + 1 + i]
                                                        for i in range(n)]
    return np.vstack([top, bot]), np.array(tris)


def _l_shape():
    """Three unit squares in the plane z = 0.52 forming an L (six triangles, not convex)."""
    pts = np.array([[0.1, 0.1], [0.4, 0.1], [0.7, 0.1], [0.1, 0.4], [0.4, 0.4], [0.7, 0.4],
                    [0.1, 0.7], [0.4, 0.7]])
    pts = np.column_stack([pts, np.full(len(pts), 0.52)])
    tris = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4], [3, 4, 7], [3, 7, 6]])
    return pts, tris


def _separately(hp, tris, partners, keys=None):
    """The plain path: every triangle inserted on its own (merge_coplanar's contract)."""
    from cutfem.cutting.coplanar import _oriented

    polys = [_oriented(hp, tri, partners[s], s) for s, tri in enumerate(tris)]
    return [(p["ring"], p["specs"], p["source"]) for p in polys]


def _summary(emb):
    vols = [0] * emb.n_pieces
    for k in range(emb.n_elements):
        vols[int(emb.pieces[k])] += emb.material_volume_exact(k)
    return emb.n_elements, sorted(vols), round(emb.material_surface().area(), 12)


@pytest.mark.parametrize("surface", [_strip(5), _l_shape(), square(0, 0.43)],
                         ids=["strip", "L", "square"])
def test_merged_coplanar_polygons_cut_as_the_triangles_do(surface, monkeypatch):
    import cutfem.cutting.distribution as distribution

    mesh = cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet", perturb=0.1, seed=1)
    merged = cutfem.EmbeddedMesh(mesh).cut(surface)
    monkeypatch.setattr(distribution, "merge_coplanar", _separately)
    plain = cutfem.EmbeddedMesh(mesh).cut(surface)
    assert _summary(merged) == _summary(plain)
    assert check_invariants(merged) == []


def test_merge_coplanar_makes_convex_polygons_covering_the_triangles():
    from fractions import Fraction

    from cutfem.cutting.coplanar import merge_coplanar
    from cutfem.cutting.soup import edge_partners
    from cutfem.geometry.planar import area2d, orient2d

    for (pts, tris), expect in ((_strip(5), 1), (_l_shape(), 2)):
        hp = [homogeneous_from_floats(p) for p in pts]
        polys = merge_coplanar(hp, tris, edge_partners(hp, tris))
        assert len(polys) == expect
        key = plane_key(plane_through(*(hp[v] for v in tris[0])))
        proj = projection(key)
        total = Fraction(0)
        for ring, specs, _ in polys:
            ring2d = [to2d(hp[v], proj) for v in ring]
            assert len(specs) == len(ring)
            assert all(orient2d(ring2d[k - 1], ring2d[k], ring2d[(k + 1) % len(ring)]) >= 0
                       for k in range(len(ring)))
            total += area2d(ring2d)
        triangles = sum(abs(area2d([to2d(hp[v], proj) for v in t])) for t in tris)
        assert total == triangles
    strip = merge_coplanar(*(lambda hp, t: (hp, t, edge_partners(hp, t)))(
        [homogeneous_from_floats(p) for p in _strip(5)[0]], _strip(5)[1]))
    assert len(strip[0][0]) == 4                     # collinear free corners dropped


def test_facet_records_are_interned_and_survive_pickling():
    import pickle

    from cutfem.geometry.polyhedron import Facet

    assert Facet(1, True) is Facet(1, covered=True)
    assert Facet(-1) is not Facet(1)
    assert pickle.loads(pickle.dumps(Facet(-1, True))) is Facet(-1, True)
    with pytest.raises(AttributeError):
        Facet(1).covered = True


def _exact_states(emb):
    return {t: [(pc.verts, sorted((k, f.side, f.covered) for k, f in pc.facets.items()), c)
                for pc, c in zip(st.pieces, st.piece_cell, strict=True)] + [st.cell_material]
            for t, st in emb.states.items()}


@pytest.mark.parametrize("cut", ["plane", "blade", "carve"])
def test_inside_filter_gives_the_exact_refinement(cut, monkeypatch):
    import cutfem.cutting.cells as cells

    def run():
        emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc", perturb=0.1,
                                                  seed=4))
        if cut == "plane":
            return emb.cut(square(1, 0.47))
        if cut == "blade":
            return emb.cut(_blade(0)).cut(_blade(1))
        return emb.carve(octahedron([0.5, 0.5, 0.5], 0.43))

    fast = run()
    calls = []
    side = cells._section_side

    def never(piece, tri):
        calls.append(1)
        return False

    def never_covered(piece, vals, tri):            # the box test of _section_side: off
        s = side(piece, vals, tri)
        calls.append(s == 2)
        return min(s, 1)

    monkeypatch.setattr(cells, "_clearly_inside", never)
    monkeypatch.setattr(cells, "_section_side", never_covered)
    exact = run()
    assert calls and (cut != "plane" or any(c is True for c in calls))
    assert _exact_states(fast) == _exact_states(exact)
    assert np.array_equal(fast.copy_nodes, exact.copy_nodes)


def _insertions(monkeypatch):
    """Every (piece, triangle) pair refined in a carve of a fine sphere (whose triangles touch
    the pieces their neighbours made along shared edges), a blade and a cut through vertices."""
    import pyvista as pv

    import cutfem.cutting.cells as cells

    seen = []
    insert = cells.insert_triangle

    def record(piece, tri):
        seen.append((piece, tri))
        return insert(piece, tri)

    monkeypatch.setattr(cells, "insert_triangle", record)
    s = pv.Sphere(radius=0.31, center=(0.5013, 0.4987, 0.5021), theta_resolution=9,
                  phi_resolution=9).triangulate().clean()
    sphere = (np.asarray(s.points, float), s.faces.reshape(-1, 4)[:, 1:])
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc", perturb=0.1, seed=4))
    emb.carve(sphere)
    emb.cut(_blade(0)).cut(_blade(1))
    cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (2, 2, 2), "6tet")).cut(square(0, 0.5))
    return seen


def test_overlap_decided_before_the_split_equals_the_overlap_of_the_split_piece(monkeypatch):
    """The exact separating-axis test on the unsplit piece (and the float filters in front of
    it) says what the 2D overlap of the split piece's facet with the triangle says."""
    import cutfem.cutting.cells as cells
    from cutfem.geometry.planar import convex_overlap
    from cutfem.geometry.polyhedron import evaluate

    counts = {"overlap": 0, "apart": 0, "apart, left to the exact test": 0, "clearly inside": 0,
              "covered in float": 0}
    for piece, tri in _insertions(monkeypatch):
        vals = [evaluate(tri.plane, v) for v in piece.verts]
        crossed = min(vals) < 0 < max(vals)
        if not crossed and tri.key not in piece.facets:
            continue
        section = piece.split(tri.plane, tri.key, vals)[0] if crossed else piece
        overlap = convex_overlap(section.facet2d(tri.key), list(tri.tri2d))
        assert cells._apart(piece, vals, tri) is not overlap
        side = cells._section_side(piece, vals, tri)
        floats = (cells._beyond_an_edge_plane(piece, tri), cells._outside_prism(piece, tri),
                  cells._triangle_clearly_outside(piece, tri), side < 0)
        if overlap:
            assert not any(floats)
        else:
            assert side <= 0
        if side == 2:                 # covered: what the exact edge refinement finds
            with monkeypatch.context() as m:
                m.setattr(cells, "_clearly_inside", lambda piece, tri: False)
                refined = cells._refine_by_edges(section, tri)
            assert [pc.facets[tri.key].covered for pc in refined] == [True]
        counts["overlap" if overlap else "apart"] += 1
        counts["apart, left to the exact test"] += not overlap and not any(floats)
        counts["clearly inside"] += side > 0
        counts["covered in float"] += side == 2
    assert min(counts.values()) >= 10, counts


def _covered_flags(pieces):
    return [sorted((k, f.covered) for k, f in pc.facets.items()) for pc in pieces]


def test_coverage_pass_skipped_only_where_it_would_mark_nothing(monkeypatch):
    """``_mark_covered`` looks only at planes with several polygons (or an unsplit edge): on
    every batch the whole pass over every plane marks exactly the same facets."""
    import cutfem.cutting.cells as cells
    from cutfem.geometry.planar import centroid, inside_closed

    mark = cells._mark_covered
    batches = []

    def compared(pieces, piece_cell, insertions):
        out = mark(pieces, piece_cell, insertions)
        full = []
        for pc, cell in zip(pieces, piece_cell, strict=True):
            flags = []
            for key, facet in pc.facets.items():
                tris = [list(t.tri2d) for t, c in insertions if t.key == key and c == cell]
                inside = tris and any(inside_closed(t, centroid(pc.facet2d(key))) for t in tris)
                flags.append((key, bool(facet.covered or inside)))
            full.append(sorted(flags))
        assert _covered_flags(out) == full
        batches.append(len(insertions))
        return out

    monkeypatch.setattr(cells, "_mark_covered", compared)
    _insertions(monkeypatch)
    mesh = cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet", perturb=0.1, seed=1)
    for surface in (_strip(5), _l_shape()):
        cutfem.EmbeddedMesh(mesh).cut(surface)
    assert len(batches) > 50


def test_carve_shortcuts_equal_the_plain_computations():
    """A carve re-flags its states with :meth:`TetCells.with_material` (exact volumes kept, not
    recomputed) and glues nothing across a face with a carved-away side: the kept volumes equal
    fresh ones, and the full face computation finds no pair there either."""
    from cutfem.cutting.cells import TetCells
    from cutfem.cutting.glue import contiguous_cells, uncovered_cells

    carved = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")).carve(
        octahedron([0.51, 0.49, 0.5], 0.4))
    states, base = carved.states, carved.topology
    voids = {t for t, st in states.items() if not any(st.cell_material)}
    assert voids and len(voids) < len(states)
    kept = [st for st in states.values() if "cell_volumes" in st.__dict__]
    assert len(kept) > 10                   # the cut tetrahedra, volumes carried from the cut
    for st in kept:
        fresh = TetCells(st.pieces, st.piece_cell, st.cell_material, st.cell_origin)
        assert st.cell_volumes == fresh.cell_volumes
    with pytest.raises(ValueError, match="material flags"):
        next(iter(states.values())).with_material([True] * 99)
    checked = 0
    for f in range(len(base.pair_t1)):
        a, b = int(base.pair_t1[f]), int(base.pair_t2[f])
        if a not in voids and b not in voids:
            continue
        sa, sb = carved.state(a), carved.state(b)
        pairs = contiguous_cells(sa, sb, base.face_key(a, int(base.pair_i1[f])))
        if a in states and b not in states:
            pairs |= uncovered_cells(sa, base.face_key(a, int(base.pair_i1[f])))
        assert pairs == set() and carved.face_pairs(f, a, b) == set()
        checked += 1
    assert checked > 0
    check_invariants(carved)
