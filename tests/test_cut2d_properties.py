"""Property tests in 2D: random triangle meshes, random segment soups, degeneracies on purpose.

Coordinates are snapped to a coarse dyadic grid, so cuts through nodes, along edges, collinear,
coincident and overlapping segments and T-junctions occur often.
"""

from fractions import Fraction

import numpy as np
from conftest2d import assert_sound, embed, exact_state, piece_areas, soup
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import cutfem

coord = st.integers(-2, 10).map(lambda i: i / 8)
point = st.tuples(coord, coord)
segment = st.tuples(point, point).filter(lambda s: s[0] != s[1])
soups = st.lists(segment, min_size=1, max_size=6)
mesh_args = st.tuples(st.sampled_from(["2tri", "2tri-alt", "4tri"]), st.integers(1, 4),
                      st.sampled_from([0.0, 0.15]), st.integers(0, 3))


def mesh_of(args):
    pattern, n, perturb, seed = args
    return cutfem.box_mesh((1.0, 1.0), (n, n), pattern, perturb=perturb, seed=seed)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mesh_args, soups)
@example(("2tri", 2, 0.0, 0), [((0, 0), (1, 1))])                       # along a diagonal
@example(("4tri", 1, 0.0, 0), [((0, 0.5), (1, 0.5))] * 2)                # coincident
@example(("2tri", 2, 0.0, 0), [((0, 0.5), (0.75, 0.5)), ((0.25, 0.5), (1, 0.5))])  # overlapping
@example(("2tri", 2, 0.0, 0), [((0, 0), (1, 0))])                        # on the boundary
def test_random_soups_keep_invariants(margs, segs):
    emb = embed(mesh_of(margs)).cut(soup(*segs))
    assert_sound(emb)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mesh_args, soups, st.randoms(use_true_random=False))
def test_shuffling_and_reversing_segments_changes_nothing(margs, segs, rnd):
    mesh = mesh_of(margs)
    a = embed(mesh).cut(soup(*segs))
    shuffled = [s if rnd.random() < 0.5 else (s[1], s[0]) for s in segs]
    rnd.shuffle(shuffled)
    b = embed(mesh).cut(soup(*shuffled))
    assert exact_state(a) == exact_state(b)
    assert abs(a.material_boundary().length() - b.material_boundary().length()) < 1e-12


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mesh_args, soups, st.integers(1, 5))
def test_cutting_in_batches_gives_the_same_cells(margs, segs, split):
    mesh = mesh_of(margs)
    one = embed(mesh).cut(soup(*segs))
    two = embed(mesh).cut(soup(*segs[:split]))
    if segs[split:]:
        two = two.cut(soup(*segs[split:]))
    assert_sound(two)
    assert piece_areas(two) == piece_areas(one)
    assert two.n_pieces == one.n_pieces


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mesh_args, st.lists(coord, min_size=1, max_size=3, unique=True),
       st.lists(coord, min_size=1, max_size=3, unique=True))
def test_grid_of_lines_gives_the_product_of_strips(margs, xs, ys):
    xs = [x for x in xs if 0 < x < 1]
    ys = [y for y in ys if 0 < y < 1]
    lines = [((x, -1), (x, 2)) for x in xs] + [((-1, y), (2, y)) for y in ys]
    if not lines:
        return
    emb = embed(mesh_of(margs)).cut(soup(*lines))

    def strips(cuts):
        b = [Fraction(0)] + sorted(Fraction(c) for c in cuts) + [Fraction(1)]
        return [b[i + 1] - b[i] for i in range(len(b) - 1)]

    assert_sound(emb, pieces=(len(xs) + 1) * (len(ys) + 1))
    assert piece_areas(emb) == sorted(a * b for a in strips(xs) for b in strips(ys))


def test_material_fraction_is_a_fraction_of_the_parent():
    emb = embed(mesh_of(("2tri-alt", 3, 0.15, 1))).cut(soup(((0.1, 0.05), (0.95, 0.9))))
    assert np.all(emb.material_fraction > 0) and np.all(emb.material_fraction <= 1 + 1e-15)
