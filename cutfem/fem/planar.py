"""The isotropic materials in two-dimensional models: plane strain, plane stress, membrane.

A planar material works on displacement gradients ``H = du/dX`` of shape ``(..., d, 2)``: ``d = 2``
for a plate in its plane, ``d = 3`` for a membrane (a flat sheet moving in space; its rest
coordinates are the sheet's two in-plane coordinates, so ``F = [I; 0] + H`` maps them to
space). Energies are per unit rest *volume*: a 2D problem multiplies them by the thickness.

* **plane strain**: the 3D material at ``C3 = diag(C, 1)`` (no out-of-plane stretch);
* **plane stress**: the 3D material at ``C3 = diag(C, c33)`` with the out-of-plane stretch
  ``c33`` chosen so that ``S33 = 0`` (closed form for the linear and St. Venant-Kirchhoff
  models: the Lame constant ``lam`` becomes ``2 lam mu / (lam + 2 mu)``; a scalar Newton solve
  for Neo-Hookean), and the tangent condensed accordingly;
* **membrane**: plane stress in the sheet's tangent plane, with ``C = F^T F`` of the 3 x 2
  ``F`` (the linear model is not rotation invariant and is refused here).

Everything is written in terms of the Green strain ``E = (C - I) / 2`` (2 x 2), computed from
``H`` without cancellation, the second Piola-Kirchhoff stress ``S`` and its tangent
``CC = 2 dS/dC``; ``P = F S`` and ``dP_iJ/dF_kL = delta_ik S_JL + F_iM CC_MJNL F_kN``. The
Neo-Hookean energy is regrouped so that its first-order terms cancel analytically (as the 3D
one in :mod:`cutfem.fem.materials`). The linear model uses the small strain ``sym(H)``
(``d = 2`` only).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..errors import CutfemError, SolverError
from .materials import LinearElastic, Material, NeoHookean, StVenantKirchhoff, log1pmx

MODELS = ("plane-strain", "plane-stress", "membrane")
_KINDS = {LinearElastic: "linear", StVenantKirchhoff: "stvk", NeoHookean: "neo-hookean"}
_KIND_CLASS = {v: k for k, v in _KINDS.items()}
_I2 = np.eye(2)
_EPS = np.finfo(float).eps


def _reference_identity(d: int) -> np.ndarray:
    """``dX/dX`` of a 2D model: the 2 x 2 identity, over a zero row for a membrane."""
    return np.eye(d, 2)


class PlanarDeformation:
    """Kinematics of a 2D model at a batch of points, from the displacement gradient ``H``.

    Every quantity is computed on first use and kept (energy, stress and tangent at the same
    points share them).

    Parameters
    ----------
    H : ndarray (..., d, 2)
        ``du/dX``; ``d = 2`` in the plane, ``d = 3`` for a membrane.
    """

    def __init__(self, H: np.ndarray):
        self.H = np.asarray(H, dtype=float)
        if self.H.shape[-1] != 2 or self.H.shape[-2] not in (2, 3):
            raise CutfemError(f"a 2D model needs H of shape (..., 2, 2) or (..., 3, 2), got "
                              f"{self.H.shape}")

    @classmethod
    def from_F(cls, F: np.ndarray) -> PlanarDeformation:
        """The deformation of gradients ``F`` (``H = F - [I; 0]``)."""
        F = np.asarray(F, dtype=float)
        return cls(F - _reference_identity(F.shape[-2]))

    @property
    def shape(self) -> tuple:
        return self.H.shape[:-2]

    @property
    def d(self) -> int:
        return self.H.shape[-2]

    @cached_property
    def F(self) -> np.ndarray:
        return self.H + _reference_identity(self.d)

    @cached_property
    def small_strain(self) -> np.ndarray:
        """``sym(H)`` (in-plane models)."""
        top = self.H[..., :2, :2]
        return 0.5 * (top + np.swapaxes(top, -1, -2))

    @cached_property
    def green_strain(self) -> np.ndarray:
        """``E = (sym(H) + H^T H / 2)`` over the sheet's two coordinates."""
        H = self.H
        return self.small_strain + 0.5 * (np.swapaxes(H, -1, -2) @ H)

    @cached_property
    def trace_E(self) -> np.ndarray:
        E = self.green_strain
        return E[..., 0, 0] + E[..., 1, 1]

    @cached_property
    def det_E(self) -> np.ndarray:
        E = self.green_strain
        return E[..., 0, 0] * E[..., 1, 1] - E[..., 0, 1] * E[..., 1, 0]

    @cached_property
    def det_C_minus_1(self) -> np.ndarray:
        """``det C - 1 = 2 tr E + 4 det E``, accurate when it is small."""
        return 2 * self.trace_E + 4 * self.det_E

    @cached_property
    def identity_minus_inverse(self) -> np.ndarray:
        """``I - C^-1 = (2 E + 4 det E I) / det C``."""
        G = 2 * self.green_strain + (4 * self.det_E)[..., None, None] * _I2
        with np.errstate(invalid="ignore", divide="ignore"):
            return G / (1 + self.det_C_minus_1)[..., None, None]

    @cached_property
    def J(self) -> np.ndarray:
        """The area stretch: ``det F`` in the plane (negative for an inverted element), and
        ``sqrt(det C)`` for a membrane (whose normal follows the sheet: no orientation to
        lose)."""
        if self.d == 3:
            return np.sqrt(np.maximum(1 + self.det_C_minus_1, 0.0))
        H = self.H
        return 1 + (H[..., 0, 0] + H[..., 1, 1] + H[..., 0, 0] * H[..., 1, 1]
                    - H[..., 0, 1] * H[..., 1, 0])

    @cached_property
    def oriented(self) -> np.ndarray:
        """``J > 0``: an admissible state for the Neo-Hookean model."""
        return self.J > 0


