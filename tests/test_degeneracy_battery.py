"""Degeneracy battery (issue 7, item 1): hard cuts, each a test, each checked against the exact
invariants of :func:`cutfem.cutting.checks.check_invariants`.

Mesh: the unit cube in 2 x 2 x 2 cells of 6 tetrahedra (nodes at multiples of 1/2). Coordinates
that must be *exactly* on a mesh entity or on each other's planes are dyadic rationals, so the
float input is the intended geometry exactly (every float is converted to a rational exactly).

Besides the invariants (volumes tile, both sides of every face agree, every piece's surface is
closed and encloses its volume exactly), each test checks the expected number of pieces and,
where it is known in closed form, the exact volume of a piece.
"""

from __future__ import annotations

import time
from fractions import Fraction

import numpy as np
import pytest
from conftest import merge, octahedron, square

import cutfem
from cutfem.cutting.checks import check_invariants


@pytest.fixture(scope="module")
def cube():
    return cutfem.box_mesh((1, 1, 1), (2, 2, 2), "6tet")


def piece_volumes(emb) -> list[Fraction]:
    """Exact material volume of every piece, sorted."""
    vol = [Fraction(0)] * emb.n_pieces
    for k in range(emb.n_elements):
        vol[int(emb.pieces[k])] += emb.material_volume_exact(k)
    return sorted(vol)


def assert_sound(emb, pieces: int | None = None, total: Fraction = Fraction(1)):
    """Exact invariants, material fractions in (0, 1], exact total volume, finite mesh."""
    assert check_invariants(emb) == []
    frac = emb.material_fraction
    assert np.all(frac > 0) and np.all(frac <= 1 + 1e-15)
    assert sum(piece_volumes(emb), Fraction(0)) == total
    assert np.all(np.isfinite(emb.mesh.p))
    if pieces is not None:
        assert emb.n_pieces == pieces


def big_triangle(c, a, b, scale=8.0):
    """A triangle containing point ``c`` spanned by directions ``a``, ``b`` (exact if dyadic)."""
    c, a, b = (np.asarray(v, float) for v in (c, a, b))
    pts = np.array([c + scale * a, c + scale * b, c - scale * (a + b)])
    return pts, np.array([[0, 1, 2]])


def test_plane_through_mesh_vertex(cube):
    # plane with normal (1, 2, 3) exactly through the node (1/2, 1/2, 1/2)
    emb = cutfem.EmbeddedMesh(cube).cut(big_triangle([0.5] * 3, [2, -1, 0], [3, 0, -1]))
    assert_sound(emb, pieces=2)
    assert emb.n_nodes > 27


def test_partial_cut_ending_at_a_vertex(cube):
    tri = np.array([[0.5, 0.5, 0.5], [0.5, -1.0, -1.0], [2.0, -1.0, 0.5]])
    emb = cutfem.EmbeddedMesh(cube).cut((tri, np.array([[0, 1, 2]])))
    assert_sound(emb, pieces=1)


def test_plane_along_mesh_edge(cube):
    # plane y + z = 1 holds the interior mesh edge y = z = 1/2 and the edges y=1,z=0 / y=0,z=1
    emb = cutfem.EmbeddedMesh(cube).cut(big_triangle([0.5] * 3, [1, 0, 0], [0, 1, -1]))
    assert_sound(emb, pieces=2)
    assert piece_volumes(emb) == [Fraction(1, 2), Fraction(1, 2)]


def test_triangle_bounded_by_mesh_edge(cube):
    # one edge of the triangle is exactly the mesh edge (0, .5, .5)-(.5, .5, .5)
    tri = np.array([[0.0, 0.5, 0.5], [0.5, 0.5, 0.5], [0.25, 0.875, 0.125]])
    emb = cutfem.EmbeddedMesh(cube).cut((tri, np.array([[0, 1, 2]])))
    assert_sound(emb, pieces=1)


def test_cut_in_mesh_face_plane(cube):
    emb = cutfem.EmbeddedMesh(cube).cut(square(0, 0.5))
    assert_sound(emb, pieces=2)
    assert emb.n_elements == cube.t.shape[1]            # faces are cut, no tetrahedron copied
    assert piece_volumes(emb) == [Fraction(1, 2), Fraction(1, 2)]


