"""The isotropic materials in two-dimensional models: plane strain, plane stress, membrane.

A planar material takes deformation gradients ``F`` of shape ``(..., d, 2)``: ``d = 2`` for a
plate in its plane, ``d = 3`` for a membrane (a flat sheet moving in space, ``F`` maps the
sheet's rest coordinates to space). Energies are per unit rest *volume*: the 2D problem
multiplies them by the thickness.

* **plane strain**: the 3D material at ``C3 = diag(C, 1)`` (no out-of-plane stretch);
* **plane stress**: the 3D material at ``C3 = diag(C, c33)`` with the out-of-plane stretch
  ``c33`` chosen so that ``S33 = 0`` (closed form for the linear and St. Venant-Kirchhoff
  models: the Lame constant ``lam`` becomes ``2 lam mu / (lam + 2 mu)``; a scalar Newton solve
  for Neo-Hookean), and the tangent condensed accordingly;
* **membrane**: plane stress in the sheet's tangent plane, with ``C = F^T F`` of the 3 x 2
  ``F`` (the linear model is not rotation invariant and is refused here).

Everything is written in terms of ``C = F^T F`` (2 x 2), the second Piola-Kirchhoff stress
``S`` and its tangent ``CC = 2 dS/dC``; the first Piola-Kirchhoff stress is ``P = F S`` and
``dP_iJ/dF_kL = delta_ik S_JL + F_iM CC_MJNL F_kN``. The linear model uses the small strain
``sym(F) - I`` instead (``d = 2`` only).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CutfemError, SolverError
from .materials import LinearElastic, Material, NeoHookean, StVenantKirchhoff

MODELS = ("plane-strain", "plane-stress", "membrane")
_KINDS = {LinearElastic: "linear", StVenantKirchhoff: "stvk", NeoHookean: "neo-hookean"}
_I2 = np.eye(2)


@dataclass(frozen=True)
class PlanarMaterial(Material):
    """An isotropic material (``kind``) in a 2D ``model``; built by :func:`planar`.

    Parameters
    ----------
    lam, mu, density
        As for the 3D material (the 3D Lame constants, whatever the model).
    kind : ``"linear"``, ``"stvk"`` or ``"neo-hookean"``
    model : ``"plane-strain"``, ``"plane-stress"`` or ``"membrane"``
    """

    kind: str = "neo-hookean"
    model: str = "plane-stress"

    def __post_init__(self):
        super().__post_init__()
        if self.kind not in _KINDS.values():
            raise CutfemError(f"unknown material kind {self.kind!r}")
        if self.model not in MODELS:
            raise CutfemError(f"unknown 2D model {self.model!r}; choose one of {MODELS}")
        if self.model == "membrane" and self.kind == "linear":
            raise CutfemError("a membrane needs a rotation-invariant material (stvk or "
                              "neo-hookean); the linear model is not")

    # -------------------------------------------------------------- what the assembler reads
    @property
    def linear(self) -> bool:
        return self.kind == "linear"

    @property
    def needs_positive_J(self) -> bool:
        return self.kind == "neo-hookean"

    @property
    def name(self) -> str:
        return f"{self.kind} ({self.model})"

    @property
    def lam_model(self) -> float:
        """The Lame constant the 2D model sees: ``lam`` in plane strain, ``2 lam mu / (lam +
        2 mu)`` under plane stress (linear and St. Venant-Kirchhoff)."""
        if self.model == "plane-strain":
            return self.lam
        return 2 * self.lam * self.mu / (self.lam + 2 * self.mu)

    # -------------------------------------------------------------- energy, stress, tangent
    def energy(self, F):
        F = np.asarray(F, dtype=float)
        if self.kind == "linear":
            eps = _small_strain(F)
            tr = np.trace(eps, axis1=-2, axis2=-1)
            return self.mu * np.sum(eps * eps, axis=(-2, -1)) + 0.5 * self.lam_model * tr**2
        C = _right_cauchy_green(F)
        if self.kind == "stvk":
            E = 0.5 * (C - _I2)
            tr = np.trace(E, axis1=-2, axis2=-1)
            return self.mu * np.sum(E * E, axis=(-2, -1)) + 0.5 * self.lam_model * tr**2
        D = _det2(C)
        ok = D > 0
        with np.errstate(divide="ignore", invalid="ignore"):
            c33 = self._c33(np.where(ok, D, 1.0))
            lnJ = 0.5 * (np.log(np.where(ok, D, 1.0)) + np.log(c33))
            psi = (0.5 * self.mu * (np.trace(C, axis1=-2, axis2=-1) + c33 - 3)
                   - self.mu * lnJ + 0.5 * self.lam * lnJ**2)
        return np.where(ok & _orientation_ok(F), psi, np.inf)

    def stress(self, F):
        F = np.asarray(F, dtype=float)
        if self.kind == "linear":
            return self._linear_stress(F)
        self._check_orientation(F)
        return F @ self._pk2(_right_cauchy_green(F))

    def tangent(self, F):
        F = np.asarray(F, dtype=float)
        d = F.shape[-2]
        if self.kind == "linear":
            lam, mu = self.lam_model, self.mu
            C = (lam * np.einsum("ij,kl->ijkl", _I2, _I2)
                 + mu * (np.einsum("ik,jl->ijkl", _I2, _I2) + np.einsum("il,jk->ijkl", _I2, _I2)))
            return np.broadcast_to(C, F.shape[:-2] + (2, 2, 2, 2)).copy()
        self._check_orientation(F)
        C = _right_cauchy_green(F)
        S = self._pk2(C)
        CC = self._pk2_tangent(C)
        A = np.einsum("ik,...jl->...ijkl", np.eye(d), S)
        A += np.einsum("...im,...mjnl,...kn->...ijkl", F, CC, F, optimize=True)
        return A

    def cauchy(self, F: np.ndarray) -> np.ndarray:
        """In-plane Cauchy stress ``P F^T / J`` (d = 2; linear: the small-strain stress)."""
        F = np.asarray(F, dtype=float)
        P = self.stress(F)
        if self.linear or F.shape[-2] != 2:
            return P
        J = _det2(F)
        return P @ np.swapaxes(F, -1, -2) / J[..., None, None]

    def out_of_plane_stretch(self, F) -> np.ndarray:
        """The stretch across the thickness, ``sqrt(C33)`` (1 in plane strain): the factor by
        which a plate or sheet thins or thickens."""
        F = np.asarray(F, dtype=float)
        if self.model == "plane-strain":
            return np.ones(F.shape[:-2])
        if self.kind == "linear":
            tr = np.trace(_small_strain(F), axis1=-2, axis2=-1)
            return 1 - self.lam / (self.lam + 2 * self.mu) * tr
        C = _right_cauchy_green(F)
        if self.kind == "stvk":
            trE = 0.5 * (np.trace(C, axis1=-2, axis2=-1) - 2)
            return np.sqrt(1 - 2 * self.lam / (self.lam + 2 * self.mu) * trE)
        return np.sqrt(self._c33(_det2(C)))

    # -------------------------------------------------------------- internals
    def _linear_stress(self, F):
        if F.shape[-2] != 2:
            raise CutfemError("the linear model is for in-plane problems (F of shape 2 x 2)")
        eps = _small_strain(F)
        tr = np.trace(eps, axis1=-2, axis2=-1)
        return 2 * self.mu * eps + self.lam_model * tr[..., None, None] * _I2

    def _check_orientation(self, F):
        if self.kind == "neo-hookean" and not np.all(_orientation_ok(F)):
            bad = int(np.sum(~_orientation_ok(F)))
            raise SolverError(f"neo-hookean: det F <= 0 at {bad} points")

    def _c33(self, D):
        """Out-of-plane ``C33``: 1 in plane strain; under plane stress (Neo-Hookean) the root of
        ``mu (c - 1) + lam / 2 (ln D + ln c) = 0`` (increasing in c: one root), by Newton in
        ``s = ln c`` from the linearised guess."""
        if self.model == "plane-strain":
            return np.ones_like(D)
        mu, lam = self.mu, self.lam
        lnD = np.log(D)
        s = -lam * lnD / (2 * (mu + 0.5 * lam))
        for _ in range(60):
            es = np.exp(s)
            g = mu * (es - 1) + 0.5 * lam * (lnD + s)
            step = g / (mu * es + 0.5 * lam)
            s = s - step
            if np.all(np.abs(step) <= 1e-15 * (1 + np.abs(s))):
                break
        else:
            raise SolverError("neo-hookean plane stress: the out-of-plane stretch did not "
                              "converge")
        return np.exp(s)

    def _pk2(self, C):
        if self.kind == "stvk":
            E = 0.5 * (C - _I2)
            tr = np.trace(E, axis1=-2, axis2=-1)
            return 2 * self.mu * E + self.lam_model * tr[..., None, None] * _I2
        D = _det2(C)
        if np.any(~(D > 0)):
            raise SolverError(f"neo-hookean: det C <= 0 at {int(np.sum(~(D > 0)))} points")
        Ci = _inv2(C, D)
        lnJ = 0.5 * (np.log(D) + np.log(self._c33(D)))
        return self.mu * (_I2 - Ci) + (self.lam * lnJ)[..., None, None] * Ci

    def _pk2_tangent(self, C):
        """``CC = 2 dS/dC`` (..., 2, 2, 2, 2), condensed for plane stress."""
        if self.kind == "stvk":
            lam, mu = self.lam_model, self.mu
            T = (lam * np.einsum("ij,kl->ijkl", _I2, _I2)
                 + mu * (np.einsum("ik,jl->ijkl", _I2, _I2) + np.einsum("il,jk->ijkl", _I2, _I2)))
            return np.broadcast_to(T, C.shape[:-2] + (2, 2, 2, 2))
        D = _det2(C)
        Ci = _inv2(C, D)
        lnJ = 0.5 * (np.log(D) + np.log(self._c33(D)))
        g = self.mu - self.lam * lnJ
        lam = np.full_like(g, self.lam)
        if self.model != "plane-strain":
            # condensing out C33 (S33 = 0): the C^-1 (x) C^-1 part is scaled by 2 g / (lam + 2g)
            lam = lam * 2 * g / (self.lam + 2 * g)
        return (lam[..., None, None, None, None] * np.einsum("...ij,...kl->...ijkl", Ci, Ci)
                + g[..., None, None, None, None] * (np.einsum("...ik,...jl->...ijkl", Ci, Ci)
                                                    + np.einsum("...il,...jk->...ijkl", Ci, Ci)))


def planar(material: Material, model: str) -> PlanarMaterial:
    """The 3D ``material`` (linear, St. Venant-Kirchhoff or Neo-Hookean) in a 2D ``model``."""
    if isinstance(material, PlanarMaterial):
        material = _KIND_CLASS[material.kind](material.lam, material.mu, material.density)
    kind = _KINDS.get(type(material))
    if kind is None:
        raise CutfemError(f"no 2D model of {type(material).__name__}")
    return PlanarMaterial(material.lam, material.mu, material.density, kind=kind, model=model)


_KIND_CLASS = {v: k for k, v in _KINDS.items()}


def _small_strain(F):
    return 0.5 * (F + np.swapaxes(F, -1, -2)) - _I2


def _right_cauchy_green(F):
    return np.swapaxes(F, -1, -2) @ F


def _det2(A):
    return A[..., 0, 0] * A[..., 1, 1] - A[..., 0, 1] * A[..., 1, 0]


def _inv2(A, det):
    out = np.empty_like(A)
    out[..., 0, 0] = A[..., 1, 1]
    out[..., 1, 1] = A[..., 0, 0]
    out[..., 0, 1] = -A[..., 0, 1]
    out[..., 1, 0] = -A[..., 1, 0]
    return out / det[..., None, None]


def _orientation_ok(F):
    """In-plane F must keep the orientation (det F > 0); a membrane has no orientation to
    lose (its normal follows the sheet)."""
    if F.shape[-2] == 2:
        return _det2(F) > 0
    return np.ones(F.shape[:-2], dtype=bool)


__all__ = ["MODELS", "PlanarMaterial", "planar"]
