"""The exact 2D cutter: grids of lines, partial cuts, cuts of cuts, deformed cuts, carving."""

from fractions import Fraction

import numpy as np
import pytest
from conftest2d import assert_sound, embed, piece_areas, soup, square_mesh

from cutfem.cutting.checks2d import check_invariants
from cutfem.cutting.segments import polyline
from cutfem.geometry.exact import float_to_fraction, homogeneous_from_floats
from cutfem.geometry.polygon import signed_area

PATTERNS = ["2tri", "2tri-alt", "4tri"]


def grid_lines(xs, ys, lo=-0.5, hi=1.5):
    return soup(*[((x, lo), (x, hi)) for x in xs], *[((lo, y), (hi, y)) for y in ys])


def strip_lengths(cuts):
    b = [Fraction(0)] + sorted(float_to_fraction(x) for x in cuts) + [Fraction(1)]
    return [b[i + 1] - b[i] for i in range(len(b) - 1)]


@pytest.mark.parametrize("pattern", PATTERNS)
@pytest.mark.parametrize("perturb", [0.0, 0.15])
def test_m_vertical_n_horizontal_lines_give_exact_rectangles(pattern, perturb):
    xs, ys = [0.31, 0.5, 0.77], [0.1, 0.625]        # 0.5 and 0.625 lie on mesh lines at n = 8
    emb = embed(square_mesh(8, pattern, perturb, seed=3)).cut(grid_lines(xs, ys))
    assert_sound(emb, pieces=(len(xs) + 1) * (len(ys) + 1))
    expect = sorted(a * b for a in strip_lengths(xs) for b in strip_lengths(ys))
    assert piece_areas(emb) == expect


def test_paper_fig7_segment_spanning_three_triangles():
    """Paper Fig. 7: one cutting segment through three triangles of the background mesh."""
    mesh = square_mesh(2, "2tri")
    emb = embed(mesh).cut(soup(((0.1, 0.3), (0.9, 0.45))))
    assert_sound(emb, pieces=1)
    touched = emb.cut_triangles()
    assert len(touched) == 3
    # every triangle the segment crosses from edge to edge gets one copy per side
    assert emb.n_elements == len(mesh.t.T) + sum(
        1 for t in touched if emb.state(t).n_cells == 2)


def test_partial_cut_inside_one_triangle_is_one_cell():
    emb = embed(square_mesh(2)).cut(soup(((0.05, 0.02), (0.3, 0.1))))
    assert_sound(emb, pieces=1)
    assert emb.n_elements == 8 and emb.n_nodes == 9


def test_t_junction_and_cut_of_a_cut():
    # a horizontal cut across, then a vertical one ending exactly on it: three pieces
    mesh = square_mesh(4, "2tri-alt")
    first = embed(mesh).cut(soup(((-1, 0.4), (2, 0.4))))
    both = first.cut(soup(((0.3, 0.4), (0.3, -1))))
    assert_sound(first, pieces=2)
    assert_sound(both, pieces=3)
    y, x = float_to_fraction(0.4), float_to_fraction(0.3)
    assert piece_areas(both) == sorted([1 - y, x * y, (1 - x) * y])
    # in one batch, in the other order: the same cells
    one = embed(mesh).cut(soup(((0.3, 0.4), (0.3, -1)), ((-1, 0.4), (2, 0.4))))
    assert piece_areas(one) == piece_areas(both) and one.n_elements == both.n_elements


def test_self_intersecting_polyline_with_loops():
    # a figure of eight whose lobes both reach outside the square cut out two lens pieces
    t = np.linspace(0, 2 * np.pi, 97)
    P = np.column_stack([0.5 + 0.7 * np.sin(t), 0.5 + 0.3 * np.sin(2 * t)])
    emb = embed(square_mesh(6, "4tri")).cut(polyline(P, closed=True))
    assert_sound(emb)
    assert emb.n_pieces >= 3


def test_cut_in_deformed_positions_equals_cut_at_rest():
    """A dyadic affine map of the mesh and of the cut: the same cells, exactly."""
    mesh = square_mesh(4, "2tri")
    A, b = np.array([[1.5, 0.25], [-0.5, 0.75]]), np.array([0.125, -2.0])
    cut = soup(((-0.25, 0.3125), (1.3125, 0.5625)), ((0.625, -0.125), (0.375, 1.25)))
    rest = embed(mesh).cut(cut)
    emb = embed(mesh)
    x = emb.mesh.p.T @ A.T + b
    moved = emb.cut((cut[0] @ A.T + b, cut[1]), positions=x)
    assert_sound(moved, pieces=4)
    assert piece_areas(moved) == piece_areas(rest)
    assert moved.n_elements == rest.n_elements and moved.n_nodes == rest.n_nodes


def test_progressive_cut_on_a_deformed_mesh_follows_the_copies():
    # the second cut is placed against positions where the first cut's two sides have moved
    # apart: it must only cut the side it is drawn on
    mesh = square_mesh(4, "2tri")
    first = embed(mesh).cut(soup(((-1, 0.5), (2, 0.5))))
    x = first.mesh.p.T.copy()
    top = first.pieces[first.locate([[0.5, 0.9]])[0][0]]
    upper = np.zeros(first.n_nodes, dtype=bool)
    upper[first.copy_nodes[first.pieces == top].ravel()] = True
    x[upper, 1] += 0.25                                   # the upper part moves up by 1/4
    second = first.cut(soup(((0.5, 0.55), (0.5, 0.7))), positions=x)   # in the gap: nothing
    assert second.n_pieces == 2 and second.n_elements == first.n_elements
    third = first.cut(soup(((0.5, -1), (0.5, 0.6))), positions=x)      # the lower part only
    assert_sound(third, pieces=3)
    assert piece_areas(third) == sorted([Fraction(1, 2), Fraction(1, 4), Fraction(1, 4)])


