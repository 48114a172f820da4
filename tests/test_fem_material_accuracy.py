"""Materials stay accurate from strain 1e-12 to 1: against 50-digit mpmath evaluations.

The reference evaluates the classical formulas (``I1 - 3``, ``ln det F``, ``F^-T``) in mpmath
from the same float displacement gradient, so it sees exactly the input the material saw.
A Neo-Hookean written with the classical, cancelling formulas must fail the same check: that
shows the check can see a cancelling formula put back.
"""

import mpmath as mp
import numpy as np
import pytest

from cutfem.fem.materials import Deformation, NeoHookean, log1pmx
from cutfem.validation.material_accuracy import (
    MATERIALS,
    STRAINS,
    random_gradients,
    relative_errors,
)

TOLERANCE = 1e-13


@pytest.mark.parametrize("cls", MATERIALS, ids=lambda c: c.name)
@pytest.mark.parametrize("strain", STRAINS)
def test_energy_stress_tangent_accurate_at_every_strain(cls, strain):
    mat = cls.from_E_nu(70000.0, 0.3)
    errors = relative_errors(mat, random_gradients(strain, n=4, seed=3))
    assert max(errors) <= TOLERANCE, (cls.name, strain, errors)


class _ClassicalNeoHookean(NeoHookean):
    """The textbook formulas on F = I + H: what the accuracy check must reject."""

    def energy(self, F):
        F = Deformation(F.H).F if isinstance(F, Deformation) else np.asarray(F)
        J = np.linalg.det(F)
        I1 = np.sum(F * F, axis=(-2, -1))
        return 0.5 * self.mu * (I1 - 3) - self.mu * np.log(J) + 0.5 * self.lam * np.log(J)**2

    def stress(self, F):
        F = Deformation(F.H).F if isinstance(F, Deformation) else np.asarray(F)
        FiT = np.swapaxes(np.linalg.inv(F), -1, -2)
        return self.mu * (F - FiT) + self.lam * np.log(np.linalg.det(F))[..., None, None] * FiT


@pytest.mark.parametrize("strain", [1e-9, 1e-6])
def test_the_check_rejects_the_classical_cancelling_formulas(strain):
    mat = _ClassicalNeoHookean.from_E_nu(70000.0, 0.3)
    e_energy, e_stress, _ = relative_errors(mat, random_gradients(strain, n=4, seed=3))
    assert e_energy > 1e3 * TOLERANCE and e_stress > 10 * TOLERANCE


def test_log1pmx_against_mpmath_across_the_series_switch():
    x = np.concatenate([-np.logspace(-16, np.log10(0.9), 40), np.logspace(-16, 2, 60),
                        [0.0999999, 0.1, 0.1000001, -0.0999999, -0.1]])
    got = log1pmx(x)
    with mp.workdps(50):
        ref = np.array([float(mp.mpf(v) - mp.log1p(mp.mpf(v))) for v in x])
    rel = np.abs(got - ref) / np.maximum(np.abs(ref), 1e-300)
    assert rel.max() <= 1e-14


def test_deformation_quantities_against_their_definitions():
    H = random_gradients(0.3, n=6, seed=5)
    d = Deformation(H)
    F = np.eye(3) + H
    np.testing.assert_allclose(d.J, np.linalg.det(F), rtol=1e-14)
    np.testing.assert_allclose(d.inverse, np.linalg.inv(F), atol=1e-14)
    np.testing.assert_allclose(d.green_strain, 0.5 * (np.swapaxes(F, 1, 2) @ F - np.eye(3)),
                               atol=1e-15)
    np.testing.assert_allclose(d.log_J, np.log(np.linalg.det(F)), atol=1e-15)
    # J - 1 at a tiny strain: the expansion keeps the digits that det(F) - 1 loses
    tiny = Deformation(1e-13 * np.eye(3)[None])
    assert tiny.J_minus_1[0] == pytest.approx(3e-13, rel=1e-12)


def test_energy_is_infinite_and_stress_raises_where_J_is_not_positive():
    from cutfem.errors import SolverError

    mat = NeoHookean.from_E_nu(1.0, 0.3)
    H = np.array([np.diag([-1.5, 0.0, 0.0])])             # det F = -0.5
    assert np.isinf(mat.energy(Deformation(H))).all()
    with pytest.raises(SolverError, match="det F <= 0"):
        mat.stress(Deformation(H))
