"""A moving blade (cutfem.cutting.blade) and its cuts, at rest and in a moving body.

The swept surface is checked against the analytic sweep exactly (rational areas); a blade run
on a body at rest against one cut of its whole swept surface, piece for piece and exact volume
for volume; a blade on a freely falling body against the sweep placed where the material was.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

import cutfem
from cutfem import merge_surfaces
from cutfem.cutting.blade import STITCH, Blade, BladeTrack, cut_sweep, strip_triangles
from cutfem.cutting.checks import check_invariants
from cutfem.errors import CutError
from cutfem.fem import LinearElastic, Problem
from cutfem.fem.progressive import run_dynamic


def signature(emb) -> list:
    """Pieces as sorted tuples of (original tetrahedron, exact material volume) of their
    copies: equal signatures are equal meshes piece for piece and volume for volume."""
    by_piece: dict = {}
    for k in range(emb.n_elements):
        by_piece.setdefault(int(emb.pieces[k]), []).append(
            (int(emb.element_parent[k]), emb.material_volume_exact(k)))
    return sorted(tuple(sorted(v)) for v in by_piece.values())


def cut_area_in_plane(emb, axis: int, value: float) -> Fraction:
    """Exact area of the material surface triangles lying in the plane ``x[axis] = value``
    (both sides of a cut count), from the surface's exact rest points."""
    s = emb.material_surface()
    v = Fraction(value)
    a, b = (k for k in range(3) if k != axis)
    total = Fraction(0)
    for tri in s.triangles:
        P = [s.exact_points[i] for i in tri]
        if all(Fraction(p[axis], p[3]) == v for p in P):
            q = [(Fraction(p[a], p[3]), Fraction(p[b], p[3])) for p in P]
            total += abs((q[1][0] - q[0][0]) * (q[2][1] - q[0][1])
                         - (q[2][0] - q[0][0]) * (q[1][1] - q[0][1])) / 2
    return total


# ------------------------------------------------------------------ the sweep itself


def test_sweep_of_a_translating_segment_is_its_parallelogram():
    b = Blade(edge=[[0, 0.5, 0.2], [0, 0.5, 0.8]], velocity=[1, 0, 0])
    pts, tris = b.sweep(0.25, 0.75)
    assert len(tris) == 2
    assert np.allclose(pts[:, 1], 0.5)
    assert sorted(set(pts[:, 0])) == [0.25, 0.75]
    a = pts[tris]
    area = np.linalg.norm(np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]), axis=1).sum() / 2
    assert area == pytest.approx(0.5 * 0.6, rel=1e-15)


def test_keyframes_interpolate_and_rows_land_on_them():
    b = Blade(path=[(0.0, [[0, 0, 0], [0, 1, 0]]), (1.0, [[1, 0, 0], [1, 2, 0]]),
                    (2.0, [[1, 0, 1], [1, 2, 1]])])
    assert np.allclose(b.position(0.5), [[0.5, 0, 0], [0.5, 1.5, 0]])
    assert np.array_equal(b.position(-1.0), b.position(0.0))      # held before the first
    assert np.array_equal(b.position(5.0), b.position(2.0))       # ... and after the last
    assert b.breakpoints(0.5, 1.5) == [0.5, 1.0, 1.5]
    pts, tris = b.sweep(0.5, 1.5)
    assert len(tris) == 4                                          # two strips, a row at t = 1
    assert any(np.array_equal(p, [1, 2, 0]) for p in pts)


def test_degenerate_sweeps_are_left_out():
    still = Blade(edge=[[0, 0, 0], [1, 0, 0]], velocity=[0, 0, 0])
    assert len(still.sweep(0.0, 1.0)[1]) == 0                       # at rest: nothing
    sliding = Blade(edge=[[0, 0, 0], [1, 0, 0]], velocity=[1, 0, 0])
    assert len(sliding.sweep(0.0, 1.0)[1]) == 0                     # along itself: no area
    pivot = Blade(path=[(0, [[0, 0, 0], [1, 0, 0]]), (1, [[0, 0, 0], [0, 1, 0]])])
    pts, tris = pivot.sweep(0.0, 1.0)
    assert len(tris) == 1 and len(pts) == 3                         # a fixed end: a triangle
    late = Blade(edge=[[0, 0, 0], [0, 1, 0]], velocity=[1, 0, 0], start=2.0, stop=3.0)
    assert len(late.sweep(0.0, 2.0)[1]) == 0 and len(late.sweep(3.0, 9.0)[1]) == 0
    assert len(late.sweep(2.5, 9.0)[1]) == 2


