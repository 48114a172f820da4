"""Hyperelastic materials: energy density, first Piola-Kirchhoff stress and its tangent.

Every method is vectorized over points and accepts either a :class:`Deformation` (built from
the displacement gradient ``H = grad u``; what the assembly passes) or an array of deformation
gradients ``F`` of shape ``(..., 3, 3)``. The tangent ``A = dP/dF`` has shape
``(..., 3, 3, 3, 3)`` with ``A[..., i, J, k, L] = dP_iJ / dF_kL``. The energies are stated in
``docs/materials.md``.

Small strains. A steel or aluminium part under service loads has ``|H|`` of 1e-7 to 1e-4, and
``F = I + H`` keeps only about ``16 + log10 |H|`` digits of ``H``. The classical expressions
(``I1 - 3``, ``ln J`` of ``det F``, ``F - F^-T``) then cancel their leading terms and lose as
many digits again, so that energy differences and residuals near equilibrium are round-off.
Everything here is written in ``H`` with cancellation-free forms instead:

* ``J - 1 = tr H + I2(H) + det H`` (the expansion of ``det(I + H)``), ``ln J = log1p(J - 1)``;
* ``I - F^-1 = (det H I + (1 + tr H) H - H^2) / J`` (from Cayley-Hamilton), so
  ``F - F^-T = H + (I - F^-1)^T``;
* the Neo-Hookean energy regrouped so that its first-order terms cancel analytically
  (:meth:`NeoHookean.energy`), with ``x - log1p(x)`` evaluated by its series for small ``x``.

Energy, stress and tangent then keep a relative error of a few ulps at every strain
(``tests/test_fem_materials.py`` checks this against 50-digit mpmath evaluations).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import CutfemError, SolverError

_I3 = np.eye(3)


def lame_from_E_nu(E: float, nu: float) -> tuple[float, float]:
    """Lame parameters ``(lam, mu)`` of Young's modulus ``E`` and Poisson's ratio ``nu``."""
    if not (E > 0 and -1.0 < nu < 0.5):
        raise CutfemError(f"need E > 0 and -1 < nu < 0.5, got E={E}, nu={nu}")
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


# Taylor coefficients of x - log1p(x) = sum_{k >= 2} (-1)^k x^k / k, highest first (Horner).
# 19 terms reach 1e-18 relative at |x| = 0.1, where the direct form loses at most 20x.
_LOG1PMX_TERMS = 20
_LOG1PMX_COEF = np.array([(-1.0) ** k / k for k in range(_LOG1PMX_TERMS, 1, -1)])
_LOG1PMX_SERIES_BOUND = 0.1


def log1pmx(x: np.ndarray) -> np.ndarray:
    """``x - log(1 + x)`` without cancellation for small ``|x|`` (``x > -1``)."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < _LOG1PMX_SERIES_BOUND
    with np.errstate(invalid="ignore", divide="ignore"):
        out = x - np.log1p(np.where(small, 0.0, x))
    xs = np.where(small, x, 0.0)
    series = np.zeros_like(xs)
    for c in _LOG1PMX_COEF:
        series = series * xs + c
    return np.where(small, series * xs * xs, out)


