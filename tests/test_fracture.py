"""Fracture: the crack surface (cutfem.cutting.crack), the criterion (cutfem.fem.fracture) and the
runs that cut between steps (cutfem.fem.progressive).

Units: aluminium in mm, MPa, t/mm^3 (E = 70000, density 2.7e-9), strength 300 MPa.
"""

from __future__ import annotations

import numpy as np
import pytest
import skfem
from scipy.spatial.transform import Rotation

import cutfem
from cutfem.cutting.checks import check_invariants
from cutfem.cutting.crack import CrackSurface, crossed_edges, face_neighbors
from cutfem.errors import CutfemError
from cutfem.fem import LinearElastic, Problem
from cutfem.fem.crack_tip import mts_angle
from cutfem.fem.fracture import Fracture
from cutfem.fem.progressive import run_dynamic, run_static

E, NU, RHO, STRENGTH = 70000.0, 0.3, 2.7e-9, 300.0


# ------------------------------------------------------------------ crack surface


def test_face_neighbors_match_the_shared_faces():
    mesh = cutfem.box_mesh((1, 1, 1), (2, 3, 2), "5tet")
    nb = face_neighbors(mesh)
    T = mesh.t.T
    faces = {}
    for t in range(len(T)):
        for i in range(4):
            faces.setdefault(frozenset(np.delete(T[t], i).tolist()), []).append((t, i))
    for owners in faces.values():
        if len(owners) == 1:
            assert nb[owners[0]] == -1
        else:
            (a, i), (b, j) = owners
            assert nb[a, i] == b and nb[b, j] == a


def _shared_face_consistent(cs: CrackSurface) -> bool:
    """Every face between two cracked tetrahedra is crossed by both along the same edges."""
    for t in cs.cells:
        for i in range(4):
            n = cs.neighbor(t, i)
            if n >= 0 and n in cs.cells:
                nodes = set(np.delete(cs.T[t], i).tolist())
                if cs.face_crossing(t, nodes) != cs.face_crossing(n, nodes):
                    return False
    return True


def _connected(cs: CrackSurface) -> bool:
    """The polygons form one surface: connected through shared crack edges."""
    cells = list(cs.cells.values())
    edges: dict = {}
    for k, c in enumerate(cells):
        v = c.vertices
        for a, b in zip(v, v[1:] + v[:1], strict=True):
            edges.setdefault((min(a, b), max(a, b)), []).append(k)
    parent = list(range(len(cells)))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for owners in edges.values():
        for k in owners[1:]:
            parent[find(k)] = find(owners[0])
    return len({find(k) for k in range(len(cells))}) == 1


def _rotated(mesh, angles=(0.3, 0.7, -0.4)):
    R = Rotation.from_euler("xyz", angles).as_matrix()
    return skfem.MeshTet(R @ mesh.p, mesh.t), R


@pytest.mark.parametrize("pattern, perturb, rotate", [
    ("6tet", 0.0, False), ("5tet", 0.0, False), ("bcc", 0.0, False), ("6tet", 0.15, True)])
def test_grown_crack_is_one_surface_that_separates_what_it_crosses(pattern, perturb, rotate):
    """A crack grown front tetrahedron by front tetrahedron with random normals, on several
    meshes (one rotated and perturbed: no face is axis-aligned, no coordinate exact): after
    every cut each cracked tetrahedron is split, neighbours agree on their common faces, the
    polygons stay one connected surface and the exact invariants hold; once the crack crosses
    the bar it falls into two pieces."""
    mesh = cutfem.box_mesh((4, 1, 1), (8, 2, 2), pattern, perturb=perturb, seed=3)
    R = np.eye(3)
    if rotate:
        mesh, R = _rotated(mesh)
    emb = cutfem.EmbeddedMesh(mesh)
    cs = CrackSurface(emb.base_mesh)
    rng = np.random.default_rng(0)
    centre = cs.X[cs.T].mean(axis=1)
    start = int(np.argmin(np.linalg.norm(centre - R @ [1.37, 0.5, 0.5], axis=1)))
    cells = [cs.crack(start, R @ [1.0, 0.1, 0.05])]
    rounds = 0
    while cells:
        new = emb.cut(cs.polygon_triangles(cells))
        assert all(len(new.state(c.tet).material_cells()) == 2 for c in cells)
        emb = new
        rounds += 1
        front = cs.front()
        cells = []
        for _, _, n in front[:6]:
            c = cs.crack(n, R @ [1.0, *(0.2 * rng.standard_normal(2))])
            if c is not None:
                cells.append(c)
    assert rounds > 3 and not cs.front()
    assert _shared_face_consistent(cs) and _connected(cs)
    assert emb.n_pieces == 2
    assert check_invariants(emb) == []
    assert np.bincount(emb.pieces, weights=emb.material_volume).sum() == pytest.approx(4.0)


