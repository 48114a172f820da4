"""Point location (``EmbeddedMesh.locate``, ``cutfem.locate``): the one exact implementation.

Checked against a plain reference that walks every copy in order and tests its closed material
exactly in rational arithmetic (the documented rule: the lowest copy whose closed material cell
holds the point), on uncut, cut and carved meshes, for points inside elements and for points on
faces, vertices and cuts.
"""

from fractions import Fraction

import numpy as np
import pytest
from conftest import octahedron, square

import cutfem
from cutfem.geometry.exact import homogeneous_from_floats
from cutfem.geometry.polyhedron import evaluate


def _in_closed_tet(X, p) -> bool:
    """Exact: is the float point p in the closed tetrahedron with float vertices X (4, 3)?"""
    f = [[Fraction(float(v)) for v in row] for row in X]
    q = [Fraction(float(v)) for v in p]

    def det(a, b, c, d):
        u, v, w = ([y[i] - a[i] for i in range(3)] for y in (b, c, d))
        return (u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
                + u[2] * (v[0] * w[1] - v[1] * w[0]))

    vol = det(*f)
    return all(det(*[q if j == i else f[j] for j in range(4)]) * vol >= 0 for i in range(4))


def _reference(emb, p):
    """The lowest copy whose closed material cell holds p, by walking all copies in order."""
    h = homogeneous_from_floats(p)
    X = emb.base_mesh.p.T[emb.base_mesh.t.T]
    in_box = np.all((X.min(axis=1) <= p) & (X.max(axis=1) >= p), axis=1)   # exact comparisons
    for k in range(emb.n_elements):
        t = int(emb.element_parent[k])
        if not in_box[t] or not _in_closed_tet(X[t], p):
            continue
        st = emb.states.get(t)
        if st is None:
            return k
        cell = int(emb.copy_cell[k])
        for pc in st.cell_pieces(cell):
            if all(f.side * evaluate(key, h) >= 0 for key, f in pc.facets.items()):
                return k
    return None


def _check(emb, pts):
    el, bary = cutfem.locate(emb, pts)
    want = [_reference(emb, p) for p in pts]
    assert el.tolist() == want
    corners = emb.mesh.p.T[emb.mesh.t.T[el]]
    np.testing.assert_allclose(np.einsum("nk,nkd->nd", bary, corners), pts, atol=1e-12)
    np.testing.assert_allclose(bary.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(bary >= -1e-12)
    e2, b2 = emb.locate(pts)                          # the method is the same function
    assert np.array_equal(e2, el) and np.array_equal(b2, bary)
    return el


@pytest.fixture(scope="module")
def perturbed():
    return cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 0.8, 0.6), (2, 2, 2), perturb=0.1, seed=1))


def test_points_inside_a_perturbed_uncut_mesh(perturbed):
    pts = np.array([[0.4, 0.3, 0.2], [0.0, 0.0, 0.0], [1.0, 0.8, 0.6], [0.5, 0.4, 0.3]])
    _check(perturbed, pts)
    rng = np.random.default_rng(3)
    _check(perturbed, rng.uniform(0, 1, (40, 3)) * [1.0, 0.8, 0.6])
    with pytest.raises(cutfem.CutError, match="point 0"):
        cutfem.locate(perturbed, [[2.0, 0.0, 0.0]])


def test_points_on_faces_and_vertices_go_to_the_lowest_element():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (2, 2, 2), "6tet"))
    T = emb.mesh.t.T
    nodes = emb.mesh.p.T
    # every mesh node: the lowest tetrahedron that has it
    el = _check(emb, nodes)
    assert el.tolist() == [int(np.flatnonzero(np.any(T == v, axis=1)).min())
                           for v in range(len(nodes))]
    # face centroids of interior faces: the lower of the two tetrahedra
    top = emb.topology
    pts = top.X[top.T[top.pair_t1[:, None], top.local1]].mean(axis=1)
    el = cutfem.locate(emb, pts)[0]
    both = np.sort(np.column_stack([top.pair_t1, top.pair_t2]), axis=1)
    held = [_reference(emb, p) for p in pts]
    assert el.tolist() == held
    # a centroid of a face is in both tetrahedra exactly only when it is representable; where
    # it is, the lower one wins
    assert np.all((el == both[:, 0]) | (el == both[:, 1]))


def test_points_on_a_cut_go_to_the_lowest_copy():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (2, 2, 2), "6tet")).cut(
        square(2, 0.375))
    rng = np.random.default_rng(0)
    on_cut = np.column_stack([rng.uniform(0, 1, (30, 2)), np.full(30, 0.375)])
    el = _check(emb, on_cut)
    # the cut goes right through: every tetrahedron it crosses has a copy each side
    assert np.all(np.bincount(emb.element_parent)[emb.element_parent[el]] == 2)
    assert np.all(el == emb.copy_offset[emb.element_parent[el]])
    off_cut = on_cut + [0, 0, 1e-3]
    el_up = _check(emb, off_cut)
    el_down = _check(emb, on_cut - [0, 0, 1e-3])
    assert np.all(el_up != el_down)


def test_points_in_a_carved_mesh(perturbed):
    carved = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")).carve(
        octahedron([0.51, 0.49, 0.5], 0.4))
    cut = carved.cut(square(0, 0.5))
    rng = np.random.default_rng(7)
    c = np.array([0.51, 0.49, 0.5])
    pts = rng.uniform(-0.4, 0.4, (200, 3))
    inside = pts[np.abs(pts).sum(axis=1) <= 0.4] + c
    for emb in (carved, cut):
        _check(emb, inside)
        _check(emb, [[0.5, 0.49, 0.5], [0.5, 0.2, 0.5], c + [0.4, 0, 0]])   # on the cut/vertex
        with pytest.raises(cutfem.CutError, match="lies in no material"):
            emb.locate([[0.05, 0.05, 0.05]])                               # carved away


def test_bad_points_are_cut_errors(perturbed):
    for bad in ([[np.nan, 0, 0]], [[0.0, 0.0]], np.zeros((2, 4))):
        with pytest.raises(cutfem.CutError, match="finite with shape"):
            perturbed.locate(bad)


def test_many_points_located_at_once_equal_one_at_a_time():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((2, 1, 1), (8, 4, 4), "5tet", perturb=0.1,
                                               seed=2)).cut(square(1, 0.5))
    pts = np.random.default_rng(5).uniform(0, 1, (500, 3)) * [2, 1, 1]
    el, bary = emb.locate(pts)
    one = [emb.locate(p) for p in pts[::25]]
    assert el[::25].tolist() == [int(e[0]) for e, _ in one]
    np.testing.assert_array_equal(bary[::25], np.vstack([b for _, b in one]))
    sample = np.random.default_rng(6).choice(len(pts), 40, replace=False)
    assert el[sample].tolist() == [_reference(emb, p) for p in pts[sample]]
