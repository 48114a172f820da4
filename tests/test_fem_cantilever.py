"""Uncut cantilever (Beam B, nu = 0) under a uniform end shear traction (REFERENCES 1.1, 3.2).

The measured quantity is the work-conjugate mean tip deflection over the loaded end face. With
nu = 0 the Timoshenko value (k = 5/6) is accurate to ~1e-5; the 3D P2 reference 0.574863 mm is
used. Convergence orders are measured on three uniformly refined meshes.
"""

import numpy as np
import pytest

import cutfem
from cutfem.fem import LinearElastic, NeoHookean, Problem, StVenantKirchhoff

L, H, B, E, P = 200.0, 20.0, 10.0, 70000.0, 100.0
I = B * H**3 / 12
REF = 0.574863                       # FE-converged (Timoshenko k = 5/6: 0.574857)


def timoshenko(P):
    G = E / 2
    return P * L**3 / (3 * E * I) + P * L / (5 / 6 * G * B * H)


def cantilever(cells, order, mat=None, P=P, steps=1, solver="auto"):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((L, H, B), cells))
    prob = Problem(emb, mat or LinearElastic.from_E_nu(E, 0.0), order=order)
    prob.add_dirichlet("x-")
    prob.add_traction("x+", (0.0, -P / (B * H), 0.0))
    res = prob.solve(load_steps=steps, solver=solver)
    return prob, res, -prob.surface_average(res.u, "x+", 1)


def test_reference_is_timoshenko():
    assert timoshenko(P) == pytest.approx(REF, rel=2e-5)


@pytest.mark.parametrize("order,meshes,min_rate", [
    (1, [(20, 2, 1), (40, 4, 2), (80, 8, 4)], 1.5),
    (2, [(10, 1, 1), (20, 2, 2), (40, 4, 4)], 2.8),
])
def test_convergence_to_timoshenko(order, meshes, min_rate):
    errs = []
    for cells in meshes:
        _, res, d = cantilever(cells, order)
        assert res.iterations == 1                     # linear: one linear solve
        errs.append(abs(d - REF) / REF)
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print(f"P{order} errors {errs} rates {rates}")
    assert errs[-1] < (0.06 if order == 1 else 2e-4)
    assert rates[-1] > min_rate
    assert d < REF                                     # stiff from below (conforming FE)


@pytest.fixture(scope="module")
def small_load():
    out = {}
    for cls in (LinearElastic, StVenantKirchhoff, NeoHookean):
        out[cls.__name__] = cantilever((20, 2, 2), 2, cls.from_E_nu(E, 0.0))
    return out


def test_materials_agree_at_small_load(small_load):
    d = {k: v[2] for k, v in small_load.items()}
    lin = d["LinearElastic"]
    assert lin == pytest.approx(REF, rel=1e-3)
    for k in ("StVenantKirchhoff", "NeoHookean"):
        assert d[k] == pytest.approx(lin, rel=2e-3), d
        assert small_load[k][1].iterations <= 6


def test_large_load_elastica():
    """alpha = P L^2 / EI = 1: elastica v/L = 0.30172, (L - x)/L = 0.05643; linear: 1/3."""
    Pbig = E * I / L**2
    lin = cantilever((20, 2, 2), 2, P=Pbig)[2] / L
    out = {}
    for cls in (StVenantKirchhoff, NeoHookean):
        prob, res, d = cantilever((20, 2, 2), 2, cls.from_E_nu(E, 0.0), P=Pbig, steps=5)
        ux = prob.surface_average(res.u, "x+", 0)
        out[cls.__name__] = (d / L, -ux / L, res.iterations)
        assert res.converged
        assert d / L < 0.95 * lin                        # reduced deflection
        assert d / L == pytest.approx(0.30172, rel=0.05)
        assert -ux / L == pytest.approx(0.05643, rel=0.12)   # foreshortening of the tip
    print("linear", lin, out)
    assert abs(out["NeoHookean"][0] - out["StVenantKirchhoff"][0]) > 3e-5
