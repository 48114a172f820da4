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
from .quadrature import fragment_quadrature, segment_rule
from .regions import mesh_bounds, select_segments, select_triangles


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
        self.k3 = np.repeat(k, len(d0) // max(1, len(k)))        # k per component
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
        g = component_vector(self.acceleration, disc.components, "gravity: acceleration")
        rho = material.density if self.density is None else float(self.density)
        q = fragment_quadrature(emb, disc.order)                   # exact for N (degree order)
        return LoadTerm("gravity", disc.load_vector(q, rho * g))


@dataclass
class Traction:
    """Dead traction (force per rest area) on material-surface triangles.

    ``t(x) = traction + gradient @ x`` on the triangles whose centroid lies in ``region`` (and
    whose outward normal is ``normal``, if given). On a 2D mesh the surface is the material
    boundary's segments (``triangles`` then holds segment indices), and the force per rest area
    acts over the segment's length times the thickness.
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
        if hasattr(surface, "segments"):
            return select_segments(surface, self.region, self.normal, bounds=bounds)
        return select_triangles(surface, self.region, self.normal, bounds=bounds)

    def compile(self, disc: Discretization, emb, material) -> Term:
        surface = emb.material_surface()
        ids = self.select(surface, mesh_bounds(emb.mesh.p.T))
        m = disc.components
        t0 = component_vector(self.traction, m, "traction")
        G = None
        if self.gradient is not None:
            G = np.asarray(self.gradient, float)
            if G.size != m * disc.dim:
                raise InputError(f"traction: gradient must have shape ({m}, {disc.dim}), got "
                                 f"{G.shape}")
            G = G.reshape(m, disc.dim)
        return LoadTerm("traction", boundary_load(disc, surface, ids, t0, G))


def component_vector(values, m: int, what: str) -> np.ndarray:
    """A vector of ``m`` components (a 3D vector with zero z is accepted on a plate)."""
    v = np.asarray(values, dtype=float).ravel()
    if v.size == 3 and m == 2 and v[2] == 0:
        v = v[:2]
    if v.size != m:
        raise InputError(f"{what} must have {m} components, got {v.size}")
    return v


def boundary_load(disc: Discretization, surface, ids, t0, G=None) -> np.ndarray:
    """Load vector of the traction ``t0 + G x`` over the material surface's triangles ``ids``
    (3D) or its boundary segments ``ids`` (2D)."""
    if hasattr(surface, "segments"):
        return segment_load(disc, surface, ids, t0, G)
    return surface_load(disc, surface, ids, t0, G)


def segment_load(disc: Discretization, boundary, seg_ids, t0, G=None) -> np.ndarray:
    """Load vector of the traction ``t0 + G x`` over material-boundary segments (2D), times
    the thickness of the discretization."""
    s, ws = segment_rule(4)
    pts = np.asarray(boundary.points, float)
    seg = np.asarray(boundary.segments)[seg_ids]
    a, b = pts[seg[:, 0]], pts[seg[:, 1]]
    length = np.linalg.norm(b - a, axis=1)
    xi = np.column_stack([1 - s, s])                                  # (nq, 2)
    bary = np.einsum("qv,tvk->tqk", xi, np.asarray(boundary.segment_bary)[seg_ids])
    elems = np.repeat(np.asarray(boundary.segment_element)[seg_ids], len(ws))
    w = disc.thickness * (length[:, None] * ws[None, :]).ravel()
    x = np.einsum("qv,tvd->tqd", xi, pts[seg]).reshape(-1, pts.shape[1])
    return _embedded_load(disc, elems, bary.reshape(-1, 3), w, t0, G, x)


def _embedded_load(disc: Discretization, elems, bary, w, t0, G, x) -> np.ndarray:
    """``f[m s + c] = sum_q w_q t_c(x_q) phi_s(q)`` over points embedded by (element, bary),
    with ``t(x) = t0 + G x``."""
    t = np.broadcast_to(t0, (len(x), len(t0))) if G is None else t0 + x @ G.T
    phi, dofs = disc.evaluate(elems, bary)
    f = np.zeros((disc.n_scalar, disc.components))
    for comp in range(disc.components):
        f[:, comp] = np.bincount(dofs.ravel(), weights=(phi * (w * t[:, comp])[:, None]).ravel(),
                                 minlength=disc.n_scalar)
    return f.ravel()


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
    return _embedded_load(disc, elems, bary.reshape(-1, 4), w, t0, G, x)


@dataclass
class PointLoad:
    """Forces at rest points (n, 3) (or one point), located in the mesh."""

    points: np.ndarray
    forces: np.ndarray

    def compile(self, disc: Discretization, emb, material) -> Term:
        pts = np.atleast_2d(np.asarray(self.points, float))
        frc = np.broadcast_to(np.asarray(self.forces, float), (len(pts), disc.components))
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
        d0 = pa - pb
        if d0.shape[1] < disc.components:      # a sheet in space: rest points have z = 0
            d0 = np.column_stack([d0, np.zeros((len(d0), disc.components - d0.shape[1]))])
        d0 = d0.ravel()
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
        r = (self.d0 + self.D @ u).reshape(len(self.k), -1)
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
        blocks = (a[:, None, None] * np.eye(r.shape[1])
                  + (self.k - a)[:, None, None] * rh[:, :, None] * rh[:, None, :])
        if not len(blocks):
            return None
        return (self.D.T @ sp.block_diag(list(blocks), format="csr") @ self.D).tocsr()
