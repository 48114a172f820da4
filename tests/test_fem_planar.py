"""2D material models against the 3D materials, finite differences and closed forms."""

import numpy as np
import pytest

from cutfem.errors import CutfemError, SolverError
from cutfem.fem.materials import LinearElastic, NeoHookean, StVenantKirchhoff
from cutfem.fem.planar import planar

E, NU = 210e9, 0.3                       # steel, SI
CLASSES = [LinearElastic, StVenantKirchhoff, NeoHookean]


def random_F(rng, n, d=2, scale=0.2):
    F = np.zeros((n, d, 2))
    F[:, :2, :2] = np.eye(2)
    return F + scale * rng.standard_normal((n, d, 2))


def rotation3(rng):
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    return q * np.sign(np.diag(r))


def embed3(F2, c33=1.0):
    F3 = np.zeros(F2.shape[:-2] + (3, 3))
    F3[..., :2, :2] = F2
    F3[..., 2, 2] = np.sqrt(c33)
    return F3


@pytest.mark.parametrize("cls", [StVenantKirchhoff, NeoHookean, LinearElastic])
def test_plane_strain_is_the_3d_material_without_out_of_plane_strain(cls):
    rng = np.random.default_rng(0)
    F = random_F(rng, 20, scale=0.1)
    m3 = cls.from_E_nu(E, NU)
    m2 = planar(m3, "plane-strain")
    assert np.allclose(m2.energy(F), m3.energy(embed3(F)), rtol=1e-12, atol=1e-3)
    assert np.allclose(m2.stress(F), m3.stress(embed3(F))[:, :2, :2], rtol=1e-10, atol=1e-2)
    A3 = m3.tangent(embed3(F))[:, :2, :2, :2, :2]
    assert np.allclose(m2.tangent(F), A3, rtol=1e-10, atol=1e-2)


@pytest.mark.parametrize("cls", [StVenantKirchhoff, NeoHookean])
def test_plane_stress_has_no_out_of_plane_stress(cls):
    rng = np.random.default_rng(1)
    F = random_F(rng, 20, scale=0.1)
    m3 = cls.from_E_nu(E, NU)
    m2 = planar(m3, "plane-stress")
    C = np.swapaxes(F, -1, -2) @ F
    # the out-of-plane stretch that makes S33 vanish, from the 3D material by bisection
    c33 = np.empty(len(F))
    for q in range(len(F)):
        lo, hi = 0.5, 2.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            s33 = m3.stress(embed3(F[q], mid))[2, 2]
            lo, hi = (mid, hi) if s33 < 0 else (lo, mid)
        c33[q] = 0.5 * (lo + hi)
    F3 = np.stack([embed3(F[q], c33[q]) for q in range(len(F))])
    assert np.allclose(m2.energy(F), m3.energy(F3), rtol=1e-9)
    assert np.allclose(m2.stress(F), m3.stress(F3)[:, :2, :2], rtol=1e-7, atol=1e-3 * E * 1e-6)
    assert np.all(C[:, 0, 0] > 0)


def test_linear_plane_stress_uniaxial_and_plane_strain_closed_forms():
    m3 = LinearElastic.from_E_nu(E, NU)
    eps = 1e-4
    F = np.array([[1 + eps, 0.0], [0.0, 1 - NU * eps]])          # free lateral contraction
    s = planar(m3, "plane-stress").stress(F)
    assert s[0, 0] == pytest.approx(E * eps, rel=1e-12)
    assert abs(s[1, 1]) < 1e-9 * E * eps
    F = np.array([[1 + eps, 0.0], [0.0, 1.0]])                     # plane strain, blocked
    s = planar(m3, "plane-strain").stress(F)
    assert s[0, 0] == pytest.approx(E * (1 - NU) / ((1 + NU) * (1 - 2 * NU)) * eps, rel=1e-12)
    assert s[1, 1] == pytest.approx(E * NU / ((1 + NU) * (1 - 2 * NU)) * eps, rel=1e-12)


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("model", ["plane-strain", "plane-stress", "membrane"])
def test_stress_and_tangent_are_derivatives(cls, model):
    if model == "membrane" and cls is LinearElastic:
        pytest.skip("the linear model has no membrane")
    rng = np.random.default_rng(2)
    d = 3 if model == "membrane" else 2
    m = planar(cls.from_E_nu(70e3, 0.33), model)               # aluminium, mm-MPa
    F = random_F(rng, 5, d=d, scale=0.05)
    h = 1e-6
    P, A = m.stress(F), m.tangent(F)
    for i in range(d):
        for J in range(2):
            dF = np.zeros_like(F)
            dF[:, i, J] = h
            dpsi = (m.energy(F + dF) - m.energy(F - dF)) / (2 * h)
            assert np.allclose(dpsi, P[:, i, J], rtol=1e-6, atol=1e-6 * 70e3)
            dP = (m.stress(F + dF) - m.stress(F - dF)) / (2 * h)
            assert np.allclose(dP, A[:, :, :, i, J], rtol=1e-5, atol=1e-5 * 70e3)