def test_seeded_plane_crack_cuts_a_bar_in_two_at_the_plane():
    mesh = cutfem.box_mesh((4, 1, 1), (8, 2, 2), "6tet")
    emb = cutfem.EmbeddedMesh(mesh)
    fr = Fracture(strength=1.0)
    emb, step = fr.seed(emb, [1.3, 0, 0], [1, 0, 0])
    crossed = np.ptp(np.sign(fr.crack.X[fr.crack.T][:, :, 0] - 1.3), axis=1) > 0
    assert len(step.events) == crossed.sum() == 24
    assert emb.n_pieces == 2
    vol = np.sort(np.bincount(emb.pieces, weights=emb.material_volume))
    assert vol == pytest.approx([1.3, 2.7], rel=1e-12)
    assert sum(e.area for e in step.events) == pytest.approx(1.0, rel=1e-12)
    assert check_invariants(emb) == []


def test_split_of_a_face_neighbour_follows_the_crack():
    mesh = cutfem.box_mesh((1, 1, 1), (1, 1, 1), "6tet")
    cs = CrackSurface(mesh)
    t = 0
    cs.crack(t, [1, 0.2, 0.1])
    for i in range(4):
        n = cs.neighbor(t, i)
        if n < 0:
            continue
        cell = cs.crack(n, [0, 0, 1])                   # asks for another plane
        nodes = set(np.delete(cs.T[t], i).tolist())
        if cell is not None:
            assert cs.face_crossing(t, nodes) == cs.face_crossing(n, nodes)
    assert _shared_face_consistent(cs) and _connected(cs)
    assert all(len(crossed_edges(c.split)) in (3, 4) for c in cs.cells.values())


def test_mts_angle_is_the_erdogan_sih_angle():
    assert mts_angle(1.0, 0.0) == 0.0
    assert np.degrees(mts_angle(0.0, 1.0)) == pytest.approx(-70.5288, abs=1e-3)
    assert np.degrees(mts_angle(0.0, -1.0)) == pytest.approx(70.5288, abs=1e-3)
    for k1, k2 in ((1.0, 0.3), (0.4, 1.0), (1.0, -0.8)):
        th = mts_angle(k1, k2)
        assert k1 * np.sin(th) + k2 * (3 * np.cos(th) - 1) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    (dict(), "needs a strength"),
    (dict(criterion="energy-release-rate"), "needs a toughness"),
    (dict(strength=-1.0), "strength must be"),
    (dict(strength=1.0, criterion="von-mises"), "criterion must be"),
    (dict(strength=1.0, direction="up"), "direction must be"),
    (dict(strength=1.0, max_cracks_per_step=0), "max_cracks_per_step"),
])
def test_bad_fracture_options_raise(kwargs, match):
    with pytest.raises(CutfemError, match=match):
        Fracture(**kwargs)


# ------------------------------------------------------------------ a bar in tension


L, D_MAX, STEPS = 40.0, 0.3, 10


def _bar_problem(emb):
    p = Problem(emb, LinearElastic.from_E_nu(E, NU, density=RHO))
    p.add_dirichlet("x-", components=[0])          # rollers: the stress is uniform, E d / L
    p.add_dirichlet("y-", components=[1])
    p.add_dirichlet("z-", components=[2])
    p.add_dirichlet("x+", value=(D_MAX, 0, 0), components=[0])
    return p


