"""Hyperelastic materials: energy density, first Piola-Kirchhoff stress and its tangent.

Every function is vectorized over arrays of deformation gradients of shape ``(..., 3, 3)``.
The tangent ``A = dP/dF`` has shape ``(..., 3, 3, 3, 3)`` with ``A[..., i, J, k, L] =
dP_iJ / dF_kL``. The energies are stated in ``docs/materials.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CutfemError, SolverError

_I3 = np.eye(3)


def lame_from_E_nu(E: float, nu: float) -> tuple[float, float]:
    """Lame parameters ``(lam, mu)`` of Young's modulus ``E`` and Poisson's ratio ``nu``."""
    if not (E > 0 and -1.0 < nu < 0.5):
        raise CutfemError(f"need E > 0 and -1 < nu < 0.5, got E={E}, nu={nu}")
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


@dataclass(frozen=True)
class Material:
    """Base class of the isotropic materials: Lame parameters and a mass density.

    Parameters
    ----------
    lam, mu
        Lame parameters (``mu > 0``, ``3 lam + 2 mu > 0``).
    density
        Mass density (rest configuration), used by gravity and dynamics.
    """

    lam: float
    mu: float
    density: float = 1.0

    #: True when the stress is linear in F (one linear solve suffices).
    linear = False
    #: True when the energy is finite only for det F > 0.
    needs_positive_J = False
    name = "material"

    def __post_init__(self):
        if not (self.mu > 0 and 3 * self.lam + 2 * self.mu > 0):
            raise CutfemError(f"{self.name}: need mu > 0 and 3 lam + 2 mu > 0, got "
                              f"lam={self.lam}, mu={self.mu}")
        if not self.density >= 0:
            raise CutfemError(f"{self.name}: density must be >= 0, got {self.density}")

    @classmethod
    def from_E_nu(cls, E: float, nu: float, density: float = 1.0) -> Material:
        """Build from Young's modulus and Poisson's ratio."""
        lam, mu = lame_from_E_nu(E, nu)
        return cls(lam=lam, mu=mu, density=density)

    @property
    def E(self) -> float:
        """Young's modulus."""
        return self.mu * (3 * self.lam + 2 * self.mu) / (self.lam + self.mu)

    @property
    def nu(self) -> float:
        """Poisson's ratio."""
        return self.lam / (2 * (self.lam + self.mu))

    def energy(self, F: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """Strain energy density per unit rest volume, shape ``F.shape[:-2]``."""
        raise NotImplementedError

    def stress(self, F: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """First Piola-Kirchhoff stress ``P = dpsi/dF``, shape ``F.shape``."""
        raise NotImplementedError

    def tangent(self, F: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """``dP/dF``, shape ``F.shape + (3, 3)``."""
        raise NotImplementedError

    def cauchy(self, F: np.ndarray) -> np.ndarray:
        """Cauchy stress ``sigma = P F^T / J`` (linear: the small-strain stress)."""
        F = np.asarray(F, dtype=float)
        P = self.stress(F)
        if self.linear:
            return P
        J = np.linalg.det(F)
        return P @ np.swapaxes(F, -1, -2) / J[..., None, None]


@dataclass(frozen=True)
class LinearElastic(Material):
    """Small-strain linear elasticity, psi = mu eps:eps + lam/2 (tr eps)^2, eps = sym(F) - I."""

    linear = True
    name = "linear"

    def energy(self, F):
        eps = _sym(np.asarray(F, dtype=float)) - _I3
        tr = np.trace(eps, axis1=-2, axis2=-1)
        return self.mu * np.sum(eps * eps, axis=(-2, -1)) + 0.5 * self.lam * tr**2

    def stress(self, F):
        eps = _sym(np.asarray(F, dtype=float)) - _I3
        tr = np.trace(eps, axis1=-2, axis2=-1)
        return 2 * self.mu * eps + self.lam * tr[..., None, None] * _I3

    def tangent(self, F):
        F = np.asarray(F, dtype=float)
        d = _I3
        C = (self.lam * np.einsum("ij,kl->ijkl", d, d)
             + self.mu * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d)))
        return np.broadcast_to(C, F.shape[:-2] + (3, 3, 3, 3)).copy()


@dataclass(frozen=True)
class StVenantKirchhoff(Material):
    """St. Venant-Kirchhoff, psi = mu E:E + lam/2 (tr E)^2 with E = (F^T F - I)/2."""

    name = "stvk"

    def _green(self, F):
        return 0.5 * (np.swapaxes(F, -1, -2) @ F - _I3)

    def energy(self, F):
        F = np.asarray(F, dtype=float)
        E = self._green(F)
        tr = np.trace(E, axis1=-2, axis2=-1)
        return self.mu * np.sum(E * E, axis=(-2, -1)) + 0.5 * self.lam * tr**2

    def _pk2(self, F):
        E = self._green(F)
        tr = np.trace(E, axis1=-2, axis2=-1)
        return 2 * self.mu * E + self.lam * tr[..., None, None] * _I3

    def stress(self, F):
        F = np.asarray(F, dtype=float)
        return F @ self._pk2(F)

    def tangent(self, F):
        F = np.asarray(F, dtype=float)
        S = self._pk2(F)
        B = F @ np.swapaxes(F, -1, -2)
        A = np.einsum("ik,...lj->...ijkl", _I3, S)              # delta_ik S_LJ
        A += self.lam * np.einsum("...ij,...kl->...ijkl", F, F)
        A += self.mu * np.einsum("...il,...kj->...ijkl", F, F)
        A += self.mu * np.einsum("...ik,jl->...ijkl", B, _I3)
        return A


@dataclass(frozen=True)
class NeoHookean(Material):
    """Compressible Neo-Hookean, psi = mu/2 (I1 - 3) - mu ln J + lam/2 (ln J)^2.

    Energy and stress are infinite / undefined for ``J <= 0``; :meth:`energy` returns ``inf``
    there so that a line search can reject such states.
    """

    needs_positive_J = True
    name = "neo-hookean"

    def energy(self, F):
        F = np.asarray(F, dtype=float)
        J = np.linalg.det(F)
        I1 = np.sum(F * F, axis=(-2, -1))
        with np.errstate(divide="ignore", invalid="ignore"):
            lnJ = np.log(np.where(J > 0, J, 1.0))
            psi = 0.5 * self.mu * (I1 - 3) - self.mu * lnJ + 0.5 * self.lam * lnJ**2
        return np.where(J > 0, psi, np.inf)

    def _inv(self, F):
        J = np.linalg.det(F)
        if np.any(~(J > 0)):
            raise SolverError(f"neo-hookean: det F <= 0 at {int(np.sum(~(J > 0)))} points "
                              f"(min {np.nanmin(J):.3g})")
        return J, np.linalg.inv(F)

    def stress(self, F):
        F = np.asarray(F, dtype=float)
        J, Fi = self._inv(F)
        FiT = np.swapaxes(Fi, -1, -2)
        return self.mu * (F - FiT) + self.lam * np.log(J)[..., None, None] * FiT

    def tangent(self, F):
        F = np.asarray(F, dtype=float)
        J, Fi = self._inv(F)
        c = (self.mu - self.lam * np.log(J))[..., None, None, None, None]
        A = self.mu * np.einsum("ik,jl->ijkl", _I3, _I3) + np.zeros(F.shape[:-2] + (1,) * 4)
        A = A + c * np.einsum("...li,...jk->...ijkl", Fi, Fi)
        A += self.lam * np.einsum("...ji,...lk->...ijkl", Fi, Fi)
        return A


MATERIALS = {"linear": LinearElastic, "stvk": StVenantKirchhoff, "svk": StVenantKirchhoff,
             "st-venant-kirchhoff": StVenantKirchhoff, "neo-hookean": NeoHookean,
             "neohookean": NeoHookean}


def make_material(model: str, *, E: float | None = None, nu: float | None = None,
                  lam: float | None = None, mu: float | None = None,
                  density: float = 1.0) -> Material:
    """Material by name (``"linear"``, ``"stvk"``, ``"neo-hookean"``) from E/nu or lam/mu."""
    try:
        cls = MATERIALS[model.lower()]
    except KeyError:
        raise CutfemError(f"unknown material model {model!r}; choose one of "
                          f"{sorted(set(MATERIALS))}") from None
    if E is not None and nu is not None and lam is None and mu is None:
        return cls.from_E_nu(E, nu, density=density)
    if lam is not None and mu is not None and E is None and nu is None:
        return cls(lam=lam, mu=mu, density=density)
    raise CutfemError("give either E and nu, or lam and mu")


def _sym(A):
    return 0.5 * (A + np.swapaxes(A, -1, -2))
