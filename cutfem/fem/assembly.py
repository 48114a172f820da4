"""Vectorized assembly of hyperelastic energy, internal force and tangent on the embedded mesh.

The degrees of freedom are scikit-fem's for ``ElementVector(ElementTetP1/P2)`` (or
``ElementTriP1/P2`` on a triangle mesh): scalar DOFs are the mesh nodes (then, for P2, the
edges, ``n_nodes + mesh.t2e``; ``mesh.t2f`` for triangles), and vector DOF ``m s + c`` is
component ``c`` of scalar DOF ``s``, ``m`` the number of components (3; 2 for a plate in its
plane; 3 for a membrane on a triangle mesh); local vector DOF ``m a + c`` of an element is
component ``c`` of its local scalar function ``a``.

Element kernels run on batches of quadrature points in chunks of elements; element matrices are
scattered into a CSR pattern built once from the connectivity (:class:`CSRPattern`), so the
pattern never changes between Newton iterations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import skfem

from ..errors import SolverError
from ..resources import building, format_count
from .materials import Deformation, Material
from .quadrature import QuadratureSet, element_geometry, shape_functions


class Discretization:
    """DOF numbering of vector P1 or P2 on a (possibly duplicated-node) tetrahedral or triangle
    mesh.

    Parameters
    ----------
    mesh : skfem.MeshTet or skfem.MeshTri
    order : 1 or 2
    components : int, optional
        Displacement components per scalar DOF: the mesh's dimension by default; 3 on a
        triangle mesh for a membrane (a sheet moving in space).
    thickness : float
        The 2D problems are plates and sheets of this thickness: every integral over the rest
        mesh (energy, loads, mass) is multiplied by it (1 in 3D).

    Attributes
    ----------
    element_dofs : ndarray (n_el, nloc)
        Scalar DOFs of every element (scikit-fem's numbering).
    vector_dofs : ndarray (n_el, m nloc)
        Vector DOFs of every element (``m = components``).
    doflocs : ndarray (n_scalar, dim)
        Rest location of every scalar DOF.
    n_dofs : int
        ``m * n_scalar``.
    """

    def __init__(self, mesh: skfem.MeshTet, order: int = 1, components: int | None = None,
                 thickness: float = 1.0):
        if order not in (1, 2):
            raise SolverError(f"order must be 1 or 2, got {order}")
        if not (np.isfinite(thickness) and thickness > 0):
            raise SolverError(f"thickness must be positive and finite, got {thickness}")
        self.thickness = float(thickness)
        self.mesh = mesh
        self.order = order
        self.dim = mesh.p.shape[0]
        self.components = self.dim if components is None else int(components)
        if self.components < self.dim or self.components > 3:
            raise SolverError(f"{self.components} displacement components on a "
                              f"{self.dim}D mesh")
        self.n_nodes = mesh.p.shape[1]
        t = mesh.t.T.astype(np.int64)
        p = mesh.p.T
        if order == 1:
            self.element_dofs = t
            self.doflocs = p.copy()
        else:
            # the P2 edge DOFs: scikit-fem's edges of a tetrahedral mesh, facets of a 2D one
            edges, t2e = (mesh.edges, mesh.t2e) if self.dim == 3 else (mesh.facets, mesh.t2f)
            edges = edges.T
            self.element_dofs = np.hstack([t, self.n_nodes + t2e.T.astype(np.int64)])
            self.doflocs = np.vstack([p, 0.5 * (p[edges[:, 0]] + p[edges[:, 1]])])
        self.n_elements = t.shape[0]
        self.nloc = self.element_dofs.shape[1]
        self.n_scalar = self.doflocs.shape[0]
        m = self.components
        self.n_dofs = m * self.n_scalar
        self.vector_dofs = (m * self.element_dofs[:, :, None] + np.arange(m)).reshape(
            self.n_elements, -1)
        self.x0, self.J, vol = element_geometry(mesh)
        self.volume = np.abs(vol)
        self.Jinv = np.linalg.inv(self.J)
        self._pattern = None

    @property
    def pattern(self) -> CSRPattern:
        """The CSR pattern of the stiffness matrix (built on first use, then cached)."""
        if self._pattern is None:
            with building(f"the stiffness pattern of {format_count(self.n_elements)} elements"):
                self._pattern = CSRPattern(self.element_dofs, self.n_scalar, self.components)
        return self._pattern

    def node_displacements(self, u: np.ndarray) -> np.ndarray:
        """Displacements of the mesh nodes, shape (n_nodes, components)."""
        return np.asarray(u).reshape(-1, self.components)[: self.n_nodes]

    def node_positions(self, u: np.ndarray) -> np.ndarray:
        """Deformed positions of the mesh nodes, (n_nodes, components): a sheet's rest
        positions (two coordinates) get z = 0."""
        p = self.mesh.p.T
        rest = np.zeros((len(p), self.components))
        rest[:, : p.shape[1]] = p
        return rest + self.node_displacements(u)

    def evaluate(self, elements: np.ndarray, bary: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shape functions at points given by (element, barycentric coordinates (n, dim + 1)).

        Returns
        -------
        phi : ndarray (n, nloc)
        dofs : ndarray (n, nloc)
            Scalar DOFs the values refer to.
        """
        elements = np.asarray(elements, dtype=np.int64)
        bary = np.asarray(bary, dtype=float).reshape(-1, self.dim + 1)
        phi, _ = shape_functions(self.order, bary[:, 1:])
        return phi, self.element_dofs[elements]

    def point_operator(self, elements: np.ndarray, bary: np.ndarray) -> sp.csr_matrix:
        """Sparse (m n, n_dofs) matrix giving the displacement at n embedded points."""
        phi, dofs = self.evaluate(elements, bary)
        n, m = len(phi), self.components
        rows = (m * np.arange(n)[:, None, None] + np.arange(m)[None, None, :]).repeat(
            self.nloc, axis=1)
        cols = m * dofs[:, :, None] + np.arange(m)[None, None, :]
        vals = np.repeat(phi[:, :, None], m, axis=2)
        return sp.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())),
                             shape=(m * n, self.n_dofs))

    def physical_gradients(self, quad: QuadratureSet) -> np.ndarray:
        """Gradients of the scalar shape functions at the points of ``quad``: (nq, nloc, dim)."""
        _, dref = shape_functions(self.order, quad.X)              # (nq, nloc, 3)
        return np.einsum("qar,qrj->qaj", dref, self.Jinv[quad.element])

    def load_vector(self, quad: QuadratureSet, density: np.ndarray) -> np.ndarray:
        """``f[m s + c] = t sum_q w_q density_c(q) phi_s(X_q)`` for a force density (nq, m)
        (``t`` the thickness)."""
        phi, _ = shape_functions(self.order, quad.X)                # (nq, nloc)
        dofs = self.element_dofs[quad.element]                      # (nq, nloc)
        m = self.components
        f = np.zeros((self.n_scalar, m))
        wphi = (self.thickness * quad.w[:, None] * phi).ravel()
        for c in range(m):
            dens = np.repeat(np.broadcast_to(density, (len(quad.w), m))[:, c], self.nloc)
            f[:, c] = np.bincount(dofs.ravel(), weights=wphi * dens, minlength=self.n_scalar)
        return f.ravel()


