"""The batched stages of a carve give what the plain, one-at-a-time computations give.

* The broad phase of all of a soup's polygons at once
  (:func:`cutfem.cutting.broadphase.candidates_many`) keeps the same elements as
  :func:`~cutfem.cutting.broadphase.candidates` polygon by polygon, and, like it, every element
  a polygon's plane crosses or touches (exact sides), whatever the rounding; with no margin it
  would lose some (the test has teeth).
* The uncut tetrahedra a carve removes get their cells from the compiled kernel in one batch
  (:func:`cutfem.cutting.parallel.initial_many`) instead of exact pieces one by one: the carved
  mesh is the same in every answer (pieces, exact volumes, parents, glued nodes, surface), and
  the kernel's states are the reference's, state for state.
"""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv
from test_broadphase import _near_plane_elements
from test_kernel import answers

import cutfem
import cutfem.cutting.broadphase as broadphase
import cutfem.cutting.parallel as parallel
from cutfem.cutting import compiled
from cutfem.cutting.broadphase import ElementIndex, candidates, candidates_many
from cutfem.cutting.checks import check_invariants
from cutfem.cutting.kernels import KernelMismatch
from cutfem.cutting.parallel import initial_many
from cutfem.geometry import filters
from cutfem.geometry.exact import orient3d


def _sphere(res: int, centre=(0.5013, 0.4987, 0.5021), radius=0.37):
    s = pv.Sphere(radius=radius, center=centre, theta_resolution=res,
                  phi_resolution=res).triangulate().clean()
    return np.asarray(s.points, float), s.faces.reshape(-1, 4)[:, 1:].astype(np.int64)


def _per_polygon(top, polys):
    # with the spatial index: a scan of every element's box keeps a few more elements whose
    # box (not the element) meets the polygon's, which the later tests may not drop (a
    # superset too; the exact insertion then leaves those elements as they are)
    got = [candidates(top.lo, top.hi, top.XT, p, top.index, (top.X, top.T)) for p in polys]
    which = np.concatenate([np.full(len(g), i) for i, g in enumerate(got)])
    return which, np.concatenate(got)


@pytest.mark.parametrize("chunk", [1 << 18, 7])
def test_batched_broad_phase_equals_the_per_polygon_one(chunk, monkeypatch):
    monkeypatch.setattr(broadphase, "PAIRS_PER_CHUNK", chunk)      # 7: many small chunks
    top = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (5, 5, 5), "bcc")).topology
    pts, tris = _sphere(14)
    polys = [pts[t] for t in tris]
    # quadrilaterals (as merged coplanar triangles) and triangles through nodes and along faces
    polys += [np.array([[0.2, 0.2, 0.5], [0.8, 0.2, 0.5], [0.8, 0.8, 0.5], [0.2, 0.8, 0.5]]),
              np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
              np.array([[0.2, 0.4, 0.6], [0.4, 0.4, 0.6], [0.4, 0.6, 0.6]]),
              np.array([[3.0, 3.0, 3.0], [4.0, 3.0, 3.0], [3.0, 4.0, 3.0]])]   # outside
    which, near = candidates_many(top.lo, top.hi, top.XT, polys, top.index)
    ref_which, ref_near = _per_polygon(top, polys)
    assert len(near) > 5 * len(polys)
    assert np.array_equal(which, ref_which) and np.array_equal(near, ref_near)


def _batched_misses(seed: int) -> int:
    """Elements that a generic triangle's plane crosses or touches (exact sides) and the
    batched broad phase drops, among elements with one vertex within rounding of the plane."""
    tri, verts, _, _ = _near_plane_elements(seed)
    flat = verts.reshape(-1, 3)
    sides = orient3d(*(np.broadcast_to(p, flat.shape) for p in tri), flat).reshape(-1, 4)
    meets = set(np.flatnonzero(np.any(sides <= 0, axis=1) & np.any(sides >= 0, axis=1)).tolist())
    lo, hi = verts.min(axis=1), verts.max(axis=1)
    far = tri + 5.0                                 # a second triangle meeting none of them
    which, near = candidates_many(lo, hi, verts, [far, tri, tri[::-1]], ElementIndex(verts))
    assert not np.any(which == 0)
    return sum(len(meets - set(near[which == k].tolist())) for k in (1, 2))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_batched_broad_phase_keeps_every_crossed_element(seed):
    assert _batched_misses(seed) == 0


def test_batched_broad_phase_without_its_margin_loses_elements(monkeypatch):
    monkeypatch.setattr(broadphase, "MARGIN", 0.0)
    assert sum(_batched_misses(seed) for seed in range(3)) > 0


