"""A posteriori error estimate of a static solution: Zienkiewicz-Zhu stress recovery per copy.

The finite-element stress ``sigma_h`` is discontinuous between elements. Its L2 projection
``sigma*`` onto the continuous scalar P1 / P2 space of the simulation mesh (the same space as the
displacement, one projection per stress component) is a better stress; the estimate of the
energy-norm error on a copy ``K`` is

    eta_K^2 = int_{K and material} (sigma* - sigma_h) : C^-1 : (sigma* - sigma_h)

with ``C`` the small-strain elasticity of the material's Lame parameters, and the global
estimate ``eta = sqrt(sum eta_K^2)``. Why recovery and not a residual estimator on
virtual-node copies: the recovery runs on the simulation mesh as it is, so it averages across
the faces where copies are glued and never across a cut (the duplicated nodes keep the two
sides apart), and the fragment quadrature restricts every integral to the material; a residual
estimator would need the traction jumps on the material part of every face of every cut copy
(polygons, not mesh faces) and constants that depend on the fragment shapes, which nothing
bounds. Projection and estimate use the fragment rule of degree ``2 p``
(:func:`~cutfem.fem.quadrature.material_quadrature`, exact for the mass matrix and the
estimate's integrand); the projection's mass matrix has the ``min_fraction`` floor so that a
sliver copy does not make it singular, the estimate integrates the true material.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import SolverError
from .problem import DEFAULT_MIN_FRACTION
from .quadrature import material_quadrature, shape_functions

#: Stress components recovered for a symmetric stress (upper triangle, row-major).
_SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2))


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
        ``"zz-l2"`` (Zienkiewicz-Zhu, L2-projected stress).
    """

    element: np.ndarray
    eta: float
    energy_norm: float
    method: str = "zz-l2"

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


def _block_pcg(A: sp.csr_matrix, B: np.ndarray, rtol: float = 1e-10,
               maxiter: int = 2000) -> np.ndarray:
    """Jacobi-preconditioned CG on every column of ``B`` at once (A symmetric positive
    definite); raises SolverError if a column does not converge."""
    d = A.diagonal()
    if np.any(~(d > 0)):
        raise SolverError("recovery: the projection's mass matrix has a non-positive diagonal")
    X = np.zeros_like(B)
    R = B.copy()
    Z = R / d[:, None]
    P = Z.copy()
    rz = np.einsum("ij,ij->j", R, Z)
    bnorm = np.maximum(np.linalg.norm(B, axis=0), 1e-300)
    for _ in range(maxiter):
        if np.all(np.linalg.norm(R, axis=0) <= rtol * bnorm):
            return X
        AP = A @ P
        alpha = rz / np.maximum(np.einsum("ij,ij->j", P, AP), 1e-300)
        X += alpha * P
        R -= alpha * AP
        Z = R / d[:, None]
        rz_new = np.einsum("ij,ij->j", R, Z)
        P = Z + (rz_new / np.maximum(rz, 1e-300)) * P
        rz = rz_new
    raise SolverError(f"recovery: CG on the mass matrix did not reach {rtol:g} in {maxiter} "
                      "iterations")


def _projection(disc, q, values: np.ndarray) -> np.ndarray:
    """Coefficients of the L2 projection of point values (nq, k) onto the continuous scalar
    space of ``disc``, with the quadrature ``q``: (n_scalar, k)."""
    phi, _ = shape_functions(disc.order, q.X)                          # (nq, nloc)
    wphi = q.w[:, None] * phi
    elements, starts = np.unique(q.element, return_index=True)        # q is sorted
    Me = np.add.reduceat(wphi[:, :, None] * phi[:, None, :], starts, axis=0)
    be = np.add.reduceat(wphi[:, :, None] * values[:, None, :], starts, axis=0)
    dofs = disc.element_dofs[elements]                                 # (ne, nloc)
    n, m = disc.n_scalar, disc.nloc
    M = sp.csr_matrix((Me.ravel(), (np.repeat(dofs, m, axis=1).ravel(),
                                    np.tile(dofs, (1, m)).ravel())), shape=(n, n))
    rhs = np.stack([np.bincount(dofs.ravel(), weights=be[:, :, k].ravel(), minlength=n)
                    for k in range(values.shape[1])], axis=1)
    return _block_pcg(M, rhs)


def estimate_error(problem, u: np.ndarray,
                   min_fraction: float = DEFAULT_MIN_FRACTION) -> ErrorEstimate:
    """Zienkiewicz-Zhu estimate of the energy-norm error of ``u`` on every copy.

    Parameters
    ----------
    problem : Problem
        The solved problem (its embedded mesh, discretization and material).
    u : ndarray (n_dofs,)
        Its displacement.
    min_fraction : float
        Floor of the projection's mass matrix (as the stiffness's); the estimate itself
        integrates the true material.

    Returns
    -------
    ErrorEstimate
    """
    emb, disc, mat = problem.emb, problem.disc, problem.material
    degree = 2 * disc.order                      # the mass matrix and the estimate: exact
    exact = material_quadrature(emb, degree, 0.0)
    floor = material_quadrature(emb, degree, min_fraction)
    comps = _SYM if mat.linear else tuple((i, j) for i in range(3) for j in range(3))
    sig_floor = _stress(problem, floor, u)
    coef = _projection(disc, floor, np.stack([sig_floor[:, i, j] for i, j in comps], axis=1))
    phi, _ = shape_functions(disc.order, exact.X)
    at = np.einsum("qa,qak->qk", phi, coef[disc.element_dofs[exact.element]])
    rec = np.zeros((len(exact.w), 3, 3))
    for k, (i, j) in enumerate(comps):
        rec[:, i, j] = at[:, k]
        if mat.linear and i != j:
            rec[:, j, i] = at[:, k]
    sig = _stress(problem, exact, u)
    norm2 = _compliance(mat.lam, mat.mu)
    eta2 = np.bincount(exact.element, weights=exact.w * norm2(rec - sig),
                       minlength=emb.n_elements)
    energy = float(np.sum(exact.w * norm2(sig)))
    eta_k = np.sqrt(np.maximum(eta2, 0.0))
    return ErrorEstimate(element=eta_k, eta=float(np.sqrt(np.sum(eta_k**2))),
                         energy_norm=float(np.sqrt(max(energy, 0.0))))


__all__ = ["ErrorEstimate", "estimate_error"]