class CSRPattern:
    """The sparsity pattern of element matrices and a map from element entries into it.

    Built once from the element DOFs (so explicit zeros are kept and the pattern never
    changes). ``assemble(values)`` turns element matrices (n_el, k, k) into a CSR matrix.
    """

    def __init__(self, element_dofs: np.ndarray, n_scalar: int, block: int = 3):
        # scalar (node-level) pattern first, then expanded to b x b blocks (b components):
        # b^2 times fewer keys to sort
        ne, m = element_dofs.shape
        b = int(block)
        k = b * m
        n = b * n_scalar
        self.n, self.k, self.ne = n, k, ne
        srow = np.repeat(element_dofs, m, axis=1).ravel().astype(np.int64)
        scol = np.tile(element_dofs, (1, m)).ravel().astype(np.int64)
        uniq, spos = np.unique(srow * n_scalar + scol, return_inverse=True)
        r, c = uniq // n_scalar, uniq % n_scalar
        sptr = np.searchsorted(r, np.arange(n_scalar + 1))
        deg = np.diff(sptr)
        self.nnz = b * b * len(uniq)
        # vector CSR: row b s + i holds columns b t + k (t in row s, sorted), k = 0..b-1
        indptr = np.empty(n + 1, dtype=np.int64)
        indptr[:-1] = (b * b * sptr[:-1, None] + b * deg[:, None] * np.arange(b)).ravel()
        indptr[-1] = self.nnz
        rank = np.arange(len(uniq)) - sptr[r]                      # position of t in row s
        # indices: for each scalar entry (s, t) and i, k: at indptr[b s + i] + b rank + k
        ii = np.arange(b)
        loc = (indptr[:-1].reshape(-1, b)[r][:, :, None] + b * rank[:, None, None]
               + ii[None, None, :])                                # (nnz_s, i, k)
        indices = np.empty(self.nnz, dtype=np.int64)
        indices[loc.ravel()] = (b * c[:, None, None] + ii[None, None, :]).repeat(b, axis=1
                                                                            ).ravel()
        dtype = np.int32 if self.nnz < 2**31 - 1 else np.int64
        # element entry (a, i, b', k) -> loc[spos(a, b'), i, k]
        #   = b^2 sptr[s] + b rank + b deg[s] i + k, s = element_dofs[a] (written in place)
        base = (b * b * sptr[r] + b * rank).astype(dtype)
        pos = np.empty((ne, m, b, m, b), dtype=dtype)
        pos[...] = base[spos.reshape(ne, m, m)][:, :, None, :, None]
        stride = (b * deg).astype(dtype)[element_dofs]              # (ne, a)
        for i in range(1, b):
            pos[:, :, i] += (i * stride)[:, :, None, None]
        pos += ii.astype(dtype)
        self.pos = pos.reshape(ne, k * k)
        self.indices = indices.astype(np.int32)
        self.indptr = indptr.astype(np.int32) if self.nnz < 2**31 else indptr

    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        """CSR matrix with this pattern and ``data`` (nnz,)."""
        A = sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))
        A.has_sorted_indices = True
        return A

    def accumulator(self) -> _Accumulator:
        """A buffer that collects element matrices chunk by chunk."""
        return _Accumulator(self)