def _carve(res: int = 10):
    mesh = cutfem.box_mesh((1, 1, 1), (4, 4, 4), "bcc")
    return cutfem.EmbeddedMesh(mesh).carve(_sphere(res, radius=0.33))


def test_batched_initial_states_carve_the_same_mesh(monkeypatch):
    monkeypatch.setenv("CUTFEM_KERNEL", "compiled")
    fast = _carve()
    # the plain path: every removed uncut tetrahedron's exact piece made one by one
    monkeypatch.setattr(parallel, "initial_many", lambda top, tets, material: {})
    plain = _carve()
    check_invariants(fast)
    removed = [t for t, st in fast.states.items() if not any(st.cell_material)]
    assert len(removed) > 50 and all(fast.states[t].flat is not None for t in removed)
    assert answers(fast) == answers(plain)
    assert list(fast.states) == list(plain.states)


def test_kernel_initial_states_are_the_reference_cells(monkeypatch):
    monkeypatch.setenv("CUTFEM_KERNEL", "check")
    top = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")).topology
    tets = list(range(0, len(top.T), 3))
    got = initial_many(top, tets)                 # check mode: compared with the reference
    assert sorted(got) == tets
    assert all(st.cell_material == (True,) and st.flat is not None for st in got.values())
    removed = initial_many(top, tets, material=False)
    assert all(st.cell_material == (False,) for st in removed.values())
    assert sum(st.volume_floats[0] for st in got.values()) == pytest.approx(
        float(top.volume[tets].sum()), rel=1e-12)


def test_a_wrong_initial_state_is_caught(monkeypatch):
    monkeypatch.setenv("CUTFEM_KERNEL", "check")
    top = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (2, 2, 2), "bcc")).topology
    made = compiled.initial_states

    def shifted(top, tets, material=True):        # each one given its neighbour's cells
        got = made(top, [t + 1 for t in tets], material)
        return {t: got[t + 1] for t in tets}

    monkeypatch.setattr(compiled, "initial_states", shifted)
    with pytest.raises(KernelMismatch):
        initial_many(top, [0, 1, 2])


def test_threaded_refinement_gives_the_serial_and_reference_states(monkeypatch):
    """The kernel's tasks over two threads (every batch, however small): the carve's states
    are the reference path's (check mode compares every refined tetrahedron) and the mesh is
    the one-thread mesh."""
    monkeypatch.setattr(parallel, "THREADS_MIN_INSERTIONS", 0)
    monkeypatch.setenv("CUTFEM_WORKERS", "1")
    monkeypatch.setenv("CUTFEM_KERNEL", "compiled")
    filters.reset_stats()
    serial = answers(_carve(8))
    serial_counts = filters.stats()
    monkeypatch.setenv("CUTFEM_WORKERS", "2")
    assert parallel.kernel_threads(1) == 2
    filters.reset_stats()
    threaded = answers(_carve(8))
    # the threads' exact callbacks count concurrently; no count may be lost
    assert filters.stats() == serial_counts and serial_counts["exact"] > 0
    monkeypatch.setenv("CUTFEM_KERNEL", "check")
    checked = answers(_carve(8))
    assert threaded == serial == checked


def test_an_exact_callback_failing_on_a_thread_raises_here(monkeypatch):
    from cutfem.examples import plane_square
    from cutfem.geometry.plane_table import PlaneTable

    monkeypatch.setattr(parallel, "THREADS_MIN_INSERTIONS", 0)
    monkeypatch.setenv("CUTFEM_WORKERS", "2")
    monkeypatch.setenv("CUTFEM_KERNEL", "compiled")

    def fails(self, kind, args, points):
        raise ArithmeticError("exact sign refused")

    monkeypatch.setattr(PlaneTable, "exact_sign", fails)
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (4, 4, 4), "bcc"))
    with pytest.raises(ArithmeticError, match="exact sign refused"):
        emb.cut(plane_square([0.5, 0.5, 0.5], [1, 0, 0], 2.0))      # through nodes: exact signs


def test_plane_rows_in_one_pass_equal_the_float_and_double_double_rows():
    import random

    from cutfem.geometry.plane_table import PlaneTable, dd_row

    rng = random.Random(1)
    table, keys = PlaneTable(), []
    for _ in range(3000):
        key = tuple(rng.choice([0, 1, -1]) * rng.getrandbits(rng.choice([1, 5, 60, 200, 1100]))
                    for _ in range(4))
        if any(key[:3]):
            keys.append(key)
            table.id(key)
    rows, ok, _, dd = table.arrays()
    for i, key in enumerate(table.keys):
        vals, fok = filters.float_row(key)
        hi, lo = dd_row(key)
        assert tuple(rows[i]) == vals and bool(ok[i]) == fok
        assert list(dd[i, :4]) == hi and list(dd[i, 4:]) == lo
    assert [table.id(k) for k in keys] == [table.index[k] for k in keys]