def as_planar_deformation(x) -> PlanarDeformation:
    """A :class:`PlanarDeformation` as it is, or the deformation of an array of ``F``."""
    return x if isinstance(x, PlanarDeformation) else PlanarDeformation.from_F(x)


@dataclass(frozen=True)
class PlanarMaterial(Material):
    """An isotropic material (``kind``) in a 2D ``model``; built by :func:`planar`.

    Parameters
    ----------
    lam, mu, density
        As for the 3D material (the 3D Lame constants, whatever the model).
    kind : ``"linear"``, ``"stvk"`` or ``"neo-hookean"``
    model : ``"plane-strain"``, ``"plane-stress"`` or ``"membrane"``
    projected : bool
        Newton's tangent without the compressive part of the geometric stiffness (``S`` in
        ``delta_ik S_JL`` replaced by its positive part; energy and stress unchanged). A
        membrane in compression has no stiffness against wrinkling, so its exact tangent is
        indefinite there; the projected one keeps Newton's matrix positive semidefinite (the
        solution is the same, convergence is linear where the sheet is compressed).

    The methods take a :class:`PlanarDeformation` or an array of ``F`` (..., d, 2).
    """

    kind: str = "neo-hookean"
    model: str = "plane-stress"
    projected: bool = False

    def __post_init__(self):
        super().__post_init__()
        if self.kind not in _KIND_CLASS:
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
    def components(self) -> int:
        """Displacement components: 3 for a membrane, 2 in the plane."""
        return 3 if self.model == "membrane" else 2

    def kinematics(self, H: np.ndarray) -> PlanarDeformation:
        """The deformation the methods take, from the displacement gradient (..., d, 2)."""
        return PlanarDeformation(H)

    @property
    def lam_model(self) -> float:
        """The Lame constant the 2D model sees: ``lam`` in plane strain, ``2 lam mu / (lam +
        2 mu)`` under plane stress (linear and St. Venant-Kirchhoff)."""
        if self.model == "plane-strain":
            return self.lam
        return 2 * self.lam * self.mu / (self.lam + 2 * self.mu)

    # -------------------------------------------------------------- energy, stress, tangent
    def energy(self, F):
        d = as_planar_deformation(F)
        if self.kind == "linear":
            eps = self._in_plane(d).small_strain
            tr = eps[..., 0, 0] + eps[..., 1, 1]
            return self.mu * np.sum(eps * eps, axis=(-2, -1)) + 0.5 * self.lam_model * tr**2
        if self.kind == "stvk":
            E = d.green_strain
            return self.mu * np.sum(E * E, axis=(-2, -1)) + 0.5 * self.lam_model * d.trace_E**2
        x = d.det_C_minus_1
        ok = (x > -1) & d.oriented
        xs = np.where(ok, x, 0.0)
        s = self._log_c33(xs)
        lnJ = 0.5 * (np.log1p(xs) + s)
        # mu/2 (tr C + c33 - 3) - mu ln J + lam/2 (ln J)^2, first-order terms cancelled:
        # mu (tr E - ln(det C)/2) = mu (log1pmx(x)/2 - 2 det E), mu/2 (c33 - 1 - s) = ...
        psi = (self.mu * (0.5 * log1pmx(xs) - 2 * d.det_E + 0.5 * log1pmx(np.expm1(s)))
               + 0.5 * self.lam * lnJ**2)
        return np.where(ok, psi, np.inf)

    def stress(self, F):
        d = as_planar_deformation(F)
        if self.kind == "linear":
            eps = self._in_plane(d).small_strain
            tr = eps[..., 0, 0] + eps[..., 1, 1]
            return 2 * self.mu * eps + self.lam_model * tr[..., None, None] * _I2
        S = self._pk2(d)
        return d.F @ S

    def tangent(self, F):
        d = as_planar_deformation(F)
        if self.kind == "linear":
            self._in_plane(d)
            return np.broadcast_to(self._linear_tensor(self.lam_model),
                                   d.shape + (2, 2, 2, 2)).copy()
        S = self._pk2(d)
        CC = self._pk2_tangent(d)
        Fm = d.F
        A = np.einsum("ik,...jl->...ijkl", np.eye(d.d), _positive_part(S) if self.projected
                      else S)
        A += np.einsum("...im,...mjnl,...kn->...ijkl", Fm, CC, Fm, optimize=True)
        return A

    def cauchy(self, F) -> np.ndarray:
        """The Cauchy stress of the plate or sheet in 3D, shape ``(..., 3, 3)``.

        ``F3 S3 F3^T / J3`` with ``F3 = [F | stretch * n]``: in the plane the stress that the
        deformed section carries per current area (the thickness change under plane stress
        counted), the out-of-plane normal stress ``zz`` of plane strain, zero across a plane-
        stress plate or a membrane. The linear model gives the small-strain stress.
        """
        d = as_planar_deformation(F)
        out = np.zeros(d.shape + (3, 3))
        if self.kind == "linear":
            eps = self._in_plane(d).small_strain
            out[..., :2, :2] = self.stress(d)
            if self.model == "plane-strain":
                out[..., 2, 2] = self.lam * (eps[..., 0, 0] + eps[..., 1, 1])
            return out
        S = self._pk2(d)
        Fm = d.F
        stretch = self.out_of_plane_stretch(d)
        J3 = d.J * stretch
        sigma = Fm @ S @ np.swapaxes(Fm, -1, -2) / J3[..., None, None]     # (..., d, d)
        out[..., :d.d, :d.d] = sigma
        if self.model == "plane-strain":
            out[..., 2, 2] = self._s33_plane_strain(d) / J3
        return out

    def out_of_plane_stretch(self, F) -> np.ndarray:
        """The stretch across the thickness, ``sqrt(C33)`` (1 in plane strain): the factor by
        which a plate or sheet thins or thickens."""
        d = as_planar_deformation(F)
        if self.model == "plane-strain":
            return np.ones(d.shape)
        if self.kind == "linear":
            return 1 - self.lam / (self.lam + 2 * self.mu) * np.trace(
                self._in_plane(d).small_strain, axis1=-2, axis2=-1)
        if self.kind == "stvk":
            return np.sqrt(1 - 2 * self.lam / (self.lam + 2 * self.mu) * d.trace_E)
        return np.exp(0.5 * self._log_c33(d.det_C_minus_1))

    # -------------------------------------------------------------- internals
    def _s33_plane_strain(self, d: PlanarDeformation) -> np.ndarray:
        """``S33`` with ``C33 = 1``: ``lam tr E`` (St. Venant-Kirchhoff), ``lam ln J``
        (Neo-Hookean)."""
        if self.kind == "stvk":
            return self.lam * d.trace_E
        return self.lam * 0.5 * np.log1p(d.det_C_minus_1)

    def _in_plane(self, d: PlanarDeformation) -> PlanarDeformation:
        if d.d != 2:
            raise CutfemError("the linear model is for in-plane problems (H of shape 2 x 2)")
        return d

    def _linear_tensor(self, lam: float) -> np.ndarray:
        return (lam * np.einsum("ij,kl->ijkl", _I2, _I2)
                + self.mu * (np.einsum("ik,jl->ijkl", _I2, _I2)
                             + np.einsum("il,jk->ijkl", _I2, _I2)))

    def _log_c33(self, x: np.ndarray) -> np.ndarray:
        """``s = ln C33``: 0 in plane strain; under plane stress (Neo-Hookean) the root of
        ``g(s) = mu expm1(s) + lam / 2 (log1p(x) + s)``, increasing in s (one root), by Newton
        from the linearised guess; ``x = det C - 1``."""
        x = np.asarray(x, dtype=float)
        if self.model == "plane-strain":
            return np.zeros_like(x)
        mu, lam = self.mu, self.lam
        lx = np.log1p(x)
        s = -lam * lx / (2 * mu + lam)
        for _ in range(60):
            step = (mu * np.expm1(s) + 0.5 * lam * (lx + s)) / (mu * np.exp(s) + 0.5 * lam)
            s = s - step
            if np.all(np.abs(step) <= 4 * _EPS * np.maximum(np.abs(s), 1e-300)):
                return s
        if np.all(np.abs(step) <= 1e-12 * (1 + np.abs(s))):
            return s
        raise SolverError("neo-hookean plane stress: the out-of-plane stretch did not converge")

    def _pk2(self, d: PlanarDeformation) -> np.ndarray:
        if self.kind == "stvk":
            return 2 * self.mu * d.green_strain + (self.lam_model * d.trace_E)[..., None,
                                                                               None] * _I2
        if not np.all(d.oriented & (d.det_C_minus_1 > -1)):
            bad = int(np.sum(~(d.oriented & (d.det_C_minus_1 > -1))))
            raise SolverError(f"neo-hookean: det F <= 0 at {bad} points")
        G = d.identity_minus_inverse                                    # I - C^-1
        lnJ = 0.5 * (np.log1p(d.det_C_minus_1) + self._log_c33(d.det_C_minus_1))
        return self.mu * G + (self.lam * lnJ)[..., None, None] * (_I2 - G)

    def _pk2_tangent(self, d: PlanarDeformation) -> np.ndarray:
        """``CC = 2 dS/dC`` (..., 2, 2, 2, 2), condensed for plane stress."""
        if self.kind == "stvk":
            return np.broadcast_to(self._linear_tensor(self.lam_model), d.shape + (2, 2, 2, 2))
        Ci = _I2 - d.identity_minus_inverse
        x = d.det_C_minus_1
        lnJ = 0.5 * (np.log1p(x) + self._log_c33(x))
        g = self.mu - self.lam * lnJ
        lam = np.full_like(g, self.lam)
        if self.model != "plane-strain":
            # condensing out C33 (S33 = 0): the C^-1 (x) C^-1 part is scaled by 2 g / (lam + 2g)
            lam = lam * 2 * g / (self.lam + 2 * g)
        return (lam[..., None, None, None, None] * np.einsum("...ij,...kl->...ijkl", Ci, Ci)
                + g[..., None, None, None, None] * (np.einsum("...ik,...jl->...ijkl", Ci, Ci)
                                                    + np.einsum("...il,...jk->...ijkl", Ci, Ci)))