class _Accumulator:
    """Sums element matrices into the data array of a :class:`CSRPattern`."""

    def __init__(self, pattern: CSRPattern):
        self.p = pattern
        self.data = np.zeros(pattern.nnz)

    def add(self, elements, Ke: np.ndarray):
        """Add element matrices ``Ke (len(elements), k, k)``; ``elements`` an index array or
        a slice (contiguous chunks: no copy of the positions)."""
        np.add.at(self.data, self.p.pos[elements].ravel(), Ke.reshape(-1))

    def matrix(self) -> sp.csr_matrix:
        return self.p.matrix(self.data)


@dataclass
class Evaluation:
    """Energy, gradient and (optionally) tangent at one state, with their round-off scales.

    ``energy_scale`` is the sum of the magnitudes of the terms summed into ``energy`` and
    ``gradient_scale`` a bound on the 2-norm of the per-DOF sums of the magnitudes of the terms
    summed into ``gradient`` (one term per quadrature point and local DOF; by Cauchy-Schwarz,
    ``(sum_k |t_k|)^2 <= n sum_k t_k^2`` over the ``n`` points that reach a DOF). A few ulps of
    them are the summation round-off of each (see docs/solver.md).
    """

    energy: float
    gradient: np.ndarray
    tangent: sp.csr_matrix | None = None
    energy_scale: float = 0.0
    gradient_scale: float = 0.0