@pytest.mark.parametrize("cls", [StVenantKirchhoff, NeoHookean])
def test_membrane_is_frame_invariant_and_equals_plane_stress_in_its_plane(cls):
    rng = np.random.default_rng(3)
    m = planar(cls.from_E_nu(1e6, 0.4, density=300.0), "membrane")
    ps = planar(cls.from_E_nu(1e6, 0.4, density=300.0), "plane-stress")
    F2 = random_F(rng, 10, scale=0.1)
    F = np.concatenate([F2, np.zeros((10, 1, 2))], axis=1)          # the sheet in z = 0
    assert np.allclose(m.energy(F), ps.energy(F2))
    assert np.allclose(m.stress(F)[:, :2], ps.stress(F2))
    Q = rotation3(rng)
    assert np.allclose(m.energy(Q @ F), m.energy(F))
    assert np.allclose(m.stress(Q @ F), Q @ m.stress(F))


def test_neo_hookean_refuses_inverted_elements_and_linear_membranes():
    m = planar(NeoHookean.from_E_nu(1e3, 0.3), "plane-stress")
    F = np.array([[[-1.0, 0.0], [0.0, 1.0]]])
    assert np.isinf(m.energy(F)[0])
    with pytest.raises(SolverError):
        m.stress(F)
    with pytest.raises(CutfemError):
        planar(LinearElastic.from_E_nu(1e3, 0.3), "membrane")
    with pytest.raises(CutfemError):
        planar(NeoHookean.from_E_nu(1e3, 0.3), "shell")


def test_nearly_incompressible_plane_stress_out_of_plane_stretch():
    # uniaxial stretch of an almost incompressible Neo-Hookean sheet: J -> 1, so c33 = 1 / D
    m = planar(NeoHookean.from_E_nu(1.0, 0.4999), "plane-stress")
    F = np.array([[[1.5, 0.0], [0.0, 1 / np.sqrt(1.5)]]])
    D = np.linalg.det(np.swapaxes(F, -1, -2) @ F)
    assert m.out_of_plane_stretch(F)[0] ** 2 == pytest.approx(1 / D[0], rel=1e-3)


@pytest.mark.parametrize("cls", CLASSES)
def test_out_of_plane_stretch_makes_s33_vanish(cls):
    rng = np.random.default_rng(4)
    F = random_F(rng, 6, scale=0.05)
    m3 = cls.from_E_nu(E, NU)
    lam3 = planar(m3, "plane-stress").out_of_plane_stretch(F)
    F3 = np.stack([embed3(F[q], lam3[q] ** 2) for q in range(len(F))])
    if cls is LinearElastic:                # small strain: eps33 = lam3 - 1
        F3[:, 2, 2] = lam3
    assert np.allclose(m3.stress(F3)[:, 2, 2], 0.0, atol=1e-9 * E)


@pytest.mark.parametrize("cls", [StVenantKirchhoff, NeoHookean])
@pytest.mark.parametrize("model", ["plane-strain", "plane-stress", "membrane"])
def test_small_strains_keep_their_digits(cls, model):
    # at a strain of 1e-9 the energy is the linear one to ~1e-9 relative: no cancellation of
    # the first-order terms (an F-based form would lose all digits)
    from cutfem.fem.planar import PlanarDeformation

    m = planar(cls.from_E_nu(E, NU), model)
    lin = planar(LinearElastic.from_E_nu(E, NU), "plane-stress" if model == "membrane"
                 else model)
    rng = np.random.default_rng(5)
    H2 = 1e-9 * rng.standard_normal((8, 2, 2))
    d = 3 if model == "membrane" else 2
    H = np.zeros((8, d, 2))
    H[:, :2] = H2
    psi = m.energy(PlanarDeformation(H))
    psi_lin = lin.energy(PlanarDeformation(H2))
    assert np.allclose(psi, psi_lin, rtol=1e-7)
    P = m.stress(PlanarDeformation(H))[:, :2]
    assert np.allclose(P, lin.stress(PlanarDeformation(H2)), rtol=1e-6, atol=1e-12 * E)


@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("model", ["plane-strain", "plane-stress"])
def test_cauchy_is_the_3d_stress_of_the_plate(cls, model):
    rng = np.random.default_rng(6)
    F = random_F(rng, 6, scale=0.05)
    m3 = cls.from_E_nu(E, NU)
    m2 = planar(m3, model)
    lam3 = m2.out_of_plane_stretch(F)
    F3 = np.stack([embed3(F[q], lam3[q] ** 2) for q in range(len(F))])
    if cls is LinearElastic:
        F3[:, 2, 2] = lam3
    assert np.allclose(m2.cauchy(F), m3.cauchy(F3), rtol=1e-7, atol=1e-9 * E)
