"""Degeneracy battery in 2D: hard cuts, each checked against the exact invariants, the expected
number of pieces and, where known in closed form, the exact areas.

Mesh: the unit square in 4 x 4 squares (nodes at multiples of 1/4). Coordinates that must lie
*exactly* on a mesh entity are dyadic, so the float input is the intended geometry exactly.
"""

from fractions import Fraction

import numpy as np
import pytest
from conftest2d import assert_sound, embed, piece_areas, soup, square_mesh

from cutfem.cutting.segments import polyline
from cutfem.geometry.exact import float_to_fraction, homogeneous_from_floats
from cutfem.geometry.polygon import signed_area


@pytest.fixture(scope="module", params=["2tri", "2tri-alt", "4tri"])
def mesh(request):
    return square_mesh(4, request.param)


def test_line_through_mesh_vertices(mesh):
    # y = x / 2 + 1/4 passes through the nodes (0, 1/4), (1/2, 1/2), (1, 3/4)
    emb = embed(mesh).cut(soup(((-1, -0.25), (2, 1.25))))
    assert_sound(emb, pieces=2)
    assert piece_areas(emb) == [Fraction(1, 2), Fraction(1, 2)]


def test_cut_ending_exactly_at_a_vertex(mesh):
    emb = embed(mesh).cut(soup(((0.5, 0.5), (-1, -0.25))))
    assert_sound(emb, pieces=1)


def test_cut_along_interior_mesh_edges(mesh):
    emb = embed(mesh).cut(soup(((-1, 0.5), (2, 0.5))))
    assert_sound(emb, pieces=2)
    assert piece_areas(emb) == [Fraction(1, 2), Fraction(1, 2)]
    # the cut lies on mesh edges: no triangle is split, only the edges are covered
    assert emb.n_elements == len(mesh.t.T)


def test_partial_cut_along_a_mesh_edge_and_on_the_boundary(mesh):
    emb = embed(mesh).cut(soup(((0.25, 0.5), (0.625, 0.5)), ((0.25, 0.0), (0.75, 0.0))))
    assert_sound(emb, pieces=1)


def test_coincident_and_overlapping_segments(mesh):
    one = embed(mesh).cut(soup(((-1, 0.3), (2, 0.3))))
    many = embed(mesh).cut(soup(((-1, 0.3), (2, 0.3)), ((-1, 0.3), (2, 0.3)),
                                ((0.1, 0.3), (0.9, 0.3)), ((2, 0.3), (0.5, 0.3)),
                                ((-1, 0.3), (0.5, 0.3))))
    assert_sound(many, pieces=2)
    assert piece_areas(many) == piece_areas(one)
    assert many.n_elements == one.n_elements and many.n_nodes == one.n_nodes


def test_collinear_pieces_of_a_straight_polyline_split_once(mesh):
    P = np.column_stack([np.linspace(-0.5, 1.5, 17), np.full(17, 0.375)])
    chain = embed(mesh).cut(polyline(P))
    line = embed(mesh).cut(soup(((-0.5, 0.375), (1.5, 0.375))))
    assert_sound(chain, pieces=2)
    assert sum(len(chain.state(t).pieces) for t in chain.cut_triangles()) == sum(
        len(line.state(t).pieces) for t in line.cut_triangles())


DIRECTIONS = [(1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2), (3, 1),
              (1, 3), (3, -1), (1, -3), (3, 2), (2, 3), (3, -2), (2, -3)]


@pytest.mark.parametrize("centre", [(0.5, 0.5), (0.3125, 0.4375)])
def test_many_lines_through_one_point(mesh, centre):
    # 16 lines exactly through one point (a mesh node, or a dyadic point inside a triangle):
    # the end points c +- 4 d are exact, so the lines meet exactly there; 32 wedges
    c = np.array(centre)
    lines = [(c - 4.0 * np.array(d), c + 4.0 * np.array(d)) for d in DIRECTIONS]
    emb = embed(mesh).cut(soup(*lines))
    assert_sound(emb, pieces=32)