class ElasticAssembler:
    """Energy, internal force and tangent of a hyperelastic material.

    The material is evaluated on the displacement gradient ``H = grad u`` (not on
    ``F = I + H``, which rounds away the digits of a small ``H``), formed from the
    displacements relative to each element's first node so that a rigid translation adds no
    rounding to it.

    Parameters
    ----------
    disc : Discretization
    material : Material
    quad : QuadratureSet
        Quadrature of the elastic energy (whole elements or fragments, see quadrature.py).
    chunk : int
        Elements per batch of the element kernels.
    """

    def __init__(self, disc: Discretization, material: Material, quad: QuadratureSet,
                 chunk: int | None = None):
        self.disc = disc
        self.material = material
        # a plate or sheet: the energy per unit area is the thickness times the density's
        self.quad = quad if disc.thickness == 1.0 else quad.scaled(
            np.full(disc.n_elements, disc.thickness))
        self.dN = disc.physical_gradients(quad)                     # (nq, nloc, 3)
        self.starts = quad.starts
        nq_per = max(1, len(quad.w) // max(1, disc.n_elements))
        self.chunk = chunk or max(64, 2000 // (nq_per * max(1, disc.nloc // 4)))
        self._K_linear = None
        # quadrature points contributing to each vector DOF: the Cauchy-Schwarz factor of
        # gradient_scale, per point and local DOF
        nq_el = np.diff(quad.starts)
        count = np.bincount(disc.vector_dofs.ravel(),
                            weights=np.repeat(nq_el, disc.vector_dofs.shape[1]).astype(float),
                            minlength=disc.n_dofs)
        self._point_count = count[disc.vector_dofs[quad.element]]        # (nq, 3 nloc)

    def displacement_gradient(self, u: np.ndarray) -> np.ndarray:
        """``H = grad u`` at every quadrature point, (nq, components, dim)."""
        d = self.disc
        return np.concatenate([df.H for *_, df in self._deformations(u)] or
                              [np.zeros((0, d.components, d.dim))])

    def deformation(self, u: np.ndarray) -> Deformation:
        """The deformation (:class:`~cutfem.fem.materials.Deformation`, or the 2D model's) at
        every quadrature point."""
        return self.material.kinematics(self.displacement_gradient(u))

    def deformation_gradient(self, u: np.ndarray) -> np.ndarray:
        """F at every quadrature point, (nq, components, dim)."""
        return self.deformation(u).F

    def _chunks(self):
        ne = self.disc.n_elements
        for e0 in range(0, ne, self.chunk):
            e1 = min(ne, e0 + self.chunk)
            q0, q1 = self.starts[e0], self.starts[e1]
            if q1 > q0:
                yield e0, e1, q0, q1

    def energy(self, u: np.ndarray) -> float:
        """Elastic energy (``inf`` if det F <= 0 for a material that needs J > 0)."""
        total = 0.0
        for _e0, _e1, q0, q1, d in self._deformations(u):
            total += float(np.dot(self.quad.w[q0:q1], self.material.energy(d)))
        return total

    def element_energies(self, u: np.ndarray) -> np.ndarray:
        """Elastic energy of every element (``inf`` where det F <= 0 for a material that
        needs J > 0)."""
        out = np.zeros(self.disc.n_elements)
        for e0, e1, q0, q1, d in self._deformations(u):
            out[e0:e1] = self._reduce(self.quad.w[q0:q1] * self.material.energy(d), e0, e1, q0)
        return out

    def evaluate(self, u: np.ndarray, tangent: bool = False) -> Evaluation:
        """Energy, gradient (n_dofs,), their round-off scales and optionally the tangent.

        An inadmissible state (det F <= 0 somewhere for a material that needs J > 0) gives
        ``energy = inf`` and no gradient, so that a line search can reject it.

        Raises
        ------
        SolverError
            If a result is not finite at an admissible state.
        """
        d = self.disc
        mat = self.material
        grad = np.zeros(d.n_dofs)
        acc = self._tangent_accumulator() if tangent else None
        energy = 0.0
        energy_abs = 0.0
        grad_sq = 0.0
        for e0, e1, q0, q1, df in self._deformations(u):
            w = self.quad.w[q0:q1]
            wpsi = w * mat.energy(df)
            if mat.needs_positive_J and not np.all(df.J > 0):
                return Evaluation(np.inf, np.full(d.n_dofs, np.nan))
            energy += float(wpsi.sum())
            energy_abs += float(np.abs(wpsi).sum())
            P = mat.stress(df)
            fq = w[:, None, None] * np.matmul(self.dN[q0:q1], P.transpose(0, 2, 1))
            fq2 = fq.reshape(len(w), -1)
            grad_sq += float(np.sum(self._point_count[q0:q1] * fq2 * fq2))
            red = self._reduce(fq, e0, e1, q0).reshape(e1 - e0, -1)         # (ne, 3 nloc)
            # scatter-add into grad (a bincount of minlength n_dofs per chunk would cost
            # O(n_dofs) per chunk: quadratic in the mesh size)
            np.add.at(grad, d.vector_dofs[e0:e1].ravel(), red.ravel())
            if acc is not None:
                self._add_tangent(acc, df, e0, e1, q0, q1)
        if not np.isfinite(energy) or not np.all(np.isfinite(grad)):
            raise SolverError("elastic energy or internal force is not finite "
                              "(inverted elements?)")
        return Evaluation(energy, grad, self._tangent_matrix(acc) if tangent else None,
                          energy_abs, float(np.sqrt(grad_sq)))

    def assemble(self, u: np.ndarray, tangent: bool = True
                 ) -> tuple[float, np.ndarray, sp.csr_matrix | None]:
        """Energy, gradient (n_dofs,) and (optionally) the tangent matrix at ``u``.

        Raises
        ------
        SolverError
            If det F <= 0 somewhere (Neo-Hookean) or a result is not finite.
        """
        ev = self.evaluate(u, tangent=tangent)
        if not np.isfinite(ev.energy):
            raise SolverError("elastic energy or internal force is not finite "
                              "(inverted elements?)")
        return ev.energy, ev.gradient, ev.tangent

    def tangent(self, u: np.ndarray) -> sp.csr_matrix:
        """The tangent matrix at ``u`` alone (no energy, no gradient).

        Newton evaluates the gradient first and asks for this only when the iterate has not
        converged, so the converged iterate costs no tangent.
        """
        acc = self._tangent_accumulator()
        if acc is not None:
            for e0, e1, q0, q1, d in self._deformations(u):
                self._add_tangent(acc, d, e0, e1, q0, q1)
        return self._tangent_matrix(acc)

    def _deformations(self, u: np.ndarray):
        """Per chunk of elements: ``(e0, e1, q0, q1, deformation at the chunk's points)``."""
        U = np.asarray(u).reshape(-1, self.disc.components)
        kinematics = self.material.kinematics
        for e0, e1, q0, q1 in self._chunks():
            Uq = U[self.disc.element_dofs[self.quad.element[q0:q1]]]      # (nq, nloc, m)
            # relative to the first node: the shape-function gradients sum to zero, and the
            # differences are exact for nearby values, so a translation adds no rounding
            Uq = Uq - Uq[:, :1]
            # batched matmul, not einsum: 4-5 times faster on these 3x3 / 4x3 batches
            yield e0, e1, q0, q1, kinematics(np.matmul(Uq.transpose(0, 2, 1), self.dN[q0:q1]))

    def _tangent_accumulator(self):
        """A fresh accumulator, or None when a linear material's matrix is kept."""
        if self.material.linear and self._K_linear is not None:
            return None
        return self.disc.pattern.accumulator()

    def _add_tangent(self, acc, d: Deformation, e0: int, e1: int, q0: int, q1: int) -> None:
        mat, nloc, m = self.material, self.disc.nloc, self.disc.components
        dN, w = self.dN[q0:q1], self.quad.w[q0:q1]
        # a material with its own point-last kernel (the generic one only moves the axis)
        if type(mat).tangent_matrices_last is not Material.tangent_matrices_last:
            Kq = mat.tangent_matrices_last(d, dN, w).reshape(-1, len(w)).T
        else:
            Kq = mat.tangent_matrices(d, dN, w)                    # (nq, nloc, m, nloc, m)
        Ke = self._reduce(Kq.reshape(len(w), m * nloc, m * nloc), e0, e1, q0)
        acc.add(slice(e0, e1), Ke)

    def _tangent_matrix(self, acc) -> sp.csr_matrix:
        if acc is None:
            return self._K_linear
        K = acc.matrix()
        if not np.all(np.isfinite(K.data)):
            raise SolverError("tangent matrix is not finite")
        if self.material.linear:
            self._K_linear = K
        return K

    def _reduce(self, vals: np.ndarray, e0: int, e1: int, q0: int) -> np.ndarray:
        """Sum per-point values over the points of each element in [e0, e1)."""
        s = self.starts[e0:e1 + 1] - q0
        if len(vals) == e1 - e0:
            return vals
        out = np.zeros((e1 - e0,) + vals.shape[1:])
        has = s[1:] > s[:-1]
        out[has] = np.add.reduceat(vals, s[:-1][has], axis=0)
        return out