class Deformation:
    """Kinematic quantities at a batch of points, from the displacement gradient ``H``.

    Every quantity is computed on first use and kept, so energy, stress and tangent at the
    same points share them. ``H`` is the accurate input: build from ``F`` (:meth:`from_F`) only
    when ``H`` is not available, knowing that ``F`` has already rounded it.

    Parameters
    ----------
    H : ndarray (..., 3, 3)
        Displacement gradient ``H = dU / dX = F - I``.
    """

    def __init__(self, H: np.ndarray):
        self.H = np.asarray(H, dtype=float)

    @classmethod
    def from_F(cls, F: np.ndarray) -> Deformation:
        """The deformation of deformation gradients ``F`` (``H = F - I``)."""
        return cls(np.asarray(F, dtype=float) - _I3)

    @property
    def shape(self) -> tuple:
        """The batch shape (``H.shape[:-2]``)."""
        return self.H.shape[:-2]

    @cached_property
    def F(self) -> np.ndarray:
        """``I + H``."""
        return self.H + _I3

    @cached_property
    def trace(self) -> np.ndarray:
        """``tr H``."""
        H = self.H
        return H[..., 0, 0] + H[..., 1, 1] + H[..., 2, 2]

    @cached_property
    def second_invariant(self) -> np.ndarray:
        """``I2(H)``: the sum of the principal 2x2 minors of ``H``."""
        H = self.H
        return (H[..., 0, 0] * H[..., 1, 1] - H[..., 0, 1] * H[..., 1, 0]
                + H[..., 1, 1] * H[..., 2, 2] - H[..., 1, 2] * H[..., 2, 1]
                + H[..., 0, 0] * H[..., 2, 2] - H[..., 0, 2] * H[..., 2, 0])

    @cached_property
    def det_H(self) -> np.ndarray:
        """``det H``."""
        return det3(self.H)

    @cached_property
    def J_minus_1(self) -> np.ndarray:
        """``det F - 1 = tr H + I2(H) + det H``, accurate when it is small."""
        return self.trace + self.second_invariant + self.det_H

    @cached_property
    def J(self) -> np.ndarray:
        """``det F``."""
        return 1.0 + self.J_minus_1

    @cached_property
    def log_J(self) -> np.ndarray:
        """``ln det F`` (NaN where ``det F <= 0``)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.log1p(self.J_minus_1)

    @cached_property
    def identity_minus_inverse(self) -> np.ndarray:
        """``I - F^-1 = (det H I + (1 + tr H) H - H^2) / J`` (inf/NaN where ``J = 0``)."""
        H = self.H
        G = (1.0 + self.trace)[..., None, None] * H - H @ H
        for i in range(3):
            G[..., i, i] += self.det_H
        with np.errstate(invalid="ignore", divide="ignore"):
            return G / self.J[..., None, None]

    @cached_property
    def inverse(self) -> np.ndarray:
        """``F^-1``."""
        return _I3 - self.identity_minus_inverse

    @cached_property
    def small_strain(self) -> np.ndarray:
        """``sym(H)``."""
        return _sym(self.H)

    @cached_property
    def green_strain(self) -> np.ndarray:
        """``E = (H + H^T + H^T H) / 2 = (F^T F - I) / 2``."""
        H = self.H
        return self.small_strain + 0.5 * (np.swapaxes(H, -1, -2) @ H)

    def require_positive_J(self, who: str) -> None:
        """Raise :class:`SolverError` if ``det F <= 0`` at some point."""
        bad = ~(self.J > 0)
        if np.any(bad):
            raise SolverError(f"{who}: det F <= 0 at {int(np.sum(bad))} points "
                              f"(min {np.nanmin(self.J):.3g})")


def as_deformation(x) -> Deformation:
    """A :class:`Deformation` as it is, or the deformation of an array of ``F``."""
    return x if isinstance(x, Deformation) else Deformation.from_F(x)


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

    def kinematics(self, H: np.ndarray) -> Deformation:
        """The deformation the methods below take, from displacement gradients ``H`` (the
        assembler's input; a 2D model takes its own, see :mod:`cutfem.fem.planar`)."""
        return Deformation(H)

    def energy(self, F) -> np.ndarray:  # pragma: no cover - abstract
        """Strain energy density per unit rest volume, shape ``F.shape[:-2]``.

        ``F``: a :class:`Deformation` or an array of deformation gradients (as for every
        method below).
        """
        raise NotImplementedError

    def stress(self, F) -> np.ndarray:  # pragma: no cover - abstract
        """First Piola-Kirchhoff stress ``P = dpsi/dF``, shape ``F.shape``."""
        raise NotImplementedError

    def tangent(self, F) -> np.ndarray:  # pragma: no cover - abstract
        """``dP/dF``, shape ``F.shape + (3, 3)``."""
        raise NotImplementedError

    def tangent_matrices(self, F, dN: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Weighted tangent contracted with shape-function gradients, per point.

        ``K[q, a, i, b, k] = w[q] sum_{J,L} dN[q, a, J] A[q, i, J, k, L] dN[q, b, L]`` with
        ``A = dP/dF`` at point ``q``: the contribution of point ``q`` to the element matrix.

        Parameters
        ----------
        F : Deformation or ndarray (nq, 3, 3)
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

    def tangent_matrices_last(self, F, dN: np.ndarray, w: np.ndarray) -> np.ndarray:
        """:meth:`tangent_matrices` with the point axis last: ``(nloc, 3, nloc, 3, nq)``.

        The layout of the fast kernels (the point axis is the long, contiguous one, so every
        numpy operation runs over it); this generic version only moves the axis.
        """
        return np.moveaxis(self.tangent_matrices(F, dN, w), 0, -1)

    def cauchy(self, F) -> np.ndarray:
        """Cauchy stress ``sigma = P F^T / J`` (linear: the small-strain stress)."""
        d = as_deformation(F)
        P = self.stress(d)
        if self.linear:
            return P
        return P @ np.swapaxes(d.F, -1, -2) / d.J[..., None, None]


@dataclass(frozen=True)
class LinearElastic(Material):
    """Small-strain linear elasticity, psi = mu eps:eps + lam/2 (tr eps)^2, eps = sym(H)."""

    linear = True
    name = "linear"

    def energy(self, F):
        d = as_deformation(F)
        eps = d.small_strain
        return self.mu * np.sum(eps * eps, axis=(-2, -1)) + 0.5 * self.lam * d.trace**2

    def stress(self, F):
        d = as_deformation(F)
        return 2 * self.mu * d.small_strain + self.lam * d.trace[..., None, None] * _I3

    def tangent(self, F):
        d = as_deformation(F)
        C = (self.lam * np.einsum("ij,kl->ijkl", _I3, _I3)
             + self.mu * (np.einsum("ik,jl->ijkl", _I3, _I3)
                          + np.einsum("il,jk->ijkl", _I3, _I3)))
        return np.broadcast_to(C, d.shape + (3, 3, 3, 3)).copy()


@dataclass(frozen=True)
class StVenantKirchhoff(Material):
    """St. Venant-Kirchhoff, psi = mu E:E + lam/2 (tr E)^2 with E = (F^T F - I)/2."""

    name = "stvk"

    def energy(self, F):
        E = as_deformation(F).green_strain
        tr = np.trace(E, axis1=-2, axis2=-1)
        return self.mu * np.sum(E * E, axis=(-2, -1)) + 0.5 * self.lam * tr**2

    def _pk2(self, d: Deformation) -> np.ndarray:
        E = d.green_strain
        tr = np.trace(E, axis1=-2, axis2=-1)
        return 2 * self.mu * E + self.lam * tr[..., None, None] * _I3

    def stress(self, F):
        d = as_deformation(F)
        S = self._pk2(d)
        return S + d.H @ S                                  # F S, with F = I + H

    def tangent(self, F):
        d = as_deformation(F)
        S = self._pk2(d)
        Fm = d.F
        B = Fm @ np.swapaxes(Fm, -1, -2)
        A = np.einsum("ik,...lj->...ijkl", _I3, S)              # delta_ik S_LJ
        A += self.lam * np.einsum("...ij,...kl->...ijkl", Fm, Fm)
        A += self.mu * np.einsum("...il,...kj->...ijkl", Fm, Fm)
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
        """The energy regrouped so that its first-order terms cancel analytically:

        ``psi = mu (eps:eps - (tr H)^2 / 2 - det H + (J - 1) - ln J) + lam/2 (ln J)^2``,

        which equals ``mu/2 (I1 - 3) - mu ln J + lam/2 (ln J)^2`` because
        ``I1 - 3 = 2 tr H + H:H`` and ``J - 1 = tr H + I2(H) + det H``.
        """
        d = as_deformation(F)
        ok = d.J > 0
        eps = d.small_strain
        with np.errstate(invalid="ignore", divide="ignore"):
            dev = (np.sum(eps * eps, axis=(-2, -1)) - 0.5 * d.trace**2 - d.det_H
                   + log1pmx(np.where(ok, d.J_minus_1, 0.0)))
            psi = self.mu * dev + 0.5 * self.lam * d.log_J**2
        return np.where(ok, psi, np.inf)

    def stress(self, F):
        """``P = mu (F - F^-T) + lam ln J F^-T``, with ``F - F^-T = H + (I - F^-1)^T``."""
        d = as_deformation(F)
        d.require_positive_J(self.name)
        GT = np.swapaxes(d.identity_minus_inverse, -1, -2)
        return self.mu * (d.H + GT) + self.lam * d.log_J[..., None, None] * (_I3 - GT)

    def tangent(self, F):
        d = as_deformation(F)
        d.require_positive_J(self.name)
        Fi = d.inverse
        c = (self.mu - self.lam * d.log_J)[..., None, None, None, None]
        A = self.mu * np.einsum("ik,jl->ijkl", _I3, _I3) + np.zeros(d.shape + (1,) * 4)
        A = A + c * np.einsum("...li,...jk->...ijkl", Fi, Fi)
        A += self.lam * np.einsum("...ji,...lk->...ijkl", Fi, Fi)
        return A

    def tangent_matrices(self, F, dN, w):
        """Closed form of :meth:`Material.tangent_matrices` (no 3x3x3x3 tangent).

        With ``g_a = F^-T dN_a`` and ``c = mu - lam ln J``:
        ``K[a, i, b, k] = w (mu (dN_a . dN_b) delta_ik + c g_a[k] g_b[i] + lam g_a[i] g_b[k])``.
        """
        d = as_deformation(F)
        d.require_positive_J(self.name)
        g = np.einsum("qaj,qjm->qam", dN, d.inverse)                   # (nq, nloc, 3)
        wc = (w * (self.mu - self.lam * d.log_J))[:, None, None, None, None]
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
        d = as_deformation(F)
        d.require_positive_J(self.name)
        Fi = np.ascontiguousarray(np.moveaxis(d.inverse, 0, -1))          # (3, 3, nq)
        dNt = np.moveaxis(np.asarray(dN, dtype=float), 0, -1).copy()     # (nloc, 3, nq)
        g = (dNt[:, 0, None] * Fi[None, 0] + dNt[:, 1, None] * Fi[None, 1]
             + dNt[:, 2, None] * Fi[None, 2])                             # g[a, m] = dN_a F^-1
        K = (g * (w * self.lam))[:, :, None, None] * g[None, None]      # lam g_a[i] g_b[k]
        K += ((g * (w * (self.mu - self.lam * d.log_J)))[:, None, None, :]
              * g.transpose(1, 0, 2)[None, :, :, None])                 # c g_a[k] g_b[i]
        wdN = dNt * (self.mu * w)
        G = (wdN[:, None, 0] * dNt[None, :, 0] + wdN[:, None, 1] * dNt[None, :, 1]
             + wdN[:, None, 2] * dNt[None, :, 2])                         # mu dN_a . dN_b
        for i in range(3):
            K[:, i, :, i] += G
        return K


#: Every accepted model name (the scene file's ``material.model`` too); the first name of each
#: class is its canonical one, the others are aliases.
MATERIALS = {"linear": LinearElastic, "svk": StVenantKirchhoff, "stvk": StVenantKirchhoff,
             "st-venant-kirchhoff": StVenantKirchhoff,
             "saint-venant-kirchhoff": StVenantKirchhoff, "neo-hookean": NeoHookean,
             "neohookean": NeoHookean}


def make_material(model: str, *, E: float | None = None, nu: float | None = None,
                  lam: float | None = None, mu: float | None = None,
                  density: float = 1.0) -> Material:
    """Material by name (any key of :data:`MATERIALS`, e.g. ``"linear"``, ``"svk"``,
    ``"neo-hookean"``) from E/nu or lam/mu."""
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
