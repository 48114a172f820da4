"""The compiled plane-based kernel against the pure-Python reference path (issue 15).

* The degeneracy battery and the fuzz properties run again here with ``CUTFEM_KERNEL=check``:
  every tetrahedron refined in them is refined by both paths, which must give identical pieces
  (vertices, supporting planes, facets in order, rings, exact volumes, cells); see
  :func:`cutfem.cutting.kernels.check_states`.
* The example scenes (Fig. 2, 1,165 pieces on the reference path, in the slow run), a carve, a
  deformed cut and an incremental blade give the same answers on both paths: piece count, every
  copy's exact material volume, ``element_parent``, the glued node numbering and the material
  surface area.
* A filter bound broken on purpose makes the check fail, in the refinement and in the glue
  across faces (which the compiled path decides on plane ids, :func:`compiled.face_pairs`);
  so do the certified boxes of the refinement and of the components made too small.
* The certified predicates agree with exact integer signs on random and degenerate rows.
"""

from __future__ import annotations

import random
from fractions import Fraction

import numpy as np
import pytest
from test_degeneracy_battery import *  # noqa: F401,F403  (re-collected below, in check mode)
from test_degeneracy_battery import cube  # noqa: F401  (its fixture)
from test_fuzz import (  # noqa: F401  (re-collected below, in check mode)
    test_fuzz_carve_then_cut,
    test_fuzz_incremental_equals_batch,
    test_fuzz_invariants,
)

import cutfem
from cutfem.cutting import compiled
from cutfem.cutting.kernels import KernelMismatch
from cutfem.examples import fig4_sticks, plane_square
from cutfem.geometry import filters
from cutfem.geometry.polyhedron import det4


@pytest.fixture(autouse=True)
def _check_mode(monkeypatch):
    """Every test of this module (including the battery and fuzz tests re-collected here) runs
    both kernels on every refinement."""
    monkeypatch.setenv("CUTFEM_KERNEL", "check")


def answers(emb) -> dict:
    """What a user gets from a cut mesh, exactly."""
    return {"pieces": emb.n_pieces, "volumes": [emb.material_volume_exact(k)
                                                 for k in range(emb.n_elements)],
            "element_parent": emb.element_parent.tolist(), "nodes": emb.copy_nodes.tolist(),
            "node_parent": emb.node_parent.tolist(), "area": emb.material_surface().area(),
            "surface": emb.material_surface().triangles.tolist()}


def both(monkeypatch, make):
    out = {}
    for name in ("compiled", "reference"):
        monkeypatch.setenv("CUTFEM_KERNEL", name)
        out[name] = answers(make())
    return out["compiled"], out["reference"]


def _fig2():
    from pathlib import Path

    surf = cutfem.read_surface(Path(__file__).parents[1] / "docs/examples/fig2_triangles.obj")
    tet = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    return cutfem.EmbeddedMesh((tet, np.array([[0, 1, 2, 3]]))).cut(surf)


def _fig4():
    mesh, surf = fig4_sticks()
    return cutfem.EmbeddedMesh(mesh).cut(surf)


def _carve():
    from conftest import octahedron

    mesh = cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")
    return cutfem.EmbeddedMesh(mesh).carve(octahedron((0.51, 0.49, 0.52), 0.37))


def _blade():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (4, 4, 4), "6tet"))
    for k in range(3):
        x0 = 0.1 + 0.2 * k
        pts = np.array([[x0, 0.5031, 0.3], [x0 + 0.2, 0.5031, 0.3], [x0 + 0.2, 0.5031, 0.7],
                        [x0, 0.5031, 0.7]])
        emb = emb.cut((pts, np.array([[0, 1, 2], [0, 2, 3]])))
    return emb


def _deformed():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet"))
    emb = emb.cut(plane_square([0.5, 0.5, 0.41], [0.1, 0.2, 1.0], 2.0))
    x = emb.mesh.p.T + 0.03 * np.sin(3 * emb.mesh.p.T[:, [1, 2, 0]])
    return emb.cut(plane_square([0.47, 0.5, 0.5], [1.0, 0.05, 0.1], 2.0),
                   positions=x)