def _positive_part(S: np.ndarray) -> np.ndarray:
    """Symmetric 2 x 2 matrices with their negative eigenvalues set to zero."""
    w, V = np.linalg.eigh(S)
    return (V * np.maximum(w, 0.0)[..., None, :]) @ np.swapaxes(V, -1, -2)


def check_model(material: Material, dim: int, thickness: float) -> int:
    """The displacement components of ``material`` on a ``dim``-D mesh (3 for a 3D material, the
    2D model's otherwise), or a CutfemError when the material does not fit the mesh."""
    is_planar = isinstance(material, PlanarMaterial)
    if dim == 2 and not is_planar:
        raise CutfemError(f"a 2D mesh needs a 2D model of the material: "
                          f"cutfem.fem.planar({material.name!r} material, 'plane-stress' | "
                          "'plane-strain' | 'membrane')")
    if dim == 3 and is_planar:
        raise CutfemError(f"the 2D model {material.name} needs a 2D mesh")
    if dim == 3 and thickness != 1.0:
        raise CutfemError("thickness is for 2D meshes (plates and sheets)")
    return material.components if is_planar else 3


def planar(material: Material, model: str, projected: bool = False) -> PlanarMaterial:
    """The 3D ``material`` (linear, St. Venant-Kirchhoff or Neo-Hookean) in a 2D ``model``
    (``projected``: see :class:`PlanarMaterial`)."""
    if isinstance(material, PlanarMaterial):
        material = _KIND_CLASS[material.kind](material.lam, material.mu, material.density)
    kind = _KINDS.get(type(material))
    if kind is None:
        raise CutfemError(f"no 2D model of {type(material).__name__}")
    return PlanarMaterial(material.lam, material.mu, material.density, kind=kind, model=model,
                          projected=bool(projected))


__all__ = ["MODELS", "PlanarDeformation", "PlanarMaterial", "as_planar_deformation", "planar"]