def test_many_rays_from_one_float_point(mesh):
    # 48 segments that all start exactly at a non-dyadic point: 48 wedges
    c = np.array([0.3, 0.45])
    ang = 2 * np.pi * (np.arange(48) + 0.3) / 48
    rays = [(c, c + 3 * np.array([np.cos(a), np.sin(a)])) for a in ang]
    emb = embed(mesh).cut(soup(*rays))
    assert_sound(emb, pieces=48)


def test_rays_meeting_at_one_point_with_t_junctions(mesh):
    # 12 rays ending exactly at the centre node, and a segment ending on one of them
    c = np.array([0.5, 0.5])
    ang = 2 * np.pi * np.arange(12) / 12 + 0.1
    rays = [(c, c + 2 * np.array([np.cos(a), np.sin(a)])) for a in ang]
    tee = (c + 0.25 * np.array([np.cos(ang[0]), np.sin(ang[0])]), (0.9, 0.0))
    emb = embed(mesh).cut(soup(*rays))
    assert_sound(emb, pieces=12)
    # the tee starts exactly on a ray only if its start is exact: it splits one wedge or not,
    # and either way the invariants hold
    assert_sound(emb.cut(soup(tee)))


@pytest.mark.parametrize("offset", [1e-15, 2.0 ** -50, 1e-300])
def test_tiny_offset_from_a_mesh_line(mesh, offset):
    y = 0.5 + offset
    emb = embed(mesh).cut(soup(((-1, y), (2, y))))
    assert_sound(emb, pieces=2)
    yf = float_to_fraction(y)
    assert piece_areas(emb) == sorted([yf, 1 - yf])
    # slivers of area ~1e-16 keep a positive float material volume
    assert np.all(emb.material_volume > 0)


def test_two_segments_a_tiny_distance_apart(mesh):
    y = 0.3
    y2 = np.nextafter(y, 1.0)
    emb = embed(mesh).cut(soup(((-1, y), (2, y)), ((-1, y2), (2, y2))))
    assert_sound(emb, pieces=3)
    a, b = float_to_fraction(y), float_to_fraction(y2)
    assert piece_areas(emb) == sorted([a, b - a, 1 - b])


def test_nearly_parallel_segments_crossing_inside_one_triangle(mesh):
    emb = embed(mesh).cut(soup(((-1, 0.3), (2, 0.3 + 1e-14)), ((-1, 0.3 + 1e-14), (2, 0.3))))
    assert_sound(emb, pieces=4)


def test_thousand_segments_in_one_triangle():
    # a 1000-gon inside one triangle of the mesh, carved out: one piece with its exact area
    mesh = square_mesh(2, "2tri")
    th = 2 * np.pi * np.arange(1000) / 1000
    P = np.column_stack([0.33 + 0.1 * np.cos(th), 0.17 + 0.1 * np.sin(th)])
    emb = embed(mesh).carve(polyline(P, closed=True))
    exact = signed_area([homogeneous_from_floats(p) for p in P])
    assert len(emb.cut_triangles()) == len(mesh.t.T)
    assert emb.n_elements == 1
    assert_sound(emb, pieces=1, total=exact)


def test_thousand_short_segments_in_one_triangle():
    # 1000 random short segments, all inside the triangle (0, 0), (1/2, 0), (1/2, 1/2)
    rng = np.random.default_rng(7)
    corners = np.array([[0.05, 0.02], [0.48, 0.02], [0.48, 0.45]])

    def inside(n):
        w = rng.dirichlet(np.ones(3), size=n)
        return w @ corners

    a = inside(1000)
    b = a + 0.03 * (inside(1000) - a)
    emb = embed(square_mesh(2, "2tri")).cut(soup(*zip(a, b, strict=True)))
    assert emb.cut_triangles() == [int(emb.locate([[0.4, 0.1]])[0][0])]
    assert_sound(emb)