def test_bar_in_tension_breaks_in_the_step_the_stress_reaches_the_strength():
    """Displacement-driven load steps on an aluminium bar: the stress E d / L reaches 300 MPa
    in step 6 (315 MPa; 262.5 in step 5) everywhere at once. The crack appears in that step and
    runs through the section on that stress field (the cap, 30 tetrahedra per evaluation, lets
    it: a brittle bar fails at once); the step is solved again on the cracked mesh: the bar is
    in two pieces and the reaction is zero, and stays zero. The invariants hold after the
    cut."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((L, 10, 10), (8, 2, 2), "6tet"))
    fr = Fracture(strength=STRENGTH, max_cracks_per_step=30)
    log = []

    def record(r):
        _, g, _ = r.problem.evaluate(r.u, r.time, tangent=False)
        xp = np.flatnonzero(np.isclose(r.problem.disc.doflocs[:, 0], L))
        log.append((r.index, r.round, float(g[3 * xp].sum()), r.emb.n_pieces))
        if r.round:
            assert check_invariants(r.emb) == []

    res = run_static(emb, _bar_problem, STEPS, fracture=fr, solver="direct", callback=record)
    first = res.fracture_steps[0][0]
    stress = E * D_MAX / L * np.arange(1, STEPS + 1) / STEPS
    assert first == int(np.argmax(stress >= STRENGTH)) + 1 == 6
    assert all(k == 6 for k, _ in res.fracture_steps)        # it broke within that step
    assert res.emb.n_pieces == 2
    before = [R for k, rnd, R, _ in log if k < 6]
    assert before == pytest.approx(E * 100.0 * D_MAX / L * np.arange(1, 6) / STEPS, rel=1e-9)
    after = [R for k, rnd, R, n in log if n == 2]
    assert len(after) >= 5 and max(abs(R) for R in after) < 1e-8 * before[-1]
    # the stress is uniform: where the crack starts is round-off's choice; it crosses the bar
    # in about one layer of cubes, and each piece is the bar on one side of it
    vol = np.bincount(res.emb.pieces, weights=res.emb.material_volume)
    assert vol.sum() == pytest.approx(4000.0, rel=1e-12)
    cs = fr.crack
    x = np.array([cs.points[v][0] for c in cs.cells.values() for v in c.vertices])
    assert np.ptp(x) <= 1.5 * L / 8
    left = vol[res.emb.pieces[np.argmin(res.emb.mesh.p[0][res.emb.mesh.t[0]])]]
    assert left == pytest.approx(100.0 * x.mean(), abs=100.0 * L / 8)
    assert res.counts["fracture_events"] == len(fr.crack.cells)


def test_bar_pulled_apart_in_dynamics_conserves_energy_then_flies_apart():
    """A free bar given a stretching velocity v = rate (x - L/2) (Newmark, linear material,
    fragment integration): elastic plus kinetic energy is conserved to round-off until the
    stress at the centre reaches the strength; then a crack runs through the section, and
    the two halves fly apart with opposite momenta, their gap growing step by step."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((L, 10, 10), (8, 2, 2), "6tet"))

    def make(e):
        return Problem(e, LinearElastic.from_E_nu(E, NU, density=RHO), integration="fragment")

    p0 = make(emb)
    v0 = np.zeros(p0.n_dofs)
    v0[0::3] = 2500.0 * (p0.disc.doflocs[:, 0] - L / 2)
    log = []

    def record(r):
        energy = 0.5 * np.dot(r.mass * r.v, r.v) + r.problem.energy(r.u)
        m = r.mass[0::3][: r.emb.n_nodes]
        piece_of_node = np.zeros(r.emb.n_nodes, dtype=int)
        piece_of_node[r.emb.mesh.t.T.ravel()] = np.repeat(r.emb.pieces, 4)
        x = r.emb.mesh.p[0] + r.u[0::3][: r.emb.n_nodes]
        vx = r.v[0::3][: r.emb.n_nodes]
        centres = [((m * x)[piece_of_node == p].sum() / m[piece_of_node == p].sum(),
                    (m * vx)[piece_of_node == p].sum()) for p in range(r.emb.n_pieces)]
        log.append((r.index, energy, r.emb.n_pieces, sorted(centres)))

    fr = Fracture(strength=STRENGTH, max_cracks_per_step=30, max_initiations_per_step=1)
    res = run_dynamic(emb, make, 6e-6, 5e-7, fracture=fr, v0=v0,
                      dynamics_options=dict(solver="direct"), callback=record)
    first = res.fracture_steps[0][0]
    assert first > 2
    e0 = log[0][1]
    assert all(abs(en - e0) <= 1e-10 * e0 for k, en, _, _ in log if k <= first)
    broke = [row for row in log if row[2] >= 2]
    assert broke, "the bar did not come apart"
    gaps = [c[-1][0] - c[0][0] for _, _, _, c in broke]
    assert all(b > a for a, b in zip(gaps, gaps[1:], strict=False))       # flying apart
    _, _, _, centres = broke[-1]
    assert centres[0][1] < 0 < centres[-1][1]                             # opposite momenta
    # the total stays near zero (nodes left with a sliver of mass keep their carried
    # acceleration after the cut, which the new mesh does not balance exactly)
    assert abs(sum(c[1] for c in centres)) < 1e-3 * abs(centres[0][1])