def test_strip_rows_share_their_points_exactly():
    b = Blade(edge=[[0.1, 0.2, 0.3], [0.7, 0.9, 0.4], [0.2, 0.8, 1.3]],
              velocity=[0.3, -0.7, 0.11])
    a = b.sweep(0.0, 0.1)[0]
    c = b.sweep(0.1, 0.2)[0]
    shared = {tuple(p) for p in a} & {tuple(p) for p in c}
    assert shared == {tuple(p) for p in b.position(0.1)}


@pytest.mark.parametrize("kwargs, match", [
    (dict(), "either path"),
    (dict(edge=[[0, 0, 0], [1, 0, 0]]), "velocity"),
    (dict(edge=[[0, 0, 0]], velocity=[1, 0, 0]), "at least 2 points"),
    (dict(edge=[[0, 0, 0], [1, 0, np.nan]], velocity=[1, 0, 0]), "non-finite"),
    (dict(path=[(1.0, [[0, 0, 0], [1, 0, 0]]), (0.5, [[0, 0, 0], [1, 0, 0]])]), "increase"),
    (dict(path=[(0.0, [[0, 0, 0], [1, 0, 0]]), (1.0, [[0, 0, 0], [1, 0, 0], [2, 0, 0]])]),
     "same number"),
    (dict(edge=[[0, 0, 0], [1, 0, 0]], velocity=[1, 0, 0], start=1.0, stop=0.5), "after"),
])
def test_bad_blades_raise(kwargs, match):
    with pytest.raises(CutError, match=match):
        Blade(**kwargs)


@pytest.mark.parametrize("stitch", [0.0, -0.01, 1.5, np.nan, "wide"])
def test_bad_stitches_raise(stitch):
    with pytest.raises(CutError, match="stitch"):
        Blade(edge=[[0, 0, 0], [1, 0, 0]], velocity=[0, 1, 0], stitch=stitch)
    with pytest.raises(CutError, match="stitch"):
        BladeTrack(Blade(edge=[[0, 0, 0], [1, 0, 0]], velocity=[0, 1, 0]), stitch=stitch)


def test_a_blade_keeps_its_stitch_and_a_track_may_override_it():
    b = Blade(edge=[[0, 0, 0], [1, 0, 0]], velocity=[0, 1, 0])
    assert b.stitch == STITCH and BladeTrack(b).stitch == STITCH
    b = Blade(edge=[[0, 0, 0], [1, 0, 0]], velocity=[0, 1, 0], stitch=0.25)
    assert BladeTrack(b).stitch == 0.25 and BladeTrack(b, stitch=0.5).stitch == 0.5


def test_strip_triangles_drops_zero_area_exactly():
    rows = [np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float),
            np.array([[0, 1, 0], [1, 1, 0], [2, 0, 0]], float)]   # last point fixed
    pts, tris = strip_triangles(rows)
    assert len(tris) == 3


# ------------------------------------------------------------------ cuts at rest