def _soups():
    from conftest import octahedron, square

    yield _sphere(9)
    yield octahedron((0.51, 0.49, 0.52), 0.37)
    yield square(2, 0.5)                                   # coplanar triangles, free edges
    cube = pv.Cube(center=(0.5, 0.5, 0.5), x_length=0.6, y_length=0.6, z_length=0.6)
    cube = cube.triangulate().subdivide(1).clean()          # coplanar neighbours across faces
    yield np.asarray(cube.points, float), cube.faces.reshape(-1, 4)[:, 1:].astype(np.int64)


@pytest.mark.parametrize("k", range(4))
def test_shared_soup_planes_make_the_plain_polygons(k):
    """The polygons made with the soup's shared planes (:class:`SoupPlanes`: neighbours' own
    planes and cached prism planes) equal those :func:`make_cut_polygon` makes alone."""
    from cutfem.cutting.coplanar import merge_coplanar
    from cutfem.cutting.soup import as_triangle_soup, edge_partners, triangle_keys
    from cutfem.cutting.triangle import SoupPlanes, make_cut_polygon
    from cutfem.geometry.exact import homogeneous_from_floats

    pts, tris = as_triangle_soup(list(_soups())[k], where="test")
    hp = [homogeneous_from_floats(p) for p in pts]
    keys = triangle_keys(hp, tris)
    partners = edge_partners(hp, tris, keys)
    assert partners == edge_partners(hp, tris)
    polys = merge_coplanar(hp, tris, partners, keys)
    assert polys == merge_coplanar(hp, tris, partners)
    planes = SoupPlanes(hp, {tuple(sorted(t)): key for t, key in zip(tris.tolist(), keys,
                                                                      strict=True)})
    for ring, specs, s in polys:
        how = [w if w is None or isinstance(w, str) else hp[w] for w in specs]
        assert planes.polygon(ring, specs, s) == make_cut_polygon([hp[v] for v in ring], s, how)
    if k != 2:                               # closed surfaces: neighbours share prism planes
        assert len(planes.prisms) < sum(len(r) for r, _, _ in polys)


def _partners_plainly(hp, tris):
    """edge_partners as first written: edges keyed by their exact end points, both sides of
    every edge worked out whether or not a coplanar neighbour needs them."""
    from cutfem.cutting.soup import triangle_keys
    from cutfem.geometry.planar import orient2d, projection, to2d

    keys = triangle_keys(hp, tris)
    around = {}
    for i, (a, b, c) in enumerate(tris):
        for k, (u, v, w) in enumerate(((a, b, c), (b, c, a), (c, a, b))):
            around.setdefault((min(hp[u], hp[v]), max(hp[u], hp[v])), []).append((i, k, u, v, w))
    out = [[None, None, None] for _ in range(len(tris))]
    for entries in (e for e in around.values() if len(e) >= 2):
        for i, k, u, v, w in entries:
            proj = projection(keys[i])
            lo, hi = (u, v) if hp[u] <= hp[v] else (v, u)
            own = orient2d(to2d(hp[lo], proj), to2d(hp[hi], proj), to2d(hp[w], proj))
            partner = None
            for j, _, _, _, w2 in entries:
                if j != i and keys[j] == keys[i]:
                    s = orient2d(to2d(hp[lo], proj), to2d(hp[hi], proj), to2d(hp[w2], proj))
                    if s == -own:
                        partner = "skip"
                        break
                elif j != i and partner is None:
                    partner = int(w2)
            out[i][k] = partner
    return [tuple(x) for x in out]


def test_edge_partners_equal_the_plain_computation():
    from cutfem.cutting.soup import as_triangle_soup, edge_partners
    from cutfem.geometry.exact import homogeneous_from_floats

    p, t = _sphere(7)
    dup = np.vstack([p, p[:5]])                   # the same points again, at other indices
    t2 = t.copy()
    t2[t2 < 5] += len(p)
    soups = [*_soups(), _sphere(30), (dup, np.vstack([t2[:len(t2) // 2], t[len(t) // 2:]]))]
    skips = 0
    for soup in soups:
        pts, tris = as_triangle_soup(soup, where="test")
        hp = [homogeneous_from_floats(q) for q in pts]
        got = edge_partners(hp, tris)
        assert got == _partners_plainly(hp, tris.tolist())
        skips += sum(x.count("skip") for x in got)
    assert skips > 50
