"""A posteriori error estimate of a static solution: Zienkiewicz-Zhu stress recovery per copy.

The finite-element stress ``sigma_h`` is discontinuous between elements. The recovered stress
``sigma*`` is continuous, in the scalar P1 / P2 space of the displacement: at every node (and
P2 edge DOF) of the simulation mesh the mean of the stresses of the copies that hold it,
evaluated there and weighted by their material volume (Zienkiewicz and Zhu 1987). The estimate
of the energy-norm error on a copy ``K`` is

    eta_K^2 = int_{K and material} (sigma* - sigma_h) : C^-1 : (sigma* - sigma_h)

with ``C`` the small-strain elasticity of the material's Lame parameters, and the global
estimate ``eta = sqrt(sum eta_K^2)`` (fragment rule of degree ``2 p``: exact for the integrand).

Why recovery and not a residual estimator on virtual-node copies: the averaging runs on the
simulation mesh as it is, so it averages across the faces where copies are glued and never
across a cut (the duplicated nodes keep the two sides apart), the material-volume weights keep
a sliver copy's extrapolated stress out of it, and the fragment quadrature restricts every
integral to the material; a residual estimator would need the traction jumps on the material
part of every face of every cut copy (polygons, not mesh faces) and constants that depend on the
fragments' shapes, which nothing bounds. Why averages and not the L2 projection onto the same
space: the projection is the continuous field closest to ``sigma_h``, so it gives the smallest
estimate of all recoveries; at crack fronts it underestimated the exact error by a factor of
about 2 (effectivity 0.51-0.59 on the uniform crack meshes against 0.68-0.77 with averages).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import CutfemError
from .quadrature import QuadratureSet, material_quadrature, shape_functions


@dataclass
class ErrorEstimate:
    """Outcome of :func:`estimate_error`.

    Attributes
    ----------
    element : ndarray (n_elements,)
        ``eta_K`` of every copy (zero for copies without material points).
    eta : float
        Global estimate of the energy norm of the error, ``sqrt(sum eta_K^2)``.
    energy_norm : float
        Energy norm of the solution, ``sqrt(int sigma_h : C^-1 : sigma_h)`` over the material.
    method : str
        ``"zz"`` (Zienkiewicz-Zhu, volume-weighted nodal averages of the stress).
    """

    element: np.ndarray
    eta: float
    energy_norm: float
    method: str = "zz"

    @property
    def relative(self) -> float:
        """``eta / sqrt(|u_h|_E^2 + eta^2)``, the estimated relative error in energy."""
        return float(self.eta / np.sqrt(self.energy_norm**2 + self.eta**2)) if (
            self.eta > 0 or self.energy_norm > 0) else 0.0

    def per_parent(self, emb) -> np.ndarray:
        """``eta_T`` of every tetrahedron of the original mesh (the copies' ``eta_K`` summed in
        square)."""
        m = emb.base_mesh.t.shape[1]
        return np.sqrt(np.bincount(emb.element_parent, weights=self.element**2, minlength=m))

    def summary(self) -> dict:
        """The numbers for ``summary.json``."""
        return {"method": self.method, "energy_error": float(self.eta),
                "energy_norm": float(self.energy_norm), "relative": self.relative}


def _compliance(lam: float, mu: float):
    """``A : C^-1 : A`` of stresses ``A`` (n, 3, 3) (symmetric part)."""
    k = lam / (3 * lam + 2 * mu)

    def norm2(A):
        S = 0.5 * (A + np.swapaxes(A, -1, -2))
        tr = np.trace(S, axis1=-2, axis2=-1)
        return (np.einsum("nij,nij->n", S, S) - k * tr**2) / (2 * mu)

    return norm2


def _stress(problem, q, u) -> np.ndarray:
    """Stress of the displacement ``u`` at the points of ``q``: (nq, 3, 3)."""
    disc = problem.disc
    dN = disc.physical_gradients(q)                                    # (nq, nloc, 3)
    ue = np.asarray(u).reshape(-1, 3)[disc.element_dofs[q.element]]    # (nq, nloc, 3)
    F = np.einsum("qai,qaj->qij", ue, dN) + np.eye(3)
    return problem.material.stress(F)


def _dof_points(order: int) -> np.ndarray:
    """Reference coordinates of the scalar DOFs of an element (scikit-fem's order)."""
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    if order == 1:
        return V
    edges = ((0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3))
    return np.vstack([V, [(V[i] + V[j]) / 2 for i, j in edges]])


def recovered_stress(problem, u: np.ndarray) -> np.ndarray:
    """Nodal values of the recovered stress, (n_scalar, 3, 3): at every scalar DOF the mean of
    the stresses of the copies that hold it, evaluated there and weighted by their material
    volume (a sliver copy's extrapolated stress counts for as little as its material)."""
    disc, emb = problem.disc, problem.emb
    X = _dof_points(disc.order)
    m, k = disc.n_elements, len(X)
    at = QuadratureSet(np.repeat(np.arange(m), k), np.tile(X, (m, 1)), np.ones(m * k), m)
    sig = _stress(problem, at, u).reshape(m, k, 9)
    w = np.asarray(emb.material_volume, dtype=float)
    dofs = disc.element_dofs.ravel()
    den = np.bincount(dofs, weights=np.repeat(w, k), minlength=disc.n_scalar)
    num = np.stack([np.bincount(dofs, weights=(w[:, None] * sig[:, :, c]).ravel(),
                                minlength=disc.n_scalar) for c in range(9)], axis=1)
    return (num / np.maximum(den, 1e-300)[:, None]).reshape(-1, 3, 3)


def estimate_error(problem, u: np.ndarray) -> ErrorEstimate:
    """Zienkiewicz-Zhu estimate of the energy-norm error of ``u`` on every copy.

    Parameters
    ----------
    problem : Problem
        The solved problem (its embedded mesh, discretization and material).
    u : ndarray (n_dofs,)
        Its displacement.

    Returns
    -------
    ErrorEstimate
    """
    emb, disc, mat = problem.emb, problem.disc, problem.material
    u = np.asarray(u, dtype=float)
    if u.shape != (disc.n_dofs,):
        raise CutfemError(f"estimate_error: u must have {disc.n_dofs} entries, got {u.shape}")
    nodal = recovered_stress(problem, u).reshape(-1, 9)
    q = material_quadrature(emb, 2 * disc.order, 0.0)           # exact for the integrand
    phi, _ = shape_functions(disc.order, q.X)
    rec = np.einsum("qa,qak->qk", phi, nodal[disc.element_dofs[q.element]]).reshape(-1, 3, 3)
    sig = _stress(problem, q, u)
    norm2 = _compliance(mat.lam, mat.mu)
    eta2 = np.bincount(q.element, weights=q.w * norm2(rec - sig), minlength=emb.n_elements)
    energy = float(np.sum(q.w * norm2(sig)))
    eta_k = np.sqrt(np.maximum(eta2, 0.0))
    return ErrorEstimate(element=eta_k, eta=float(np.sqrt(np.sum(eta_k**2))),
                         energy_norm=float(np.sqrt(max(energy, 0.0))))


__all__ = ["ErrorEstimate", "estimate_error", "recovered_stress"]
