"""Bending of a membrane sheet: a quadratic energy of the discrete Laplacian of the positions.

A cloth sheet (a ``"membrane"`` problem, P1) resists folding only through this term. For an
inextensible (isometric) deformation of a flat sheet the Laplacian of the positions is the
mean-curvature normal, ``Delta x = (k1 + k2) n``, and the Kirchhoff plate's bending energy is
``D/2 int (k1 + k2)^2 dA`` (the Gaussian curvature integrates to nothing) with the bending
stiffness ``D = E t^3 / (12 (1 - nu^2))``. The term is the vertex-based quadratic model of
Wardetzky, Bergou, Harmon, Zorin and Grinspun ("Discrete quadratic curvature energies", CAGD
2007; Bergou et al., SGP 2006):

    E = D/2 sum_i |(L x)_i|^2 / M_i,

``L`` the P1 stiffness matrix of the Laplacian of the rest sheet (cotangent weights), ``M_i``
the mixed Voronoi area of node ``i`` (:func:`stiffness_and_areas`), the sum over the *bending
nodes*: nodes not on the boundary of the simulation mesh whose elements are all whole
(material fraction 1). P1 reproduces affine functions, so ``L X = 0`` at the bending nodes of
the flat rest sheet and the energy is ``E = D/2 u^T L^T W L u`` in the displacement: quadratic
(constant Hessian), zero at rest and on every affine map of the rest sheet (rigid motions
included). At a
bending node whose star is symmetric (the box patterns) ``(L x)_i / M_i`` is ``Delta x`` to
O(h^2). Elsewhere (one element along the mesh's free edges and along every cut, where the
discrete Laplacian would see the free edge as a spurious curvature) the sheet bends freely:
a cut ribbon narrower than an element has no bending stiffness.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from .loads import Term


@dataclass
class Bending:
    """The bending term of a membrane sheet (:mod:`cutfem.fem.bending`).

    Parameters
    ----------
    stiffness : float, optional
        Bending stiffness ``D`` (moment per unit length per unit curvature); default ``E t^3 /
        (12 (1 - nu^2))`` from the material and the problem's thickness.
    """

    stiffness: float | None = None

    def compile(self, disc, emb, material) -> QuadraticTerm:
        if getattr(material, "model", None) != "membrane" or disc.order != 1:
            raise InputError("bending is a term of P1 membrane sheets (planar model "
                             "'membrane', order 1)")
        D = plate_stiffness(material, disc.thickness) if self.stiffness is None \
            else float(self.stiffness)
        if not (np.isfinite(D) and D >= 0):
            raise InputError(f"bending stiffness must be finite and >= 0, got {D!r}")
        Q = D * laplacian_energy_matrix(emb.mesh.p.T, emb.mesh.t.T, emb.material_fraction)
        return QuadraticTerm("bending", sp.kron(Q, sp.eye(disc.components), format="csr"))


def plate_stiffness(material, thickness: float) -> float:
    """``D = E t^3 / (12 (1 - nu^2))`` of the material's 3D Lame constants."""
    lam, mu = material.lam, material.mu
    E, nu = mu * (3 * lam + 2 * mu) / (lam + mu), lam / (2 * (lam + mu))
    return float(E * thickness**3 / (12 * (1 - nu**2)))


def stiffness_and_areas(rest: np.ndarray, tris: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray]:
    """P1 Laplacian stiffness ``L`` (cotangent weights) and the mixed Voronoi areas ``M`` of
    the nodes (Meyer, Desbrun, Schroeder and Barr, "Discrete differential-geometry operators for
    triangulated 2-manifolds", 2003: a node's share of a non-obtuse triangle is its Voronoi
    region, of an obtuse one half the area at the obtuse corner and a quarter elsewhere), with
    which ``(L x)_i / M_i`` is the Laplacian to O(h^2) at nodes of symmetric stars."""
    x = rest[tris]                                                   # (m, 3, 2)
    e = np.roll(x, -1, axis=1) - np.roll(x, 1, axis=1)               # edge opposite corner k
    area = 0.5 * np.abs(e[:, 0, 0] * e[:, 1, 1] - e[:, 0, 1] * e[:, 1, 0])
    Ke = np.einsum("mkd,mld->mkl", e, e) / (4 * area)[:, None, None]
    rows = np.repeat(tris, 3, axis=1).ravel()
    cols = np.tile(tris, (1, 3)).ravel()
    n = len(rest)
    L = sp.csr_matrix((Ke.ravel(), (rows, cols)), shape=(n, n))
    sq = np.einsum("mkd,mkd->mk", e, e)                              # |edge opposite k|^2
    cot = -np.einsum("mkd,mld->mkl", e, e)[:, [1, 2, 0], [2, 0, 1]] / (2 * area)[:, None]
    # cot[:, k] is the cotangent of the angle at corner k (between the edges next to it)
    voronoi = (np.roll(sq, -1, axis=1) * np.roll(cot, -1, axis=1)
               + np.roll(sq, 1, axis=1) * np.roll(cot, 1, axis=1)) / 8
    obtuse = cot < 0
    share = np.where(obtuse.any(axis=1)[:, None],
                     np.where(obtuse, 0.5, 0.25) * area[:, None], voronoi)
    M = np.bincount(tris.ravel(), weights=share.ravel(), minlength=n)
    return L, M


def bending_nodes(tris: np.ndarray, fraction: np.ndarray, n_nodes: int) -> np.ndarray:
    """Mask of the nodes not on a boundary edge (an edge of one element) whose elements are
    all whole."""
    a, b = tris.ravel(), np.roll(tris, -1, axis=1).ravel()
    key = np.minimum(a, b).astype(np.int64) * n_nodes + np.maximum(a, b)
    uniq, count = np.unique(key, return_counts=True)
    ok = np.ones(n_nodes, dtype=bool)
    edge = uniq[count == 1]
    ok[edge // n_nodes] = ok[edge % n_nodes] = False
    ok[tris[fraction < 1.0].ravel()] = False
    return ok


def laplacian_energy_matrix(rest: np.ndarray, tris: np.ndarray, fraction: np.ndarray
                            ) -> sp.csr_matrix:
    """``Q = L^T W L`` (n_nodes x n_nodes), ``W = diag(1 / M_i)`` on the bending nodes, so that
    ``E = 1/2 x^T Q x`` per unit bending stiffness for one coordinate of the positions (the
    rows of ``L`` that enter involve whole elements only)."""
    L, M = stiffness_and_areas(rest, tris)
    mask = bending_nodes(tris, fraction, len(rest))
    w = np.where(mask, 1.0 / np.where(mask, M, 1.0), 0.0)
    return (L.T @ sp.diags(w) @ L).tocsr()


class QuadraticTerm(Term):
    """``E = 1/2 u^T Q u`` of the displacement (``Q`` symmetric positive semidefinite)."""

    def __init__(self, name: str, Q: sp.csr_matrix):
        self.name = name
        self.Q = Q.tocsr()

    def energy(self, u, s=1.0):
        return 0.5 * float(u @ (self.Q @ u))

    def gradient(self, u, s=1.0):
        return self.Q @ u

    def tangent(self, u):
        return self.Q


__all__ = ["Bending", "QuadraticTerm", "bending_nodes", "laplacian_energy_matrix",
           "plate_stiffness", "stiffness_and_areas"]
