"""Fuzz test (issue 7, item 5): random cutting soups against the exact invariants.

Bounded time: each property runs a fixed number of examples on meshes of at most 2^3 cubes.
Coordinates mix a coarse dyadic grid (cuts through nodes, along edges, in face planes,
coincident triangles), tiny dyadic offsets from it (cuts 1e-12 to 1e-15 from mesh entities,
slivers) and arbitrary floats. Failing examples that hypothesis finds go into ``REGRESSIONS``
below and are replayed as explicit ``@example`` cases of every run.

A longer campaign: ``CUTFEM_FUZZ_EXAMPLES=500 pytest tests/test_fuzz.py`` (the default run uses
30 examples for the invariants, 12 for the others).
"""

from __future__ import annotations

import os
from fractions import Fraction

import numpy as np
from conftest import mesh_from_args, octahedron, soup_of
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import cutfem
from cutfem.cutting.checks import check_invariants

grid = st.integers(-2, 10).map(lambda i: i / 8)
tiny = st.sampled_from([0.0, 2.0 ** -40, -(2.0 ** -45), 2.0 ** -50])
coord = st.one_of(grid, st.builds(lambda g, e: g + e, grid, tiny),
                  st.floats(-0.25, 1.25, allow_nan=False, width=64))
point = st.tuples(coord, coord, coord)


def _nondegenerate(t):
    a, b, c = (np.array(p, float) for p in t)
    return np.linalg.norm(np.cross(b - a, c - a)) > 0


triangle = st.tuples(point, point, point).filter(_nondegenerate)
soup = st.lists(triangle, min_size=1, max_size=5)
mesh_args = st.tuples(st.sampled_from(["5tet", "6tet", "bcc"]), st.integers(1, 2),
                      st.sampled_from([0.0, 0.1]), st.integers(0, 3))

#: failing or instructive examples, replayed on every run: (mesh_args, triangles)
REGRESSIONS = [
    # three axis planes and a diagonal through a float (non-dyadic) point: the planes miss a
    # common point by rounding and leave an exact piece of volume 3.6e-51
    (("6tet", 1, 0.0, 0), [((0.3, -1.0, -1.0), (0.3, 3.0, -1.0), (0.3, -1.0, 3.0)),
                           ((-1.0, 0.4, -1.0), (3.0, 0.4, -1.0), (-1.0, 0.4, 3.0)),
                           ((-1.0, -1.0, 0.45), (3.0, -1.0, 0.45), (-1.0, 3.0, 0.45)),
                           ((1.15, 0.0, 0.0), (0.0, 1.15, 0.0), (0.0, 0.0, 1.15))]),
    # coincident triangles and one 2^-50 off a face plane
    (("5tet", 2, 0.0, 0), [((0.5, 0, 0), (0.5, 1, 0), (0.5, 0, 1))] * 2
     + [((0.5 + 2.0 ** -50, -1, -1), (0.5 + 2.0 ** -50, 3, -1), (0.5 + 2.0 ** -50, -1, 3))]),
    # found by hypothesis: a cut tilted by 1e-300 leaves copies of exact volume ~1e-900 whose
    # float material_volume underflows to 0.0 (.notes/core-bugs.md)
    (("6tet", 1, 0.0, 0), [((0.0, 0.0, 1 / 8), (0.0, 1e-300, 0.0), (1 / 8, 0.0, 0.0))]),
    # a triangle through a node and along an edge of a perturbed mesh
    (("bcc", 1, 0.1, 2), [((0, 0, 0), (1, 1, 1), (1, 0, 0.5))]),
]




def _total(emb):
    return sum((emb.material_volume_exact(k) for k in range(emb.n_elements)), Fraction(0))


def with_regressions(*extra):
    """Replay every REGRESSIONS entry as an explicit example (``extra`` arguments appended)."""
    def deco(test):
        for margs, tris in REGRESSIONS:
            test = example(margs, tris, *extra)(test)
        return test
    return deco


N = int(os.environ.get("CUTFEM_FUZZ_EXAMPLES", "0"))
FUZZ = settings(max_examples=N or 30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
SMALL = settings(max_examples=N or 12, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow])


@FUZZ
@given(mesh_args, soup)
@with_regressions()
def test_fuzz_invariants(margs, tris):
    base = cutfem.EmbeddedMesh(mesh_from_args(margs))
    emb = base.cut(soup_of(tris))
    assert check_invariants(emb) == []
    assert np.all(emb.material_fraction > 0) and np.all(emb.material_fraction <= 1 + 1e-15)
    assert _total(emb) == _total(base)
    assert np.all(np.isfinite(emb.mesh.p))


@SMALL
@given(mesh_args, soup, st.integers(1, 4))
@with_regressions(2)
def test_fuzz_incremental_equals_batch(margs, tris, k):
    # cutting in two batches gives the same subdivision as cutting at once
    base = cutfem.EmbeddedMesh(mesh_from_args(margs))
    k = min(k, len(tris))
    once = base.cut(soup_of(tris))
    twice = base.cut(soup_of(tris[:k]))
    if k < len(tris):
        twice = twice.cut(soup_of(tris[k:]))
    assert check_invariants(twice) == []
    assert once.n_pieces == twice.n_pieces
    vol = sorted(np.bincount(once.pieces, once.material_volume))
    assert np.allclose(vol, sorted(np.bincount(twice.pieces, twice.material_volume)),
                       rtol=0, atol=1e-15)


@SMALL
@given(mesh_args, point, st.sampled_from([2.0 ** -30, 0.1, 0.3, 0.7]), soup)
# found by hypothesis: the winding number of a carved piece overflowed a float conversion
# (OverflowError in cutfem/geometry/winding.py; fixed in the core since)
@example(("6tet", 2, 0.1, 3), (0.0, 0.5, 0.5), 0.1,
         [((0.0, 0.0, 0.0), (0.0, 0.0, 1 / 8), (0.0, 1 / 8, 0.0))])
def test_fuzz_carve_then_cut(margs, centre, radius, tris):
    base = cutfem.EmbeddedMesh(mesh_from_args(margs))
    pts, oct_tris = octahedron(np.clip(centre, 0.1, 0.9), radius)
    try:
        carved = base.carve((pts, oct_tris))
    except cutfem.SurfaceError:           # no material inside: a clean error is the contract
        return
    assert check_invariants(carved) == []
    emb = carved.cut(soup_of(tris))
    assert check_invariants(emb) == []
    assert _total(emb) == _total(carved)