def test_triangle_inside_one_mesh_face(cube):
    tri = np.array([[0.5, 0.0625, 0.0625], [0.5, 0.125, 0.0625], [0.5, 0.0625, 0.125]])
    emb = cutfem.EmbeddedMesh(cube).cut((tri, np.array([[0, 1, 2]])))
    assert_sound(emb, pieces=1)


@pytest.mark.parametrize("reverse", [False, True])
def test_two_coincident_triangles(cube, reverse):
    s = big_triangle([0.3125, 0.4375, 0.375], [1, -1, 0], [0, 1, -0.5])
    twin = (s[0].copy(), s[1][:, ::-1] if reverse else s[1])
    once = cutfem.EmbeddedMesh(cube).cut(s)
    twice = cutfem.EmbeddedMesh(cube).cut(merge(s, twin))
    assert_sound(twice, pieces=2)
    assert piece_volumes(twice) == piece_volumes(once)
    assert twice.n_elements == once.n_elements and twice.n_nodes == once.n_nodes


@pytest.mark.parametrize("deformed", [False, True])
def test_recut_an_earlier_cut_exactly(cube, deformed):
    s = big_triangle([0.3125, 0.4375, 0.375], [1, -1, 0], [0, 1, -0.5])
    first = cutfem.EmbeddedMesh(cube).cut(s)
    # through ``positions`` equal to rest: the exact world-to-rest maps are the identity
    again = first.cut(s, positions=first.mesh.p.T.copy() if deformed else None)
    assert_sound(again, pieces=2)
    assert piece_volumes(again) == piece_volumes(first)
    assert again.n_elements == first.n_elements and again.n_nodes == first.n_nodes
    assert np.array_equal(again.copy_origin, np.arange(first.n_elements))


@pytest.mark.parametrize("centre", [(0.375, 0.4375, 0.3125), (0.5, 0.5, 0.5)],
                         ids=["inside-a-tet", "at-a-mesh-vertex"])
def test_four_cuts_through_one_point(cube, centre):
    # three axis planes and the plane x + y + z = const, all exactly through ``centre``:
    # 8 octants, 6 of which the fourth plane splits -> 14 pieces (none of zero volume)
    c = np.array(centre)
    cuts = [big_triangle(c, a, b) for a, b in (([0, 1, 0], [0, 0, 1]), ([1, 0, 0], [0, 0, 1]),
                                               ([1, 0, 0], [0, 1, 0]), ([1, -1, 0], [0, 1, -1]))]
    emb = cutfem.EmbeddedMesh(cube).cut(merge(*cuts))
    assert_sound(emb, pieces=14)
    assert min(piece_volumes(emb)) > 0


def test_cutting_triangle_smaller_than_1e_9_of_element(cube):
    h = 2.0 ** -34                                       # 5.8e-11 against elements of size 1/2
    tri = np.array([[0.3, 0.2, 0.1], [0.3 + h, 0.2, 0.1], [0.3, 0.2 + h, 0.1 + h / 3]])
    emb = cutfem.EmbeddedMesh(cube).cut((tri, np.array([[0, 1, 2]])))
    assert_sound(emb, pieces=1)


def test_tiny_closed_pocket(cube):
    # a closed octahedron of radius 2^-34 cuts out a piece of exact volume 4/3 r^3
    r = 2.0 ** -34
    emb = cutfem.EmbeddedMesh(cube).cut(octahedron([0.3125, 0.1875, 0.125], r))
    assert_sound(emb, pieces=2)
    assert piece_volumes(emb)[0] == Fraction(4, 3) * Fraction(r) ** 3


def test_cut_1e_15_from_a_face(cube):
    eps = 2.0 ** -50                                     # 8.9e-16
    emb = cutfem.EmbeddedMesh(cube).cut(square(0, 0.5 + eps))
    assert_sound(emb, pieces=2)
    assert piece_volumes(emb)[1] == Fraction(1, 2) + Fraction(eps)
    assert emb.material_fraction.min() < 1e-14


def test_material_sliver_thinner_than_1e_12(cube):
    x, eps = 0.296875, 2.0 ** -41                        # a slab 4.5e-13 thick
    emb = cutfem.EmbeddedMesh(cube).cut(merge(square(0, x), square(0, x + eps)))
    assert_sound(emb, pieces=3)
    assert piece_volumes(emb)[0] == Fraction(eps)