@pytest.mark.parametrize("make", [pytest.param(_fig2, marks=pytest.mark.slow), _fig4, _carve,
                                  _blade, _deformed],
                         ids=["fig2", "fig4", "carve", "blade", "deformed"])
def test_same_answers_as_the_reference(make, monkeypatch):
    fast, ref = both(monkeypatch, make)
    assert fast == ref
    assert sum(fast["volumes"], Fraction(0)) > 0


def test_a_broken_filter_bound_is_caught(monkeypatch):
    # a filter that trusts every float sign: an exact zero (a cut through mesh nodes) computed
    # as 0.0 in float then reads as negative, and the check finds the pieces differ
    monkeypatch.setattr(compiled, "_BOUNDS", np.array([-1.0, -1.0]))
    with pytest.raises(KernelMismatch):
        cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (2, 2, 2), "6tet")).cut(
            plane_square([0.5, 0.5, 0.5], [1.0, 1.0, 0.0], 2.0))


def test_a_broken_glue_bound_is_caught(monkeypatch):
    # the glue across faces (compiled.face_pairs) trusting every float sign: in the deformed
    # cut a vertex lies exactly on an edge line of the facet across the face, its sign there
    # is rounded off zero, and the check finds the compiled pairs differ from the exact ones
    monkeypatch.setattr(compiled, "_FACE_BOUNDS", np.array([-1.0, -1.0]))
    with pytest.raises(KernelMismatch, match="glue across the face"):
        _deformed()


@pytest.mark.parametrize("which", [0, 1], ids=["refinement", "facets"])
def test_a_broken_box_bound_is_caught(which, monkeypatch):
    # the certified float boxes that let the refinement skip a piece a polygon cannot touch,
    # and the components skip facets that cannot overlap, each made 1e-9 too small: in the
    # blade cut a polygon touches pieces (and facets touch across the blade's plane) within
    # that distance, the box rejects them and the check finds the pieces (or cells) differ
    margins = np.zeros(2)
    margins[which] = -1e-9
    monkeypatch.setattr(compiled, "_BOX_MARGINS", margins)
    with pytest.raises(KernelMismatch):
        _blade()


def test_box_rejections_give_the_reference_answers_on_a_touching_cut(monkeypatch):
    # the same blade cut with the certified boxes (margins 0): the touching pieces and facets
    # the broken boxes above reject are left to the exact tests, and both paths agree
    monkeypatch.setattr(compiled, "_BOX_MARGINS", np.zeros(2))
    fast, ref = both(monkeypatch, _blade)
    assert fast == ref


def _through_nodes():
    # a triangle through three nodes of a perturbed mesh, and a larger one in its plane: signs
    # exactly 0 at those nodes, on planes with long integer coefficients
    mesh = cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet", perturb=0.15, seed=3)
    tri = mesh.p.T[[5, 40, 22]]
    pts = np.vstack([tri, tri.mean(axis=0) + 3.0 * (tri - tri.mean(axis=0))])
    return cutfem.EmbeddedMesh(mesh).cut((pts, np.array([[0, 1, 2], [3, 4, 5]])))


def _tilted_square():
    # the two triangles of a tilted square are not exactly coplanar (its corners are rounded):
    # determinants with both planes are tiny but not 0, beyond float64, within double-double
    mesh = cutfem.box_mesh((1, 1, 1), (6, 6, 6), "6tet")
    return cutfem.EmbeddedMesh(mesh).cut(plane_square([0.5013, 0.4987, 0.5021],
                                                      [0.3, 0.2, 1.0], 2.0))


