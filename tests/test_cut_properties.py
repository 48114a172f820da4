"""Property tests: random meshes and random cutting soups, degeneracies made on purpose.

Coordinates are snapped to a coarse dyadic grid, so cuts through nodes, along edges, in face
planes, coincident and coplanar triangles occur often. Failing examples that hypothesis found
are kept below as explicit examples.
"""

import numpy as np
from conftest import mesh_from_args, soup_of
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import cutfem
from cutfem.cutting.checks import check_invariants

coord = st.integers(-2, 10).map(lambda i: i / 8)
point = st.tuples(coord, coord, coord)
triangle = st.tuples(point, point, point).filter(
    lambda t: np.linalg.norm(np.cross(np.subtract(t[1], t[0]), np.subtract(t[2], t[0]))) > 0)
soup = st.lists(triangle, min_size=1, max_size=4)
mesh_args = st.tuples(st.sampled_from(["5tet", "6tet", "bcc"]), st.integers(1, 2),
                      st.sampled_from([0.0, 0.1]), st.integers(0, 3))




@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mesh_args, soup)
@example(("6tet", 1, 0.0, 0), [((0, 0, 0), (1, 1, 1), (1, 0, 0.5))])
@example(("5tet", 1, 0.0, 0), [((0, 0, 0), (1, 0, 0), (0, 1, 0))] * 2)
def test_random_soups_keep_invariants(margs, tris):
    emb = cutfem.EmbeddedMesh(mesh_from_args(margs)).cut(soup_of(tris))
    assert check_invariants(emb) == []
    assert np.all(emb.material_fraction > 0) and np.all(emb.material_fraction <= 1 + 1e-15)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mesh_args, soup, st.randoms(use_true_random=False))
def test_random_soups_do_not_depend_on_order(margs, tris, rnd):
    mesh = mesh_from_args(margs)
    a = cutfem.EmbeddedMesh(mesh).cut(soup_of(tris))
    shuffled = list(tris)
    rnd.shuffle(shuffled)
    b = cutfem.EmbeddedMesh(mesh).cut(soup_of(shuffled))
    assert a.n_pieces == b.n_pieces
    # exact piece volumes: a float sum over copies would depend on the copies' order
    assert sorted(_piece_volumes(a)) == sorted(_piece_volumes(b))
    assert abs(a.material_surface().area() - b.material_surface().area()) < 1e-12


def _piece_volumes(emb) -> list:
    vol = [0] * emb.n_pieces
    for k in range(emb.n_elements):
        vol[int(emb.pieces[k])] += emb.material_volume_exact(k)
    return vol