def test_swept_area_inside_the_block_is_the_analytic_sweep_exactly():
    """A straight blade crossing a block's face, in the plane y = 17/32: the cut surface in
    that plane is both sides of the swept rectangle inside the block, exactly."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (4, 4, 4), "6tet"))
    y = 0.53125
    blade = Blade(edge=[[-0.25, y, -0.1], [-0.25, y, 0.6]], velocity=[1, 0, 0])
    times = np.linspace(0.0, 0.8, 9)
    for t0, t1 in zip(times[:-1], times[1:], strict=True):
        emb, _ = cut_sweep(emb, blade, t0, t1, positions=emb.mesh.p.T)
    x_end = Fraction(blade.position(0.8)[0, 0])
    assert cut_area_in_plane(emb, 1, y) == 2 * x_end * Fraction(0.6)
    assert check_invariants(emb) == []


def test_blade_run_equals_the_whole_sweep_cut_at_once():
    """A curved blade that moves and twists (keyframes) through a body at rest: the mesh after
    ten incremental steps is the mesh of one cut with all the steps' triangles."""
    emb0 = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (4, 4, 4), "6tet"))
    edge0 = np.array([[-0.2, 0.3, -0.1], [-0.2, 0.45, 0.4], [-0.2, 0.5, 0.7],
                      [-0.2, 0.62, 1.1]])
    edge1 = edge0 + [0.7, 0.05, 0.0]
    edge1[0, 1] += 0.1
    edge2 = edge1 + [0.7, -0.1, 0.02]
    blade = Blade(path=[(0.0, edge0), (0.35, edge1), (0.8, edge2)])
    emb, strips = emb0, []
    times = np.linspace(0.0, 1.0, 11)
    for t0, t1 in zip(times[:-1], times[1:], strict=True):
        emb, step = cut_sweep(emb, blade, t0, t1, positions=emb.mesh.p.T)
        if len(step.tris):
            strips.append((step.points, step.tris))
    assert emb.n_pieces == 2                          # the blade went right through
    whole = emb0.cut(merge_surfaces(*strips))
    assert signature(emb) == signature(whole)


def test_blade_leaving_or_retracing_cuts_nothing_new():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet"))
    y = 0.40625
    blade = Blade(path=[(0.0, [[-0.2, y, -0.1], [-0.2, y, 0.45]]),
                        (1.0, [[0.55, y, -0.1], [0.55, y, 0.45]]),
                        (2.0, [[-0.2, y, -0.1], [-0.2, y, 0.45]]),
                        (3.0, [[-0.2, y + 2.0, -0.1], [-0.2, y + 2.0, 0.45]])])
    track = BladeTrack(blade)
    for t0, t1 in ((0.0, 0.5), (0.5, 1.0)):
        emb, _ = track.step(emb, t0, t1)
    after_forward = signature(emb)
    elements = emb.n_elements
    for t0, t1 in ((1.0, 1.5), (1.5, 2.0), (2.0, 3.0)):      # back over its path, then away
        emb, step = track.step(emb, t0, t1)
        assert step.triangles > 0
    # re-cut pieces perhaps, but no new material cell, copy or volume
    assert emb.n_elements == elements and signature(emb) == after_forward


def test_sweep_that_misses_the_body_returns_the_same_mesh():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (2, 2, 2), "6tet"))
    blade = Blade(edge=[[2, 0, 0], [2, 1, 0]], velocity=[0, 0, 1])
    new, step = cut_sweep(emb, blade, 0.0, 1.0)
    assert new is emb and step.triangles == 2 and step.changed == 0