@pytest.mark.parametrize("make", [_tilted_square, _through_nodes], ids=["square", "nodes"])
def test_double_double_stage_gives_the_same_answers(make, monkeypatch):
    # the second filter (det4 of double-double rows, certified running bound) on and off: the
    # same answers, each checked against the reference path, and fewer exact callbacks with it
    counts, got = {}, {}
    for bound in (1.0, 0.0):
        monkeypatch.setattr(compiled, "_DD_BOUND", bound)
        filters.reset_stats()
        got[bound] = answers(make())
        counts[bound] = filters.stats()["exact"]
    assert got[1.0] == got[0.0]
    if make is _tilted_square:
        assert counts[1.0] < 0.5 * counts[0.0]


def test_a_broken_double_double_bound_is_caught(monkeypatch):
    # the double-double stage trusting every computed sign: the exact zeros at the nodes the
    # triangle passes through come out of the rounded rows as tiny values of either sign, and
    # the check finds the pieces differ
    monkeypatch.setattr(compiled, "_DD_BOUND", -1.0)
    with pytest.raises(KernelMismatch):
        _through_nodes()


def _sphere_carve():
    import pyvista as pv

    s = pv.Sphere(radius=0.37, center=(0.5013, 0.4987, 0.5021), theta_resolution=12,
                  phi_resolution=12).triangulate().clean()
    soup = (np.asarray(s.points, float), s.faces.reshape(-1, 4)[:, 1:].astype(np.int64))
    return cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")).carve(soup)


@pytest.mark.parametrize("make", [_sphere_carve, _carve], ids=["sphere", "octahedron"])
def test_zeros_by_construction_give_the_same_answers(make, monkeypatch):
    # a closed soup asks for the sign of a plane at a vertex it was built through, and of
    # determinants of four planes through one vertex or three through one edge: 0 by how the
    # planes were made. With those decided without arithmetic the answers are those of the
    # reference path (check mode compares every refinement) and of the callback deciding them
    counts, got = {}, {}
    for on in (True, False):
        monkeypatch.setattr(compiled, "_BY_CONSTRUCTION", on)
        filters.reset_stats()
        got[on] = answers(make())
        counts[on] = filters.stats()
    assert got[True] == got[False]
    assert counts[True]["by_construction"] > 0 and counts[False]["by_construction"] == 0
    assert counts[True]["exact"] < counts[False]["exact"]


def test_broken_incidences_are_caught(monkeypatch):
    # incidences that claim every plane of the batch passes through every polygon vertex: signs
    # that are not 0 read as 0, and the check finds the pieces differ from the reference's
    def everywhere(self):
        planes = sorted({p for p, _ in self.on})
        n = len(self.points)
        ptr = np.zeros(max(planes) + 2, dtype=np.int64)
        ptr[np.array(planes) + 1] = n
        return np.cumsum(ptr), np.tile(np.arange(n, dtype=np.int64), len(planes))

    monkeypatch.setattr(compiled._Polygons, "incidences", everywhere)
    with pytest.raises(KernelMismatch):
        _sphere_carve()


@pytest.mark.parametrize("kind", ["6tet", "bcc"])
def test_face_planes_of_many_tetrahedra_match_one_at_a_time(kind):
    # the vectorised sides (key orientation x permutation parity x tetrahedron orientation)
    # against the exact evaluation of each face plane at the opposite vertex, on a perturbed
    # mesh with half of its tetrahedra given in the opposite orientation
    import skfem

    from cutfem.cutting.rest_topology import RestTopology

    rng = np.random.default_rng(7)
    mesh = cutfem.box_mesh((1, 1, 1), (3, 3, 3), kind)
    t = mesh.t.copy()
    flip = rng.random(t.shape[1]) < 0.5
    t[[0, 1]] = np.where(flip, t[[1, 0]], t[[0, 1]])
    mesh = skfem.MeshTet(mesh.p + 0.01 * rng.standard_normal(mesh.p.shape), t, validate=False)
    fast, plain = RestTopology(mesh), RestTopology(mesh)
    tets = rng.permutation(fast.n_tets)
    ids, sides, sigma = fast.face_ids_many(tets)
    assert set(sigma.tolist()) == {-1, 1}
    for k, tet in enumerate(tets.tolist()):
        ids2, sides2, sigma2 = plain.face_ids(tet)
        assert [fast.planes.keys[i] for i in ids[k]] == [plain.planes.keys[i] for i in ids2]
        assert sides[k].tolist() == sides2 and sigma[k] == sigma2