def fan(n: int, step: float):
    """``n`` half-planes hinged on the line y = .37, z = .41, at angles ``step`` apart."""
    pts, tris = [], []
    for i in range(n):
        a = 0.01 + i * step
        pts += [[-1.0, 0.37, 0.41], [2.0, 0.37, 0.41],
                [0.5, 0.37 + 3.0 * np.sin(a), 0.41 + 3.0 * np.cos(a)]]
        tris.append([3 * i, 3 * i + 1, 3 * i + 2])
    return np.array(pts), np.array(tris)


def test_near_coplanar_fan_of_100_cuts():
    # 100 half-planes 1e-9 rad apart: 99 thin wedges and the rest of the cube
    mesh = cutfem.box_mesh((1, 1, 1), (1, 1, 1), "6tet")
    emb = cutfem.EmbeddedMesh(mesh).cut(fan(100, 1e-9))
    assert_sound(emb, pieces=100)
    assert min(piece_volumes(emb)) > 0


ONE_TET = (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]), np.array([[0, 1, 2, 3]]))


def sphere_cap(n_theta: int, n_phi: int, centre=(0.25, 0.25, 0.25), r=0.15):
    """A triangulated sphere with polar caps open: 2 (n_theta - 1) n_phi triangles."""
    th = np.linspace(0.2, np.pi - 0.2, n_theta)
    ph = np.linspace(0, 2 * np.pi, n_phi, endpoint=False)
    T, P = np.meshgrid(th, ph, indexing="ij")
    pts = np.asarray(centre) + r * np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P),
                                             np.cos(T)], -1).reshape(-1, 3)
    tris = []
    for i in range(n_theta - 1):
        for j in range(n_phi):
            a, b = i * n_phi + j, i * n_phi + (j + 1) % n_phi
            tris += [[a, b, b + n_phi], [a, b + n_phi, a + n_phi]]
    return pts, np.array(tris)


def random_soup(n: int, seed: int = 0, size: float = 0.08):
    """``n`` random, mutually intersecting triangles of size ~``size`` in the unit tetrahedron."""
    rng = np.random.default_rng(seed)
    c = rng.dirichlet(np.ones(4), size=n)[:, 1:]
    pts = (c[:, None, :] + size * rng.standard_normal((n, 3, 3))).reshape(-1, 3)
    return pts, np.arange(3 * n).reshape(-1, 3)


def test_many_triangles_in_one_tetrahedron_default():
    # default-run variants: 50 random intersecting triangles (cost grows ~ n^3, see the slow
    # test) and a 200-triangle curved sheet
    for soup in (random_soup(50), sphere_cap(6, 20)):
        emb = cutfem.EmbeddedMesh(ONE_TET).cut(soup)
        assert_sound(emb, pieces=1, total=Fraction(1, 6))


@pytest.mark.slow
def test_1000_triangles_in_one_tetrahedron():
    # 1000 triangles of a curved sheet (open sphere) inside one tetrahedron
    soup = sphere_cap(11, 50)
    assert len(soup[1]) == 1000
    t0 = time.perf_counter()
    emb = cutfem.EmbeddedMesh(ONE_TET).cut(soup)
    print(f"1000 triangles: cut in {time.perf_counter() - t0:.1f} s")
    assert_sound(emb, pieces=1, total=Fraction(1, 6))


@pytest.mark.slow
def test_1000_closed_triangles_in_one_tetrahedron():
    # the same count as a closed surface: a piece floating inside the tetrahedron
    pts, tris = sphere_cap(11, 50)
    emb = cutfem.EmbeddedMesh(ONE_TET).cut(_close_caps(pts, tris, 11, 50))
    assert_sound(emb, pieces=2, total=Fraction(1, 6))


def _close_caps(pts, tris, n_theta, n_phi):
    c = pts.reshape(n_theta, n_phi, 3)
    top = c[0].mean(axis=0)
    bottom = c[-1].mean(axis=0)
    P = np.vstack([pts, top, bottom])
    it, ib = len(pts), len(pts) + 1
    extra = []
    for j in range(n_phi):
        a, b = j, (j + 1) % n_phi
        extra.append([it, b, a])
        extra.append([ib, (n_theta - 1) * n_phi + a, (n_theta - 1) * n_phi + b])
    return P, np.vstack([tris, np.array(extra)])
