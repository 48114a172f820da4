"""Free-floating pieces: detected before solving, reported by label, or dropped on request."""

import numpy as np
import pytest

import cutfem
from cutfem.fem import LinearElastic, NeoHookean, Problem, piece_labels


@pytest.fixture(scope="module")
def two_boxes():
    a = cutfem.box_mesh((1.0, 1.0, 1.0), (2, 2, 2))
    b = cutfem.box_mesh((1.0, 1.0, 1.0), (2, 2, 2), origin=(2.0, 0.0, 0.0))
    pts = np.vstack([a.p.T, b.p.T])                     # nodes NOT shared
    tets = np.vstack([a.t.T, b.t.T + a.p.shape[1]])
    emb = cutfem.EmbeddedMesh((pts, tets))
    labels = piece_labels(emb)
    n = a.t.shape[1]
    assert len(np.unique(labels)) == 2
    return emb, int(labels[0]), int(labels[n])


def _problem(emb, mat=None, order=1):
    prob = Problem(emb, mat or LinearElastic.from_E_nu(100.0, 0.3, density=1.0), order=order)
    prob.add_dirichlet("x-")
    prob.add_gravity((0.0, -1.0, 0.0))
    return prob


@pytest.mark.parametrize("solver", ["amg", "direct"])
def test_free_piece_is_reported(two_boxes, solver):
    emb, clamped, free = two_boxes
    prob = _problem(emb)
    with pytest.raises(cutfem.SingularSystemError) as err:
        prob.solve(solver=solver)
    assert err.value.pieces == [free]
    assert f"piece {free}" in str(err.value)


@pytest.mark.parametrize("order", [1, 2])
def test_drop_mode_solves_supported_part(two_boxes, order):
    emb, clamped, free = two_boxes
    prob = _problem(emb, order=order)
    res = prob.solve(free_pieces="drop")
    assert res.dropped_pieces == [free]
    labels = piece_labels(emb)
    nodes_free = np.unique(emb.mesh.t[:, labels == free])
    nodes_clamped = np.unique(emb.mesh.t[:, labels == clamped])
    assert np.all(res.displacement[nodes_free] == 0.0)
    assert res.displacement[nodes_clamped, 1].min() < -1e-4        # sags under gravity
    # same as solving the supported box alone
    alone = cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 1.0, 1.0), (2, 2, 2)))
    ref = _problem(alone, order=order).solve()
    xa = emb.mesh.p.T[nodes_clamped]
    xb = alone.mesh.p.T
    ia, ib = np.lexsort(xa.T), np.lexsort(xb.T)
    np.testing.assert_allclose(xa[ia], xb[ib], atol=1e-14)
    np.testing.assert_allclose(res.displacement[nodes_clamped][ia], ref.displacement[ib],
                               atol=1e-10)


def test_nonlinear_free_piece(two_boxes):
    emb, _, free = two_boxes
    with pytest.raises(cutfem.SingularSystemError) as err:
        _problem(emb, NeoHookean.from_E_nu(100.0, 0.3)).solve()
    assert err.value.pieces == [free]


def test_springs_support_a_piece(two_boxes):
    emb, _, free = two_boxes
    prob = _problem(emb)
    prob.add_spring([[1.0, 0.5, 0.5]], [[2.0, 0.5, 0.5]], 50.0)     # pins translations only
    with pytest.raises(cutfem.SingularSystemError) as err:
        prob.solve()
    assert err.value.pieces == [free]
    prob = _problem(emb)
    a = [[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 0.5, 1.0]]
    b = [[2.0, 0.0, 0.0], [2.0, 1.0, 0.0], [2.0, 0.5, 1.0]]
    prob.add_spring(a, b, 50.0)
    res = prob.solve()
    assert res.converged and res.dropped_pieces == []
    # the hanging box is carried by the springs: total spring force = its weight (1.0)
    labels = piece_labels(emb)
    nodes_free = np.unique(emb.mesh.t[:, labels == free])
    assert res.displacement[nodes_free, 1].mean() < -1.0 / 150.0 * 0.9


def test_mechanism_is_detected():
    """Support on a single line leaves a rotation about it (REFERENCES 2.1 c)."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((2.0, 1.0, 1.0), (4, 2, 2)))
    prob = Problem(emb, LinearElastic.from_E_nu(1.0, 0.3))
    prob.add_dirichlet({"box": {"min": [0, 0, 0], "max": [0, 0, 1]}})   # the edge x=y=0
    prob.add_gravity((0, -1, 0))
    with pytest.raises(cutfem.SingularSystemError) as err:
        prob.solve()
    assert err.value.pieces == [0]
    assert "1 free rigid mode" in str(err.value)


def test_empty_selector_is_an_error():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 1.0, 1.0), (1, 1, 1)))
    prob = Problem(emb, LinearElastic.from_E_nu(1.0, 0.3))
    with pytest.raises(cutfem.RegionError):
        prob.add_dirichlet({"plane": {"point": [0.5, 0.5, 0.5], "normal": [1, 0, 0],
                                      "tol": 1e-3}})
    with pytest.raises(cutfem.RegionError):
        prob.add_traction({"box": {"min": [5, 5, 5], "max": [6, 6, 6]}}, (1, 0, 0))
    with pytest.raises(cutfem.RegionError):
        prob.add_dirichlet("w-")