def test_sweep_in_a_translated_configuration_cuts_the_material_it_meets():
    """Node positions shifted by an exact 1/2 in x: a sweep placed against them cuts what the
    same sweep shifted back by 1/2 cuts at rest (exact maps: dyadic coordinates)."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (4, 4, 4), "6tet"))
    shift = np.array([0.5, 0.0, 0.0])
    blade = Blade(edge=[[0.3, 0.59375, -0.1], [0.3, 0.59375, 0.7]], velocity=[0.5, 0.0, 0.0])
    moved, _ = cut_sweep(emb, blade, 0.0, 1.0, positions=emb.mesh.p.T + shift)
    back = Blade(edge=[[0.3 - 0.5, 0.59375, -0.1], [0.3 - 0.5, 0.59375, 0.7]],
                 velocity=[0.5, 0.0, 0.0])
    rest, _ = cut_sweep(emb, back, 0.0, 1.0)
    assert signature(moved) == signature(rest)
    assert moved.n_elements > emb.n_elements


# ------------------------------------------------------------------ a moving body


def _falling_block_run(cells: int, dt: float, t_end: float, x0: float,
                       stitch: float | None = None, blade_stitch: float | None = None,
                       check: bool = False):
    """The run's ``stitch`` overrides the blade's own ``blade_stitch`` (both None: STITCH)."""
    g, zb = 0.2, 0.6
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (cells, cells, cells), "6tet"))

    def make(e):
        p = Problem(e, LinearElastic.from_E_nu(100.0, 0.3, density=1.0))
        p.add_gravity((0, 0, -g))
        return p

    blade = Blade(edge=[[x0, -0.2, zb], [x0, 1.2, zb]], velocity=[1, 0, 0],
                  stitch=blade_stitch)
    res = run_dynamic(emb, make, t_end, dt, blades=[blade],
                      dynamics_options=dict(solver="direct"), stitch=stitch, check=check)
    return res, g, zb, x0


def _ramp_volume(steps, g, zb, x0) -> float:
    """Volume above the incision a blade at world height ``zb`` leaves in a block falling
    freely: each step's strip joins the material line the edge left at the previous step (at
    rest height ``zb + g t^2 / 2``) to the edge now; a strip whose previous row was outside the
    block lies at the new height only."""
    V = 0.0
    for _, st in steps:
        xa, xb = x0 + st.t0, x0 + st.t1
        za, zb_ = zb + 0.5 * g * st.t0 ** 2, zb + 0.5 * g * st.t1 ** 2
        if xa < 0:
            za = zb_
        lo, hi = max(xa, 0.0), min(xb, 1.0)
        if hi <= lo:
            continue

        def z(x, xa=xa, xb=xb, za=za, zb_=zb_):
            return za + (zb_ - za) * (x - xa) / (xb - xa)

        V += (hi - lo) * (1 - 0.5 * (z(lo) + z(hi)))
    return V


def test_blade_cuts_a_falling_block_where_its_material_is():
    """A blade fixed in height sweeps across a block in free fall (Newmark: an exact fall).
    In the block's rest frame the incision climbs as the block falls, strip by strip joined
    to the material line the edge left behind; the block comes apart in two, the upper part
    of the analytic volume. Each strip after the first starts from a stitch ``stitch * h``
    off the previous strip, which moves the incision by at most that much over the block's
    unit width: the volume is the analytic one within ``stitch * h``."""
    stitch, h = 1e-5, 1 / 3
    res, g, zb, x0 = _falling_block_run(cells=3, dt=0.2, t_end=1.6, x0=-0.23,
                                        blade_stitch=stitch, check=True)
    # check=True: the invariants held after every step that cut (else CutError)
    assert res.checks == {"blade": sum(1 for _, b in res.blade_steps if b.changed),
                          "fracture": 0} and res.checks["blade"] >= 5
    e = res.emb
    assert e.n_pieces == 2
    vol = np.sort(np.bincount(e.pieces, weights=e.material_volume))
    assert vol[0] == pytest.approx(_ramp_volume(res.blade_steps, g, zb, x0), abs=stitch * h)
    assert vol.sum() == pytest.approx(1.0, rel=1e-12)
    assert check_invariants(e) == []
    uz = res.u[2::3]
    assert np.allclose(uz, -0.5 * g * res.time ** 2, rtol=1e-12)   # still falling freely
    assert res.counts["blade_steps"] == 8 and res.counts["triangles_swept"] > 16


@pytest.mark.slow
def test_blade_cuts_a_falling_block_fine():
    stitch, h = 1e-5, 1 / 4
    res, g, zb, x0 = _falling_block_run(cells=4, dt=0.1, t_end=1.3, x0=-0.23, stitch=stitch)
    e = res.emb
    assert e.n_pieces == 2
    vol = np.sort(np.bincount(e.pieces, weights=e.material_volume))
    assert vol[0] == pytest.approx(_ramp_volume(res.blade_steps, g, zb, x0), abs=stitch * h)
    assert check_invariants(e) == []


@pytest.mark.slow
def test_blade_with_the_default_stitch_leaves_a_closed_surface_on_a_falling_block():
    """The default stitch (3 % of the element size) on the fine falling block: the incision
    moves by at most the stitch, and the material surface stays closed."""
    res, g, zb, x0 = _falling_block_run(cells=4, dt=0.1, t_end=1.3, x0=-0.23)
    e = res.emb
    assert e.n_pieces == 2
    vol = np.sort(np.bincount(e.pieces, weights=e.material_volume))
    assert vol[0] == pytest.approx(_ramp_volume(res.blade_steps, g, zb, x0), abs=STITCH / 4)
    assert check_invariants(e) == []


# ------------------------------------------------------------------ per-step bookkeeping


def _scan_boxes(copy_nodes, x, lo, hi):
    """The plain broad phase: every copy's bounding box against the box."""
    cur = x[copy_nodes]
    return np.flatnonzero(np.all(cur.min(axis=1) <= hi, axis=1)
                          & np.all(cur.max(axis=1) >= lo, axis=1))