# ------------------------------------------------------------------ crack paths in a plate

PLATE = (20.0, 10.5, 0.5)                    # mm; 40 x 21 x 1 cubes of 6 tetrahedra, h = 0.5
H_EL = 0.5


def _plate_run(shear: bool, d: float, steps: int, rounds: int, cap: int):
    """An aluminium plate with an edge crack along y = 5.25 from x = 0 to 5 (seeded: half way
    between two node layers, so the mesh is the same on both faces up to its diagonals),
    gripped on y = 0 and y = 10.5: pulled apart (mode I) or sheared (mode II)."""
    W, H, T = PLATE
    mesh = cutfem.box_mesh(PLATE, (40, 21, 1), "6tet")
    emb = cutfem.EmbeddedMesh(mesh)
    fr = Fracture(strength=STRENGTH, max_cracks_per_step=cap, max_initiations_per_step=0)
    emb, seed = fr.seed(emb, [0, H / 2, 0], [0, 1, 0], box=([0, 0, 0], [5.0, H, T]))

    def make(e):
        p = Problem(e, LinearElastic.from_E_nu(E, NU))
        top, bottom = ((d, 0, 0), (-d, 0, 0)) if shear else ((0, d, 0), (0, -d, 0))
        p.add_dirichlet("y+", value=top)
        p.add_dirichlet("y-", value=bottom)
        return p

    res = run_static(emb, make, steps, fracture=fr, solver="direct", max_rounds=rounds)
    grown = [e for _, f in res.fracture_steps for e in f.events if e.kind == "growth"]
    return fr.crack, grown, res


def _polygon_normal_angle(cs, tet) -> float:
    """Angle (degrees) of a cracked tetrahedron's polygon normal from +y, in the x-y plane."""
    P = np.array([cs.points[v] for v in cs.cells[tet].vertices])
    m = np.zeros(3)
    for k in range(len(P)):
        m += np.cross(P[k], P[(k + 1) % len(P)])
    if m[1] < 0:
        m = -m
    return float(np.degrees(np.arctan2(-m[0], m[1])))


@pytest.mark.slow
def test_mode_one_crack_runs_straight_ahead():
    """Pulled apart, the edge crack grows (re-solved after each evaluation) straight along
    its plane: over at least ten elements of growth no crack vertex leaves y = 5.25 by an
    element size."""
    cs, grown, res = _plate_run(shear=False, d=0.02, steps=3, rounds=8, cap=12)
    tip = max(cs.X[cs.T[e.tet]].mean(axis=0)[0] for e in grown)
    assert tip - 5.0 >= 10 * H_EL
    ys = np.array([cs.points[v][1] for e in grown for v in cs.cells[e.tet].vertices])
    assert np.max(np.abs(ys - PLATE[1] / 2)) < H_EL
    assert res.emb.n_pieces == 1                   # not through the plate yet


def test_mode_two_crack_kinks_by_the_maximum_tangential_stress_angle():
    """Sheared (the grips move +-d along x), the crack's first growth turns by the
    maximum-tangential-stress angle: -70.5 degrees for pure mode II (K_II > 0 for the upper
    face sliding forward: the kink goes towards -y), within 10 degrees, both as computed from
    the fitted stress intensities and as the polygon's actual orientation."""
    cs, grown, _ = _plate_run(shear=True, d=0.05, steps=2, rounds=1, cap=1)
    first = grown[0]
    assert np.degrees(first.kink) == pytest.approx(-70.5, abs=10.0)
    assert _polygon_normal_angle(cs, first.tet) == pytest.approx(-70.5, abs=10.0)
