"""Beam B (nu = 0) clamped at both ends and cut through at mid-span (REFERENCES 2.1 a, b).

Under self-weight q = 1 N/mm the two halves deflect as cantilevers of length L/2: the mean tip
deflection over each cut face is q (L/2)^4 / (8 EI) + q (L/2)^2 / (2 k G A) = 0.02764 mm
(k = 5/6), against 0.009786 mm at mid-span for the intact beam. With only one end clamped the
free half is reported as an unsupported piece.
"""

import numpy as np
import pytest

import cutfem
from cutfem.fem import LinearElastic, Problem

L, H, B, E = 200.0, 20.0, 10.0, 70000.0
I = B * H**3 / 12
Q = 1.0                                     # N/mm line load = density * g * A
REF = Q * (L / 2) ** 4 / (8 * E * I) + Q * (L / 2) ** 2 / (2 * (5 / 6) * (E / 2) * B * H)


def _square_at(x, pad=5.0):
    pts = np.array([[x, -pad, -pad], [x, H + pad, -pad], [x, H + pad, B + pad],
                    [x, -pad, B + pad]])
    return pts, np.array([[0, 1, 2], [0, 2, 3]])


@pytest.fixture(scope="module")
def cut_beam():
    # 21 cells along x: the cut at x = L/2 passes through the middle of a cell layer
    mesh = cutfem.box_mesh((L, H, B), (21, 2, 1))
    return cutfem.EmbeddedMesh(mesh).cut(_square_at(L / 2))


def _problem(emb, integration="fragment", both_ends=True):
    prob = Problem(emb, LinearElastic.from_E_nu(E, 0.0, density=Q / (B * H)), order=2,
                   integration=integration)
    prob.add_dirichlet("x-")
    if both_ends:
        prob.add_dirichlet("x+")
    prob.add_gravity((0.0, -1.0, 0.0))
    return prob


def test_reference_value():
    assert REF == pytest.approx(0.02764, abs=1e-5)


def test_two_cantilevers(cut_beam):
    assert cut_beam.n_pieces == 2
    prob = _problem(cut_beam)
    res = prob.solve()
    plane = {"plane": {"point": [L / 2, 0, 0], "normal": [1, 0, 0], "tol": 1e-9}}
    left = -prob.surface_average(res.u, plane, 1, normal=(1, 0, 0))
    right = -prob.surface_average(res.u, plane, 1, normal=(-1, 0, 0))
    print("cut-beam tip deflections", left, right, "reference", REF)
    assert left == pytest.approx(REF, rel=0.02)
    assert right == pytest.approx(REF, rel=0.02)
    assert left == pytest.approx(right, rel=1e-6)         # symmetric
    # total gravity load is the beam's weight (material only)
    f = prob.terms[0].f.reshape(-1, 3).sum(axis=0)
    assert f[1] == pytest.approx(-Q * L, rel=1e-12)


def test_element_integration_is_stiffer(cut_beam):
    frag = _problem(cut_beam).solve()
    elem = _problem(cut_beam, integration="element").solve()
    plane = {"plane": {"point": [L / 2, 0, 0], "normal": [1, 0, 0], "tol": 1e-9}}
    prob = _problem(cut_beam)
    d_frag = -prob.surface_average(frag.u, plane, 1, normal=(1, 0, 0))
    d_elem = -prob.surface_average(elem.u, plane, 1, normal=(1, 0, 0))
    print("fragment", d_frag, "element", d_elem)
    assert d_elem < d_frag


def test_cantilever_cut_free_piece(cut_beam):
    prob = _problem(cut_beam, both_ends=False)
    with pytest.raises(cutfem.SingularSystemError) as err:
        prob.solve()
    free = int(np.asarray(cut_beam.pieces)[np.argmax(
        cut_beam.mesh.p[0, cut_beam.mesh.t].mean(axis=0))])
    assert err.value.pieces == [free]
    res = prob.solve(free_pieces="drop")
    assert res.dropped_pieces == [free]