def test_copies_meeting_a_box_are_those_of_a_scan_of_every_copy():
    """The node-flag broad phase keeps exactly the copies a scan of all copy boxes keeps,
    boxes touching node coordinates exactly included (2D and 3D layouts)."""
    from cutfem.cutting.distribution import copies_meeting_box

    rng = np.random.default_rng(7)
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (5, 5, 5), "6tet"))
    x = emb.mesh.p.T + 0.02 * rng.standard_normal((emb.n_nodes, 3))
    nodes = np.asarray(emb.copy_nodes)
    for _ in range(40):
        a, b = x[rng.integers(emb.n_nodes, size=2)]     # corners on node coordinates exactly
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        got = copies_meeting_box(nodes, x, lo, hi)
        assert np.array_equal(got, _scan_boxes(nodes, x, lo, hi))
    lo = hi = x[3]                                      # a point box: the copies at node 3
    assert np.array_equal(copies_meeting_box(nodes, x, lo, hi), _scan_boxes(nodes, x, lo, hi))
    y = rng.random((30, 2))                             # triangles in the plane
    tri = rng.integers(30, size=(50, 3))
    assert np.array_equal(copies_meeting_box(tri, y, np.array([0.2, 0.3]), np.array([0.5, 0.6])),
                          _scan_boxes(tri, y, np.array([0.2, 0.3]), np.array([0.5, 0.6])))