def test_transfer_and_origins():
    mesh = square_mesh(4)
    emb = embed(mesh)
    cut = emb.cut(soup(((-1, 0.3), (2, 0.3))))
    u = np.arange(emb.n_nodes * 2, dtype=float).reshape(-1, 2)
    v = cut.transfer(u)
    assert v.shape == (cut.n_nodes, 2)
    assert np.array_equal(v, u[cut.node_parent])
    assert np.array_equal(cut.element_parent, emb.element_parent[cut.copy_origin])


def test_locate_is_exact_and_picks_the_material_copy():
    emb = embed(square_mesh(2)).cut(soup(((-1, 0.25), (2, 0.25))))
    k, bary = emb.locate([[0.3, 0.2], [0.3, 0.3], [0.3, 0.25]])
    assert emb.pieces[k[0]] != emb.pieces[k[1]]
    assert np.allclose(bary.sum(axis=1), 1.0)
    x = emb.mesh.p.T[emb.copy_nodes[k]]
    assert np.allclose(np.einsum("nk,nkd->nd", bary, x), [[0.3, 0.2], [0.3, 0.3], [0.3, 0.25]])
    assert k[2] == min(k[0], k[1])                    # a point on the cut: the lower copy


def polygon_area(P) -> Fraction:
    return signed_area([homogeneous_from_floats(p) for p in P])


@pytest.mark.parametrize("pattern", PATTERNS)
def test_carve_keeps_exactly_the_polygon(pattern):
    th = np.linspace(0, 2 * np.pi, 37)[:-1]
    P = np.column_stack([0.5 + 0.37 * np.cos(th), 0.47 + 0.31 * np.sin(th)])
    emb = embed(square_mesh(6, pattern)).carve(polyline(P, closed=True))
    assert_sound(emb, pieces=1, total=polygon_area(P))
    # clockwise: the winding number is -1 inside, and the same material is kept
    cw = embed(square_mesh(6, pattern)).carve(polyline(P[::-1], closed=True))
    assert piece_areas(cw) == piece_areas(emb)


def test_carve_with_a_hole_and_a_polygon_larger_than_the_mesh():
    outer = np.array([[-1, -1], [2, -1], [2, 2], [-1, 2]], float)
    hole = np.array([[0.3, 0.3], [0.3, 0.7], [0.7, 0.7], [0.7, 0.3]])      # clockwise: a hole
    pts = np.vstack([outer, hole])
    segs = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4]])
    emb = embed(square_mesh(5, "2tri-alt")).carve((pts, segs))
    side = float_to_fraction(0.7) - float_to_fraction(0.3)
    assert_sound(emb, pieces=1, total=1 - side * side)
    b = emb.material_boundary()
    assert abs(b.length() - (4 + 4 * 0.4)) < 1e-12
    # the hole's boundary runs clockwise: material on the left of every segment
    mid = 0.5 * (b.points[b.segments[:, 0]] + b.points[b.segments[:, 1]])
    probe = mid - 1e-6 * b.normals()
    inside_hole = np.all((probe > 0.3) & (probe < 0.7), axis=1)
    assert not inside_hole.any()


def test_cut_after_carve_and_boundary_stays_closed():
    # a circle made exactly symmetric about y = 1/2 (1 - y is exact for y in [1/2, 1])
    th = np.linspace(0, np.pi, 21)
    upper = np.column_stack([0.5 + 0.4 * np.cos(th), 0.5 + 0.4 * np.sin(th)])
    upper[[0, -1], 1] = 0.5
    lower = np.column_stack([upper[-2:0:-1, 0], 1 - upper[-2:0:-1, 1]])
    P = np.vstack([upper, lower])
    carved = embed(square_mesh(6, "4tri")).carve(polyline(P, closed=True))
    cut = carved.cut(soup(((-1, 0.5), (2, 0.5))))
    assert_sound(cut, pieces=2, total=polygon_area(P))
    assert piece_areas(cut)[0] == piece_areas(cut)[1]
    assert check_invariants(cut) == []


def test_material_boundary_embedding_moves_with_the_nodes():
    emb = embed(square_mesh(3)).cut(soup(((0.1, 0.2), (0.9, 0.8))))
    b = emb.material_boundary()
    assert np.allclose(b.positions(emb.mesh.p.T), b.points)
    A = np.array([[1.1, 0.2], [-0.3, 0.9]])
    assert np.allclose(b.positions(emb.mesh.p.T @ A.T), b.points @ A.T)
    # the segments of the cut carry their own copy's barycentrics
    x = emb.mesh.p.T[b.element_nodes[b.segment_element]]              # (m, 3, 2)
    ends = np.einsum("mkj,mjd->mkd", b.segment_bary, x)
    assert np.allclose(ends, b.points[b.segments])
    assert b.segment_cut.sum() > 0
