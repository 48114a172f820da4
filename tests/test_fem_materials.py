"""Materials: stress and tangent against finite differences, objectivity, closed forms."""

import numpy as np
import pytest

from cutfem.fem import LinearElastic, NeoHookean, StVenantKirchhoff, make_material

MATS = [LinearElastic, StVenantKirchhoff, NeoHookean]


def _random_F(n, scale, seed=0):
    rng = np.random.default_rng(seed)
    return np.eye(3) + scale * rng.standard_normal((n, 3, 3))


@pytest.mark.parametrize("cls", MATS)
def test_stress_is_energy_derivative(cls):
    mat = cls.from_E_nu(2.0, 0.3)
    F = _random_F(5, 0.2)
    P = mat.stress(F)
    h = 1e-6
    for i in range(3):
        for j in range(3):
            dF = np.zeros((3, 3))
            dF[i, j] = h
            fd = (mat.energy(F + dF) - mat.energy(F - dF)) / (2 * h)
            np.testing.assert_allclose(fd, P[:, i, j], rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("cls", MATS)
def test_tangent_is_stress_derivative(cls):
    mat = cls.from_E_nu(2.0, 0.3)
    F = _random_F(5, 0.2, seed=1)
    A = mat.tangent(F)
    h = 1e-6
    for k in range(3):
        for L in range(3):
            dF = np.zeros((3, 3))
            dF[k, L] = h
            fd = (mat.stress(F + dF) - mat.stress(F - dF)) / (2 * h)
            np.testing.assert_allclose(fd, A[:, :, :, k, L], rtol=1e-6, atol=1e-8)
    # major symmetry (hyperelastic)
    np.testing.assert_allclose(A, np.transpose(A, (0, 3, 4, 1, 2)), atol=1e-12)


@pytest.mark.parametrize("cls", [StVenantKirchhoff, NeoHookean])
def test_objectivity(cls):
    mat = cls.from_E_nu(1.0, 0.3)
    F0 = _random_F(3, 0.2, seed=2)
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    np.testing.assert_allclose(mat.energy(R @ F0), mat.energy(F0), rtol=1e-12)
    np.testing.assert_allclose(mat.stress(R @ F0), R @ mat.stress(F0), atol=1e-12)
    np.testing.assert_allclose(mat.stress(np.broadcast_to(R, (1, 3, 3))), 0.0, atol=1e-12)


def test_linear_is_not_objective_negative_control():
    mat = LinearElastic.from_E_nu(1.0, 0.3)
    R = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    assert np.abs(mat.stress(R)).max() > 0.1


def test_closed_forms_references_3_1():
    """REFERENCES.md 3.1 tabulated values, E = 1, nu = 0.3."""
    nh = NeoHookean.from_E_nu(1.0, 0.3)
    svk = StVenantKirchhoff.from_E_nu(1.0, 0.3)
    assert nh.mu == pytest.approx(0.384615, abs=1e-6)
    assert nh.lam == pytest.approx(0.576923, abs=1e-6)
    # uniaxial strain
    F = np.diag([1.5, 1.0, 1.0])
    P = nh.stress(F)
    assert P[0, 0] == pytest.approx(0.476461, abs=1e-6)
    assert P[1, 1] == pytest.approx(0.233922, abs=1e-6)
    P = svk.stress(F)
    assert P[0, 0] == pytest.approx(1.262019, abs=1e-6)
    assert P[1, 1] == pytest.approx(0.360577, abs=1e-6)
    # simple shear
    F = np.eye(3)
    F[0, 1] = 0.5
    P = nh.stress(F)
    assert P[0, 1] == pytest.approx(0.192308, abs=1e-6)
    assert abs(P[0, 0]) < 1e-12 and abs(P[1, 1]) < 1e-12
    sig = nh.cauchy(F)
    assert sig[0, 0] == pytest.approx(0.096154, abs=1e-6)
    P = svk.stress(F)
    assert P[0, 0] == pytest.approx(0.168269, abs=1e-6)
    assert P[0, 1] == pytest.approx(0.276442, abs=1e-6)
    assert P[2, 2] == pytest.approx(0.072115, abs=1e-6)
    # hydrostatic
    assert nh.stress(1.1 * np.eye(3))[0, 0] == pytest.approx(0.223390, abs=1e-6)
    assert nh.stress(0.9 * np.eye(3))[0, 0] == pytest.approx(-0.283813, abs=1e-6)


def test_neo_hookean_inverted_energy_is_inf():
    nh = NeoHookean.from_E_nu(1.0, 0.3)
    assert np.isinf(nh.energy(np.diag([1.0, 1.0, -1.0])))


def test_make_material_and_parameters():
    m = make_material("neo-hookean", E=70000.0, nu=0.3, density=2.7e-9)
    assert isinstance(m, NeoHookean)
    assert m.E == pytest.approx(70000.0) and m.nu == pytest.approx(0.3)
    m = make_material("svk", lam=1.0, mu=2.0)
    assert isinstance(m, StVenantKirchhoff)
    from cutfem import CutfemError
    with pytest.raises(CutfemError):
        make_material("rubber", E=1.0, nu=0.3)
    with pytest.raises(CutfemError):
        make_material("linear", E=1.0, nu=0.5)