def test_a_step_counts_the_changed_cut_tetrahedra_as_a_pass_over_all_of_them():
    """``EmbeddedMesh.changed`` and the cut mask kept step by step equal what a pass over
    every tetrahedron finds, on a deformed, moving body."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (4, 4, 4), "6tet"))
    track = BladeTrack(Blade(edge=[[0.05, 0.53, 0.2], [0.05, 0.53, 0.8]],
                             velocity=[0.3, 0.0, 0.0]))
    for k in range(4):
        x = emb.mesh.p.T + [1e-3 * k, 0.0, 0.0] + 0.01 * np.sin(2 * emb.mesh.p.T)
        new, rec = track.step(emb, 0.5 * k, 0.5 * (k + 1), positions=x)
        plain = [t for t in range(len(emb.topology.T))
                 if new.states.get(t) is not emb.states.get(t)]
        assert new.changed.tolist() == (plain if new is not emb else new.changed.tolist())
        assert rec.changed == sum(1 for t in new.cut_tetrahedra()
                                  if new.state(t) is not emb.state(t))
        mask = np.zeros(len(emb.topology.T), dtype=bool)
        mask[list(new.states)] = True
        assert np.array_equal(new.cut_mask(), mask)
        emb = new
    assert check_invariants(emb) == []
    assert emb.n_pieces == 1 and len(emb.cut_tetrahedra()) > 10


# ------------------------------------------------------------------ the scene's [[blade]] stitch


def _falling_block_scene(stitch=None) -> dict:
    blade = {"edge": [[-0.23, -0.2, 0.6], [-0.23, 1.2, 0.6]], "velocity": [1.0, 0.0, 0.0]}
    if stitch is not None:
        blade["stitch"] = stitch
    return {"mesh": {"box": {"size": [1, 1, 1], "cells": [3, 3, 3], "pattern": "6tet"}},
            "material": {"E": 100.0, "nu": 0.3, "density": 1.0},
            "load": [{"kind": "gravity", "acceleration": [0.0, 0.0, -0.2]}],
            "blade": [blade], "time": {"dt": 0.2, "t_end": 1.6, "scheme": "newmark"},
            "solver": {"linear": "direct"}}


@pytest.mark.parametrize("stitch, match", [(0.0, "> 0"), (1.5, "<= 1"), ("wide", "number")])
def test_scene_rejects_a_bad_stitch(stitch, match):
    from cutfem.errors import SceneError
    from cutfem.scene import validate_scene_dict

    with pytest.raises(SceneError, match=rf"blade\[0\]\.stitch.*{match}"):
        validate_scene_dict(_falling_block_scene(stitch), source="scene.toml")


def test_scene_blade_stitch_decides_where_the_incision_joins():
    """The falling block of the Python test above, as a scene with ``stitch = 1e-5`` in its
    ``[[blade]]``: the upper part is the analytic ramp volume within ``stitch * h`` (with the
    default stitch of 3 % the incision is off by some 4e-3, far outside that bound)."""
    from types import SimpleNamespace

    from cutfem import Scene

    stitch, h, g = 1e-5, 1 / 3, 0.2
    res = Scene(_falling_block_scene(stitch)).run()
    e = res.emb
    assert e.n_pieces == 2
    steps = [(k, SimpleNamespace(t0=0.2 * k, t1=0.2 * (k + 1))) for k in range(8)]
    vol = np.sort(np.bincount(e.pieces, weights=e.material_volume))
    assert vol[0] == pytest.approx(_ramp_volume(steps, g, 0.6, -0.23), abs=stitch * h)
    assert check_invariants(e) == []


def test_a_step_that_breaks_the_invariants_stops_the_run(monkeypatch):
    """With check=True a violation found after a cut stops the run, naming the step."""
    import cutfem.fem.progressive as progressive

    monkeypatch.setattr(progressive, "check_invariants",
                        lambda emb: ["piece 0: surface has 2 unmatched edges"])
    with pytest.raises(CutError, match=r"step 2: the mesh the blade cut breaks its exact "
                                       r"invariants \(1 violations\): piece 0: surface"):
        _falling_block_run(cells=2, dt=0.2, t_end=0.6, x0=-0.23, check=True)
    monkeypatch.undo()
    res = _falling_block_run(cells=2, dt=0.2, t_end=0.6, x0=-0.23, check=False)[0]
    assert res.checks == {"blade": 0, "fracture": 0}


@pytest.mark.parametrize("where", ["on faces", "tilted", "partial"])
def test_holds_cut_from_flat_arrays_equals_from_pieces(where, monkeypatch):
    # holds_cut reads the piece count and the facets' coverage flags of the flat state; the
    # pieces say the same for every state of a cut on mesh faces (one piece per tetrahedron,
    # covered facets), a tilted plane and a cut ending inside the mesh
    from cutfem.cutting import cells
    from cutfem.examples import plane_square

    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (4, 4, 4), "6tet"))
    size = {"on faces": 2.0, "tilted": 2.0, "partial": 0.6}[where]
    normal = (0.0, 0.0, 1.0) if where == "on faces" else (0.2, 0.1, 1.0)
    cut = emb.cut(plane_square([0.5, 0.5, 0.5], normal, size))
    states = [cut.state(t) for t in range(emb.mesh.t.shape[1])]
    assert any(st.flat is not None for st in states)
    monkeypatch.setattr(cells, "FLAT_HOLDS_CUT", True)
    fast = [cells.holds_cut(st) for st in states]
    monkeypatch.setattr(cells, "FLAT_HOLDS_CUT", False)
    plain = [cells.holds_cut(st) for st in states]
    assert fast == plain
    assert any(plain)
    if where == "on faces":
        assert all(st.n_pieces == 1 for st in states)      # covered faces only, no split