def test_homogeneous_nodes_without_fractions():
    # the exact nodes of a mesh (homogeneous_from_floats, by powers of two) against the
    # rational construction, on floats of every magnitude, dyadic ones, zeros and subnormals
    from cutfem.geometry.exact import homogeneous_from_floats, homogeneous_from_fractions

    rng = np.random.default_rng(3)
    pts = np.concatenate([rng.standard_normal((500, 3)) * 10.0 ** rng.integers(-300, 300, (500, 1)),
                          np.round(rng.standard_normal((500, 3)) * 8) / 8,
                          [[0.0, -0.0, 0.0], [0.5, 0.0, 1e-310], [1.0, 2.0, 3.0]]])
    for p in pts:
        assert homogeneous_from_floats(p) == homogeneous_from_fractions([float(x) for x in p])


def test_without_the_extension_the_reference_path_cuts_with_one_warning(monkeypatch):
    import sys
    import warnings

    import cutfem.geometry
    from cutfem.cutting.kernels import kernel_name

    monkeypatch.setattr(compiled, "_MODULE", {})
    monkeypatch.setitem(sys.modules, "cutfem.geometry.ckernel", None)   # import fails
    monkeypatch.delattr(cutfem.geometry, "ckernel", raising=False)
    monkeypatch.setenv("CUTFEM_KERNEL", "auto")
    mesh = cutfem.box_mesh((1, 1, 1), (2, 2, 2), "6tet")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        emb = cutfem.EmbeddedMesh(mesh).cut(plane_square([0.5, 0.5, 0.5], [1.0, 1.0, 0.2], 2.0))
        emb = emb.cut(plane_square([0.5, 0.3, 0.5], [0.0, 1.0, 0.1], 2.0))
    assert kernel_name() == "reference"
    assert [str(w.message).count("not built") for w in rec] == [1]      # once, on one line
    assert "\n" not in str(rec[0].message) and emb.n_pieces == 4
    monkeypatch.setenv("CUTFEM_KERNEL", "compiled")
    with pytest.raises(cutfem.CutfemError, match="not built"):
        kernel_name()


def _random_rows(rng, n, degenerate):
    rows = []
    for _ in range(n):
        if degenerate and rows and rng.random() < 0.5:
            # a combination of earlier rows: its determinants with them are exactly zero
            a, b = rng.choice(rows), rng.choice(rows)
            c, d = rng.randint(-3, 3), rng.randint(-3, 3)
            row = tuple(c * x + d * y for x, y in zip(a, b, strict=True))
            if any(row):
                rows.append(row)
                continue
        bits = rng.choice([3, 30, 60, 200])
        rows.append(tuple(rng.randint(-(1 << bits), 1 << bits) for _ in range(4)))
    return rows


