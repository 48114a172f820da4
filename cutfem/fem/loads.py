"""External loads and springs of a problem as energy terms: gravity, dead traction, point
loads, springs.

The effect classes (:class:`Gravity`, :class:`Traction`, :class:`PointLoad`, :class:`Spring`)
are data; ``compile(disc, emb, material)`` turns each into a term against a
:class:`~cutfem.fem.assembly.Discretization`: a constant load vector ``f`` (energy ``-s f.u`` at
load factor ``s``), the quadratic energy of zero-rest-length springs, or the nonlinear energy of
springs with a rest length. Each term gives ``energy(u, s)``, ``gradient(u, s)`` and
``tangent(u)`` (``None`` for loads, whose tangent is zero). Loads and zero-rest-length springs
are linear in the sense of Newton: a linear material with only these needs a single linear
solve; a spring with a rest length makes the problem nonlinear.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from skfem.quadrature import get_quadrature
from skfem.refdom import RefTri

from ..errors import InputError
from .assembly import Discretization
from .quadrature import fragment_quadrature
from .regions import mesh_bounds, select_triangles


class Term:
    """A compiled energy term."""

    name = "term"

    def energy(self, u: np.ndarray, s: float = 1.0) -> float:
        raise NotImplementedError  # pragma: no cover

    def gradient(self, u: np.ndarray, s: float = 1.0) -> np.ndarray:
        raise NotImplementedError  # pragma: no cover

    def tangent(self, u: np.ndarray) -> sp.spmatrix | None:
        return None


class LoadTerm(Term):
    """Dead load with load vector ``f``: energy ``-s f.u``."""

    def __init__(self, name: str, f: np.ndarray):
        self.name = name
        self.f = np.asarray(f, dtype=float)
        if not np.all(np.isfinite(self.f)):
            raise InputError(f"{name}: load vector is not finite")

    def energy(self, u, s=1.0):
        return -s * float(self.f @ u)

    def gradient(self, u, s=1.0):
        return -s * self.f


class SpringTerm(Term):
    """Zero-rest-length springs: ``1/2 sum_j k_j |x(p_j) - x(q_j)|^2``, x = X + u."""

    def __init__(self, name: str, D: sp.csr_matrix, d0: np.ndarray, k: np.ndarray):
        self.name = name
        self.D = D.tocsr()
        self.d0 = d0
        self.k3 = np.repeat(k, 3)
        self.K = (self.D.T @ sp.diags(self.k3) @ self.D).tocsr()

    def energy(self, u, s=1.0):
        r = self.d0 + self.D @ u
        return 0.5 * float(np.dot(self.k3 * r, r))

    def gradient(self, u, s=1.0):
        return self.D.T @ (self.k3 * (self.d0 + self.D @ u))

    def tangent(self, u):
        return self.K


# --------------------------------------------------------------------------------------------
# specifications (data) -> compiled terms

@dataclass
class Gravity:
    """Body force ``density * acceleration`` over the material (fragment quadrature)."""

    acceleration: Sequence[float]
    density: float | None = None

    def compile(self, disc: Discretization, emb, material) -> Term:
        g = np.asarray(self.acceleration, dtype=float).reshape(3)
        rho = material.density if self.density is None else float(self.density)
        q = fragment_quadrature(emb, disc.order)                   # exact for N (degree order)
        return LoadTerm("gravity", disc.load_vector(q, rho * g))


@dataclass
class Traction:
    """Dead traction (force per rest area) on material-surface triangles.

    ``t(x) = traction + gradient @ x`` on the triangles whose centroid lies in ``region`` (and
    whose outward normal is ``normal``, if given).
    """

    region: object
    traction: Sequence[float]
    gradient: Sequence[Sequence[float]] | None = None
    normal: Sequence[float] | None = None
    triangles: np.ndarray | None = field(default=None, repr=False)

    def select(self, surface, bounds) -> np.ndarray:
        """The selected triangles of ``surface`` (``triangles`` when already selected)."""
        if self.triangles is not None:
            return np.asarray(self.triangles)
        return select_triangles(surface, self.region, self.normal, bounds=bounds)

    def compile(self, disc: Discretization, emb, material) -> Term:
        surface = emb.material_surface()
        tri_ids = self.select(surface, mesh_bounds(emb.mesh.p.T))
        t0 = np.asarray(self.traction, dtype=float).reshape(3)
        G = None if self.gradient is None else np.asarray(self.gradient, float).reshape(3, 3)
        return LoadTerm("traction", surface_load(disc, surface, tri_ids, t0, G))


def surface_load(disc: Discretization, surface, tri_ids, t0, G=None) -> np.ndarray:
    """Load vector of the traction ``t0 + G x`` over the given material-surface triangles."""
    Xr, wr = get_quadrature(RefTri, 4)                    # (2, nq), sums to 1/2
    xi = np.vstack([1 - Xr[0] - Xr[1], Xr[0], Xr[1]]).T   # (nq, 3) triangle barycentric
    pts = np.asarray(surface.points, float)
    tri = np.asarray(surface.triangles)[tri_ids]
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)            # 2 * area
    bary = np.einsum("qv,tvk->tqk", xi, np.asarray(surface.triangle_bary)[tri_ids])  # (m,nq,4)
    elems = np.repeat(np.asarray(surface.triangle_element)[tri_ids], len(wr))
    w = (area2[:, None] * wr[None, :]).ravel()
    x = np.einsum("qv,tvd->tqd", xi, pts[tri]).reshape(-1, 3)
    t = np.broadcast_to(t0, x.shape) if G is None else t0 + x @ G.T
    phi, dofs = disc.evaluate(elems, bary.reshape(-1, 4))
    f = np.zeros((disc.n_scalar, 3))
    for comp in range(3):
        f[:, comp] = np.bincount(dofs.ravel(), weights=(phi * (w * t[:, comp])[:, None]).ravel(),
                                 minlength=disc.n_scalar)
    return f.ravel()


@dataclass
class PointLoad:
    """Forces at rest points (n, 3) (or one point), located in the mesh."""

    points: np.ndarray
    forces: np.ndarray

    def compile(self, disc: Discretization, emb, material) -> Term:
        pts = np.atleast_2d(np.asarray(self.points, float))
        frc = np.broadcast_to(np.asarray(self.forces, float), pts.shape)
        el, bary = emb.locate(pts)
        D = disc.point_operator(el, bary)
        return LoadTerm("point", D.T @ frc.ravel())


@dataclass
class Spring:
    """Springs between pairs of rest points ``a[j]`` and ``b[j]``.

    Energy ``1/2 k_j (|x(a_j) - x(b_j)| - L_j)^2`` with ``x = X + u``. With ``rest_length = 0``
    (the default) it is ``1/2 k_j |x(a_j) - x(b_j)|^2``, quadratic in ``u``; any positive rest
    length makes the term nonlinear (solved by Newton).
    """

    a: np.ndarray
    b: np.ndarray
    stiffness: float | Sequence[float]
    rest_length: float | Sequence[float] = 0.0

    def located(self, emb):
        pa = np.atleast_2d(np.asarray(self.a, float))
        pb = np.atleast_2d(np.asarray(self.b, float))
        if pa.shape != pb.shape:
            raise InputError("spring: the two point sets differ in shape")
        ea, ba = emb.locate(pa)
        eb, bb = emb.locate(pb)
        return pa, pb, ea, ba, eb, bb

    def compile(self, disc: Discretization, emb, material) -> Term:
        pa, pb, ea, ba, eb, bb = self.located(emb)
        k = np.broadcast_to(np.asarray(self.stiffness, float), (len(pa),)).copy()
        if np.any(~(k >= 0)):
            raise InputError("spring: stiffness must be >= 0")
        L = np.broadcast_to(np.asarray(self.rest_length, float), (len(pa),)).copy()
        if np.any(~(L >= 0)) or not np.all(np.isfinite(L)):
            raise InputError("spring: rest_length must be finite and >= 0")
        D = disc.point_operator(ea, ba) - disc.point_operator(eb, bb)
        d0 = (pa - pb).ravel()
        if np.any(L > 0):
            return RestLengthSpringTerm("spring", D, d0, k, L)
        return SpringTerm("spring", D, d0, k)


class RestLengthSpringTerm(Term):
    """``1/2 sum_j k_j (|r_j| - L_j)^2`` with ``r = d0 + D u``; a positive semidefinite tangent.

    Not a :class:`SpringTerm`: it is nonlinear in ``u``, so a problem with it is solved by
    Newton's method (``Problem.is_linear`` is False).
    """

    def __init__(self, name: str, D: sp.csr_matrix, d0: np.ndarray, k: np.ndarray,
                 L: np.ndarray):
        self.name = name
        self.D = D.tocsr()
        self.d0 = np.asarray(d0, float)
        self.k = np.asarray(k, float)
        self.L = np.asarray(L, float)

    def _r(self, u):
        r = (self.d0 + self.D @ u).reshape(-1, 3)
        n = np.linalg.norm(r, axis=1)
        return r, n

    def energy(self, u, s=1.0):
        _, n = self._r(u)
        return 0.5 * float(np.sum(self.k * (n - self.L) ** 2))

    def gradient(self, u, s=1.0):
        r, n = self._r(u)
        safe = np.maximum(n, 1e-300)
        f = (self.k * (n - self.L) / safe)[:, None] * r
        f[n == 0] = 0.0
        return self.D.T @ f.ravel()

    def tangent(self, u):
        r, n = self._r(u)
        safe = np.maximum(n, 1e-300)
        rh = r / safe[:, None]
        a = self.k * np.maximum(1.0 - self.L / safe, 0.0)          # clamp: positive semidefinite
        blocks = (a[:, None, None] * np.eye(3)
                  + (self.k - a)[:, None, None] * rh[:, :, None] * rh[:, None, :])
        if not len(blocks):
            return None
        return (self.D.T @ sp.block_diag(list(blocks), format="csr") @ self.D).tocsr()
