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

    def tangent_matrices(self, F: np.ndarray, dN: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Weighted tangent contracted with shape-function gradients, per point.

        ``K[q, a, i, b, k] = w[q] sum_{J,L} dN[q, a, J] A[q, i, J, k, L] dN[q, b, L]`` with
        ``A = dP/dF`` at ``F[q]``: the contribution of point ``q`` to the element matrix.

        Parameters
        ----------
        F : ndarray (nq, 3, 3)
        dN : ndarray (nq, nloc, 3)
            Gradients of the scalar shape functions at the points.
        w : ndarray (nq,)
            Quadrature weights.

        Returns
        -------
        ndarray (nq, nloc, 3, nloc, 3)
        """
        A = self.tangent(F)                                               # (nq,3,3,3,3)
        T = np.einsum("qaj,qijkl->qaikl", dN, A, optimize=True)
        return np.einsum("qaikl,qbl->qaibk", T, w[:, None, None] * dN, optimize=True)

    def tangent_matrices_last(self, F: np.ndarray, dN: np.ndarray,
                              w: np.ndarray) -> np.ndarray:
        """:meth:`tangent_matrices` with the point axis last: ``(nloc, 3, nloc, 3, nq)``.

        The layout of the fast kernels (the point axis is the long, contiguous one, so every
        numpy operation runs over it); this generic version only moves the axis.
        """
        return np.moveaxis(self.tangent_matrices(F, dN, w), 0, -1)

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
        J = det3(F)
        I1 = np.sum(F * F, axis=(-2, -1))
        with np.errstate(divide="ignore", invalid="ignore"):
            lnJ = np.log(np.where(J > 0, J, 1.0))
            psi = 0.5 * self.mu * (I1 - 3) - self.mu * lnJ + 0.5 * self.lam * lnJ**2
        return np.where(J > 0, psi, np.inf)

    def _inv(self, F):
        J, Fi = det_inv3(F)
        if np.any(~(J > 0)):
            raise SolverError(f"neo-hookean: det F <= 0 at {int(np.sum(~(J > 0)))} points "
                              f"(min {np.nanmin(J):.3g})")
        return J, Fi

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

    def tangent_matrices(self, F, dN, w):
        """Closed form of :meth:`Material.tangent_matrices` (no 3x3x3x3 tangent).

        With ``g_a = F^-T dN_a`` and ``c = mu - lam ln J``:
        ``K[a, i, b, k] = w (mu (dN_a . dN_b) delta_ik + c g_a[k] g_b[i] + lam g_a[i] g_b[k])``.
        """
        F = np.asarray(F, dtype=float)
        J, Fi = self._inv(F)
        g = np.einsum("qaj,qjm->qam", dN, Fi)                          # (nq, nloc, 3)
        wc = (w * (self.mu - self.lam * np.log(J)))[:, None, None, None, None]
        wl = (w * self.lam)[:, None, None, None, None]
        K = np.multiply(g[:, :, :, None, None], g[:, None, None, :, :])   # g_a[i] g_b[k]
        Kc = wc * K.transpose(0, 1, 4, 3, 2)                             # c g_a[k] g_b[i]
        K *= wl
        K += Kc
        G = self.mu * np.einsum("qaj,qbj->qab", w[:, None, None] * dN, dN)
        for i in range(3):
            K[:, :, i, :, i] += G
        return K

    def tangent_matrices_last(self, F, dN, w):
        """The closed form of :meth:`tangent_matrices` with the point axis last.

        Every array is laid out point-last, so each numpy operation runs over the contiguous
        point axis instead of inner loops of length 3 or 4: about 2.3 times faster than
        :meth:`tangent_matrices` on chunks of 1000-2000 points.
        """
        Ft = np.moveaxis(np.asarray(F, dtype=float), 0, -1).copy()       # (3, 3, nq)
        J, Fi = self._inv(np.moveaxis(Ft, -1, 0))                         # views of (3, 3, nq)
        Fi = np.moveaxis(Fi, 0, -1)
        dNt = np.moveaxis(np.asarray(dN, dtype=float), 0, -1).copy()     # (nloc, 3, nq)
        g = (dNt[:, 0, None] * Fi[None, 0] + dNt[:, 1, None] * Fi[None, 1]
             + dNt[:, 2, None] * Fi[None, 2])                             # g[a, m] = dN_a F^-1
        K = (g * (w * self.lam))[:, :, None, None] * g[None, None]      # lam g_a[i] g_b[k]
        K += ((g * (w * (self.mu - self.lam * np.log(J))))[:, None, None, :]
              * g.transpose(1, 0, 2)[None, :, :, None])                 # c g_a[k] g_b[i]
        wdN = dNt * (self.mu * w)
        G = (wdN[:, None, 0] * dNt[None, :, 0] + wdN[:, None, 1] * dNt[None, :, 1]
             + wdN[:, None, 2] * dNt[None, :, 2])                         # mu dN_a . dN_b
        for i in range(3):
            K[:, i, :, i] += G
        return K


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


def det3(F: np.ndarray) -> np.ndarray:
    """Determinants of 3x3 matrices ``F (..., 3, 3)`` by the rule of Sarrus (vectorized)."""
    F = np.asarray(F, dtype=float)
    return (F[..., 0, 0] * (F[..., 1, 1] * F[..., 2, 2] - F[..., 1, 2] * F[..., 2, 1])
            - F[..., 0, 1] * (F[..., 1, 0] * F[..., 2, 2] - F[..., 1, 2] * F[..., 2, 0])
            + F[..., 0, 2] * (F[..., 1, 0] * F[..., 2, 1] - F[..., 1, 1] * F[..., 2, 0]))


def det_inv3(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Determinants and inverses of 3x3 matrices ``F (..., 3, 3)`` from the cofactors.

    Much faster than ``np.linalg.det``/``inv`` on many small matrices. Where the determinant
    is zero the inverse is ``inf``/``nan`` (no error is raised).
    """
    F = np.asarray(F, dtype=float)
    C = np.empty_like(F)                                   # C[..., j, i] = cofactor (i, j)
    C[..., 0, 0] = F[..., 1, 1] * F[..., 2, 2] - F[..., 1, 2] * F[..., 2, 1]
    C[..., 0, 1] = F[..., 0, 2] * F[..., 2, 1] - F[..., 0, 1] * F[..., 2, 2]
    C[..., 0, 2] = F[..., 0, 1] * F[..., 1, 2] - F[..., 0, 2] * F[..., 1, 1]
    C[..., 1, 0] = F[..., 1, 2] * F[..., 2, 0] - F[..., 1, 0] * F[..., 2, 2]
    C[..., 1, 1] = F[..., 0, 0] * F[..., 2, 2] - F[..., 0, 2] * F[..., 2, 0]
    C[..., 1, 2] = F[..., 0, 2] * F[..., 1, 0] - F[..., 0, 0] * F[..., 1, 2]
    C[..., 2, 0] = F[..., 1, 0] * F[..., 2, 1] - F[..., 1, 1] * F[..., 2, 0]
    C[..., 2, 1] = F[..., 0, 1] * F[..., 2, 0] - F[..., 0, 0] * F[..., 2, 1]
    C[..., 2, 2] = F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]
    J = F[..., 0, 0] * C[..., 0, 0] + F[..., 0, 1] * C[..., 1, 0] + F[..., 0, 2] * C[..., 2, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        Fi = C / J[..., None, None]
    return J, Fi


def _sym(A):
    return 0.5 * (A + np.swapaxes(A, -1, -2))