@pytest.mark.parametrize("degenerate", [False, True])
def test_filtered_predicates_equal_exact_signs(degenerate):
    ck = compiled.ckernel()
    rng = random.Random(7)
    rows = _random_rows(rng, 40, degenerate)
    pts = [r[:3] + (abs(r[3]) + 1,) for r in _random_rows(rng, 20, degenerate)]
    P, F = filters.float_rows(rows)
    Q, G = filters.float_rows(pts)
    F, G = F.view(np.uint8), G.view(np.uint8)
    bnd = np.array([filters.REL_BOUND, filters.ABS_BOUND])
    asked = []

    def exact(kind, args):
        args = tuple(args) + (-1,) * (4 - len(args))
        asked.append((kind, *args))
        return filters.exact_sign(kind, args, rows, pts)

    decided = {True: 0, False: 0}
    for _ in range(400):
        p, q, r, s = (rng.randrange(len(rows)) for _ in range(4))
        k = rng.randrange(len(pts))
        cases = [(4, (p, q, r, s), filters.sign(det4([rows[p], rows[q], rows[r], rows[s]]))),
                 (3, (p, q, r, -1), filters.sign(filters.det3(rows[p], rows[q], rows[r]))),
                 (5, (s, k, -1, -1), filters.sign(sum(x * y for x, y in zip(rows[s], pts[k],
                                                                          strict=True))))]
        for kind, args, want in cases:
            asked.clear()
            got, in_float = ck.sign(P, F, Q, G, bnd, exact, kind, *args)
            assert got == want
            # a sign the filter does not certify is asked of the exact callback, once
            assert asked == ([] if in_float else [(kind, *args)])
            decided[in_float] += 1
    assert decided[True] > 0
    if degenerate:
        assert decided[False] > 0              # exact zeros: the filter cannot decide them


def test_meet_is_on_its_planes_and_gives_the_determinant():
    rng = random.Random(3)
    for _ in range(50):
        p, q, r, s = _random_rows(rng, 4, False)
        h = filters.meet(p, q, r)
        assert all(sum(a * b for a, b in zip(pl, h, strict=True)) == 0 for pl in (p, q, r))
        assert sum(a * b for a, b in zip(s, h, strict=True)) == det4([p, q, r, s])
        assert h[3] == filters.det3(p, q, r)


def test_float_rows_are_scaled_copies():
    row = (3 << 1000, -(1 << 400), 7, 0)
    vals, ok = filters.float_row(row)
    assert ok is False                          # 7 / 2^1002 is below the filter's range
    vals, ok = filters.float_row((3 << 500, -(1 << 499), 1 << 450, 0))
    assert ok and 0.5 <= max(map(abs, vals)) <= 1 and vals[3] == 0.0
    assert [np.sign(v) for v in vals] == [1, -1, 1, 0]


def test_certified_volumes_round_almost_every_cell_in_the_kernel(monkeypatch):
    # the kernel returns each cell's volume rounded to nearest, or NaN where its certified
    # bound cannot tell (the exact rational is then computed); on generic input that must be
    # rare. That the rounded values equal the exact ones is checked in check mode above.
    monkeypatch.setenv("CUTFEM_KERNEL", "compiled")
    real = compiled.ckernel()
    volumes = []

    class Spy:
        def __getattr__(self, name):
            return getattr(real, name)

        def refine_batch(self, *args):
            out = real.refine_batch(*args)
            volumes.extend(v for got in out[0] if got is not None
                           for v in np.frombuffer(got[2], np.float64))
            return out

    monkeypatch.setattr(compiled, "ckernel", lambda: Spy())
    _fig4()
    vol = np.array(volumes)
    assert len(vol) > 1000 and np.all(np.isnan(vol) | (vol > 0))
    assert np.isnan(vol).mean() < 0.01


def test_flat_states_answer_face_queries_as_their_pieces_do(monkeypatch):
    # the glue reads the facets on a face from a flat state's arrays; the same state held as
    # ConvexPiece objects must give the same facets, cells, coverage and exact vertices
    from cutfem.cutting.cells import TetCells

    monkeypatch.setenv("CUTFEM_KERNEL", "compiled")
    emb = _fig4()
    seen = 0
    for t, st in emb.states.items():
        keys = [emb.topology.face_key(t, i) for i in range(4)]
        flat = [(st.facets_on(k), st.face_facets(k)) for k in keys]     # before any piece
        as_pieces = TetCells(st.pieces, st.piece_cell, st.cell_material, st.cell_origin)
        assert flat == [(as_pieces.facets_on(k), as_pieces.face_facets(k)) for k in keys]
        seen += sum(len(f) for _, f in flat)
    assert seen > 1000
