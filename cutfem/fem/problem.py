"""The static elasticity problem on an embedded mesh: material, effects, constraints, solve.

Example
-------
>>> import cutfem
>>> from cutfem.fem import Problem, NeoHookean
>>> emb = cutfem.EmbeddedMesh(cutfem.box_mesh((10, 1, 1), (20, 2, 2)))
>>> prob = Problem(emb, NeoHookean.from_E_nu(1e3, 0.3), order=2)
>>> prob.add_dirichlet("x-")
>>> prob.add_traction({"side": "x+"}, traction=(0, -1.0, 0))
>>> res = prob.solve(load_steps=2)                                    # doctest: +SKIP
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import CutfemError, CutfemWarning, SingularSystemError, SolverError
from .assembly import Discretization, ElasticAssembler, Evaluation
from .bending import Bending
from .dirichlet import DirichletCondition, combine, holdings, material_touching
from .footprint import building_problem
from .loads import Gravity, LoadTerm, PointLoad, Spring, SpringTerm, Traction, boundary_load
from .materials import Material
from .newton import NewtonStats
from .pieces import check_support, near_null_space, piece_labels
from .planar import check_model
from .quadrature import fragment_quadrature, shape_functions, stiffness_quadrature
from .regions import mesh_bounds
from .stepping import DofPartition, LoadSteps, free_block_size
from .transfer import transfer_dofs

#: Default floor of the integrated volume of a copy, as a fraction of its tetrahedron's volume.
DEFAULT_MIN_FRACTION = 1e-3


@dataclass
class StaticResult:
    """Outcome of :meth:`Problem.solve`.

    Attributes
    ----------
    u : ndarray (n_dofs,)
        Displacement DOFs (interleaved x, y, z per scalar DOF).
    displacement : ndarray (n_nodes, components)
        Displacement of the mesh nodes (3 components; 2 for a plate in its plane).
    converged : bool
    residuals : list[float]
        Residual norm (free DOFs) at every Newton iterate of every load step.
    steps : list[NewtonStats]
        Per load step: residuals, line-search step lengths, linear iterations, reference norm.
    iterations : int
        Total Newton iterations (linear solves, for a linear problem: 1).
    linear_iterations : list[int]
        Krylov iterations of every linear solve.
    timings : dict
        Seconds per stage (:func:`cutfem.fem.stepping.solver_timings`): assembly, amg_setup,
        factorization, solve, line_search, setup, total.
    dropped_pieces : list[int]
        Pieces without support that were fixed at zero (``free_pieces="drop"``).
    energy : float
        Total potential energy at the solution.
    """

    u: np.ndarray
    displacement: np.ndarray
    converged: bool
    residuals: list
    steps: list
    iterations: int
    linear_iterations: list
    timings: dict
    dropped_pieces: list = field(default_factory=list)
    energy: float = float("nan")
    reactions: np.ndarray | None = None


def _idle_text(idle: list[int]) -> str:
    """The clause of a message that names the Dirichlet conditions holding no material."""
    if not idle:
        return ""
    many = len(idle) > 1
    return (f"; dirichlet condition{'s' if many else ''} {', '.join(map(str, idle))} "
            f"hold{'' if many else 's'} no material (no copy whose material reaches the "
            "region has a DOF in it)")


class Problem:
    """Static elasticity on an :class:`~cutfem.EmbeddedMesh`.

    Parameters
    ----------
    emb : EmbeddedMesh
    material : Material
        :class:`LinearElastic`, :class:`StVenantKirchhoff` or :class:`NeoHookean`.
    order : 1 or 2
        Vector P1 or P2 elements.
    integration : ``"element"`` or ``"fragment"``
        Every copy integrates its whole tetrahedron, or only its material.
    min_fraction : float
        Fragment integration: the integrated volume of a copy is at least this fraction of its
        tetrahedron's volume (default 1e-3; see docs/solver.md).
    chunk : int, optional
        Elements per batch of the element kernels.
    thickness : float
        A 2D mesh is a plate or a sheet of this thickness; its material is then a 2D model,
        ``cutfem.fem.planar(material, "plane-stress" | "plane-strain" | "membrane")``.
    """

    def __init__(self, emb, material: Material, order: int = 1, integration: str = "element",
                 min_fraction: float = DEFAULT_MIN_FRACTION, chunk: int | None = None,
                 thickness: float = 1.0):
        t0 = time.perf_counter()
        if not isinstance(material, Material):
            raise CutfemError(f"material must be a cutfem.fem Material, got {type(material)}")
        components = check_model(material, emb.mesh.p.shape[0], thickness)
        if not (0.0 <= min_fraction <= 1.0):
            raise CutfemError(f"min_fraction must lie in [0, 1], got {min_fraction}")
        self.emb = emb
        self.material = material
        self.order = int(order)
        self.integration = integration
        self.min_fraction = float(min_fraction)
        self.thickness = float(thickness)
        with building_problem(emb.n_nodes, emb.n_elements, self.order):
            self.disc = Discretization(emb.mesh, self.order, components, self.thickness)
            self.quad = stiffness_quadrature(emb, self.order, integration, self.min_fraction)
            self.elastic = ElasticAssembler(self.disc, material, self.quad, chunk=chunk)
        self.bounds = mesh_bounds(emb.mesh.p.T)
        self.dirichlet: list[DirichletCondition] = []
        self.effects: list = []
        self._terms = None
        self._surface = None
        self._touching = None
        self.setup_time = time.perf_counter() - t0

    # ---------------------------------------------------------------- specification
    @property
    def n_dofs(self) -> int:
        return self.disc.n_dofs

    @property
    def surface(self):
        """The material surface of the embedded mesh (cached)."""
        if self._surface is None:
            self._surface = self.emb.material_surface()
        return self._surface

    def add_dirichlet(self, region, value: Sequence[float] = (0.0, 0.0, 0.0),
                      gradient: Sequence[Sequence[float]] | None = None,
                      components: Sequence[int] | None = None) -> DirichletCondition:
        """Prescribe ``u = value + gradient @ x`` on the DOFs in ``region``.

        ``region``: a Region, ``"x-"``-style side, or dict (``{"box": ...}``, ``{"plane": ...}``,
        ``{"side": ...}``; see :mod:`cutfem.fem.regions`). A region that selects no DOF raises
        :class:`~cutfem.errors.RegionError` immediately.
        """
        cond = DirichletCondition(region, value, gradient, components)
        cond.resolve(self.disc.doflocs, self.bounds,          # fail early on empty selections
                     n_components=self.disc.components)
        self.dirichlet.append(cond)
        return cond

    def add_gravity(self, acceleration: Sequence[float], density: float | None = None) -> Gravity:
        """Body force ``density * acceleration`` over the material (default material density)."""
        return self._add(Gravity(acceleration, density))

    def add_traction(self, region, traction: Sequence[float],
                     gradient: Sequence[Sequence[float]] | None = None,
                     normal: Sequence[float] | None = None) -> Traction:
        """Dead traction ``traction + gradient @ x`` (force per rest area) on the surface
        triangles whose centroid is in ``region`` (and outward normal ``normal`` if given)."""
        tr = Traction(region, traction, gradient, normal)
        tr.triangles = tr.select(self.surface, self.bounds)
        return self._add(tr)

    def add_point_load(self, points, forces) -> PointLoad:
        """Forces (n, components) at rest points (n, dim)."""
        return self._add(PointLoad(points, forces))

    def add_spring(self, a, b, stiffness: float | Sequence[float],
                   rest_length: float | Sequence[float] = 0.0) -> Spring:
        """Springs of ``stiffness`` between rest points ``a[j]`` and ``b[j]``.

        Energy ``1/2 k (|x(a) - x(b)| - rest_length)^2``. A zero rest length (the default) is
        quadratic in the displacement (a linear problem stays one linear solve); a positive one
        is nonlinear (Newton). ``rest_length`` may be one value or one per spring.
        """
        return self._add(Spring(a, b, stiffness, rest_length))

    def add_bending(self, stiffness: float | None = None) -> Bending:
        """Bending stiffness ``D`` of a P1 membrane sheet (:mod:`cutfem.fem.bending`)."""
        return self._add(Bending(stiffness))

    def _add(self, eff):
        self.effects.append(eff)
        self._terms = None
        return eff

    # ---------------------------------------------------------------- compiled terms
    @property
    def terms(self) -> list:
        """Compiled effect terms (in the order added)."""
        if self._terms is None:
            self._terms = [eff.compile(self.disc, self.emb, self.material)
                           for eff in self.effects]
        return self._terms

    def evaluation(self, u: np.ndarray, s: float = 1.0, tangent: bool = False) -> Evaluation:
        """Total energy and gradient at ``u`` (load factor ``s``) with their round-off
        scales, and optionally the tangent; ``energy = inf`` at an inadmissible state."""
        ev = self.elastic.evaluate(u, tangent=tangent)
        if not np.isfinite(ev.energy):
            return ev
        unorm = float(np.linalg.norm(u))
        for term in self.terms:
            e, g = term.energy(u, s), term.gradient(u, s)
            gnorm = float(np.linalg.norm(g))
            ev.energy += e
            ev.gradient = ev.gradient + g
            # |f.u| <= |f| |u| bounds the magnitudes the load's energy sums
            ev.energy_scale += max(abs(e), gnorm * unorm)
            ev.gradient_scale += gnorm
            if tangent:
                Kt = term.tangent(u)
                if Kt is not None:
                    ev.tangent = ev.tangent + Kt
        if tangent and not ev.tangent.has_sorted_indices:
            ev.tangent.sort_indices()
        return ev

    def evaluate(self, u: np.ndarray, s: float = 1.0, tangent: bool = True):
        """Total energy, gradient and (optionally) tangent at ``u``, load factor ``s``.

        Raises
        ------
        SolverError
            At an inadmissible state (det F <= 0 somewhere for Neo-Hookean).
        """
        ev = self.evaluation(u, s, tangent=tangent)
        if not np.isfinite(ev.energy):
            raise SolverError("elastic energy or internal force is not finite "
                              "(inverted elements?)")
        return ev.energy, ev.gradient, ev.tangent

    def tangent(self, u: np.ndarray, s: float = 1.0) -> sp.csr_matrix:
        """The tangent matrix at ``u`` alone (what ``evaluate`` gives as K, without E and g)."""
        K = self.elastic.tangent(u)
        for term in self.terms:
            Kt = term.tangent(u)
            if Kt is not None:
                K = K + Kt
        if not K.has_sorted_indices:
            K.sort_indices()
        return K

    def energy(self, u: np.ndarray, s: float = 1.0) -> float:
        """Total potential energy (``inf`` if det F <= 0 for Neo-Hookean)."""
        E = self.elastic.energy(u)
        if not np.isfinite(E):
            return np.inf
        return E + sum(t.energy(u, s) for t in self.terms)

    def load_vector(self, s: float = 1.0) -> np.ndarray:
        """Sum of the dead load vectors at load factor ``s``."""
        f = np.zeros(self.n_dofs)
        for t in self.terms:
            if isinstance(t, LoadTerm):
                f += s * t.f
        return f

    def load_norm(self, s: float, free: np.ndarray) -> float:
        return float(np.linalg.norm(self.load_vector(s)[free]))

    @property
    def is_linear(self) -> bool:
        """Linear material and only linear / quadratic effects: one linear solve."""
        return self.material.linear and all(
            isinstance(t, (LoadTerm, SpringTerm)) for t in self.terms)

    def constraints(self) -> tuple[np.ndarray, np.ndarray]:
        """Constrained vector DOFs and their values (at load factor 1)."""
        if not self.dirichlet:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        return combine(self.dirichlet, self.disc.doflocs, self.bounds, self._material_touching(),
                       self.disc.components)

    def _material_touching(self):
        """:func:`~cutfem.fem.dirichlet.material_touching` of this problem (computed once)."""
        if self._touching is None:
            self._touching = (material_touching(self.emb, self.disc, self.bounds),)
        return self._touching[0]

    def dirichlet_holdings(self) -> list[dict[int, int]]:
        """Per Dirichlet condition (in the order added): piece -> vector DOFs of it held.

        An empty dict marks a condition that holds no material (see
        :func:`cutfem.fem.dirichlet.holdings`).
        """
        if not self.dirichlet:
            return []
        labels = piece_labels(self.emb)
        dof_piece = np.full(self.disc.n_scalar, -1, dtype=np.int64)
        dof_piece[self.disc.element_dofs.ravel()] = np.repeat(labels,
                                                              self.disc.element_dofs.shape[1])
        return holdings(self.dirichlet, self.disc.doflocs, self.bounds,
                        self._material_touching(), dof_piece, self.disc.components)

    def idle_dirichlet(self) -> list[int]:
        """Indices of the Dirichlet conditions that hold no material."""
        return [i for i, held in enumerate(self.dirichlet_holdings()) if not held]

    def support(self, fixed: np.ndarray | None = None):
        """The support check of the pieces (see :func:`cutfem.fem.pieces.check_support`)."""
        if fixed is None:
            fixed, _ = self.constraints()
        labels = piece_labels(self.emb)
        springs = []
        for eff in self.effects:
            if isinstance(eff, Spring):
                pa, pb, ea, _, eb, _ = eff.located(self.emb)
                k = np.broadcast_to(np.asarray(eff.stiffness, float), (len(pa),))
                springs.append((pa, labels[ea], pb, labels[eb], k))
        return check_support(labels, self.disc.element_dofs, self.disc.doflocs, fixed, springs,
                             self.disc.components)

    # ---------------------------------------------------------------- measurements
    def surface_average(self, u: np.ndarray, region, component: int = 1,
                        normal: Sequence[float] | None = None) -> float:
        """Area-weighted mean of displacement ``component`` over surface triangles in a region
        (length-weighted over boundary segments in 2D).

        This is the quantity work-conjugate to a uniform traction on those triangles.
        """
        t0 = np.zeros(self.disc.components)
        t0[component] = 1.0
        ids = Traction(region, t0, normal=normal).select(self.surface, self.bounds)
        f = boundary_load(self.disc, self.surface, ids, t0)
        return float(f @ u) / float(f.sum())

    def node_positions(self, u: np.ndarray) -> np.ndarray:
        """Deformed positions of the mesh nodes, (n_nodes, components)."""
        return self.disc.node_positions(u)

    # ---------------------------------------------------------------- solve
    def partition(self, free_pieces: str = "error") -> DofPartition:
        """Constrained and free DOFs of a static solve, after the support check of the pieces.

        ``free_pieces="error"`` raises :class:`~cutfem.errors.SingularSystemError` naming the
        pieces whose rigid motions the constraints do not remove (and the Dirichlet conditions
        that hold no material); ``"drop"`` fixes them at zero and lists them in
        ``dropped_pieces``. A Dirichlet condition that holds no material in a well-posed
        problem gives a :class:`~cutfem.errors.CutfemWarning`.
        """
        fixed, values = self.constraints()
        report = self.support(fixed)
        idle = self.idle_dirichlet()
        dropped = []
        if report.unsupported:
            if free_pieces == "error":
                raise SingularSystemError(report.message() + _idle_text(idle),
                                          pieces=report.unsupported,
                                          free_modes=report.free_modes, idle_conditions=idle)
            if free_pieces != "drop":
                raise CutfemError(f"free_pieces must be 'error' or 'drop', got {free_pieces!r}")
            dropped = list(report.unsupported)
            nodes = np.flatnonzero(np.isin(report.dof_piece, dropped))
            m = self.disc.components
            extra = (m * nodes[:, None] + np.arange(m)).ravel()
            allv = np.full(self.n_dofs, np.nan)
            allv[fixed] = values
            allv[extra] = 0.0
            fixed = np.flatnonzero(~np.isnan(allv))
            values = allv[fixed]
        is_free = np.ones(self.n_dofs, dtype=bool)
        is_free[fixed] = False
        free = np.flatnonzero(is_free)
        if len(free) == 0:
            raise SolverError("every DOF is constrained")
        if idle:
            warnings.warn(_idle_text(idle).lstrip("; "), CutfemWarning, stacklevel=3)
        return DofPartition(fixed, values, free, self.block_size(is_free), dropped, idle)

    def block_size(self, is_free: np.ndarray) -> int:
        """The AMG block size of a free-DOF mask (:func:`~cutfem.fem.stepping.free_block_size`)."""
        return free_block_size(is_free, self.disc.components)

    def null_space(self, free: np.ndarray) -> np.ndarray:
        """Rigid-body modes restricted to the free DOFs (AMG near-null space)."""
        return near_null_space(self.disc.doflocs, self.disc.components)[free]

    def load_steps(self, n: int = 1, solver: str = "auto", free_pieces: str = "error",
                   rtol: float = 1e-8, max_iterations: int = 30, linear_rtol: float = 1e-8,
                   u0: np.ndarray | None = None, reuse_amg: bool = True) -> LoadSteps:
        """The load steps of a static solve, one :class:`~cutfem.fem.stepping.LoadStep` each.

        The support is checked now; iterating solves step by step (see
        :mod:`cutfem.fem.stepping`). The parameters are those of :meth:`solve` (``n`` is its
        ``load_steps``); a linear problem yields a single step.

        Raises
        ------
        SingularSystemError
            At once, for pieces without support (``free_pieces="error"``).
        ConvergenceError, SolverError
            While iterating; a ConvergenceError names the load step.
        """
        return LoadSteps(self, n, solver=solver, free_pieces=free_pieces, rtol=rtol,
                         max_iterations=max_iterations, linear_rtol=linear_rtol, u0=u0,
                         reuse_amg=reuse_amg)

    def solve(self, load_steps: int = 1, solver: str = "auto", free_pieces: str = "error",
              rtol: float = 1e-8, max_iterations: int = 30, linear_rtol: float = 1e-8,
              u0: np.ndarray | None = None, reuse_amg: bool = True) -> StaticResult:
        """Static equilibrium: every step of :meth:`load_steps`, then the reactions.

        Parameters
        ----------
        load_steps : int
            Loads and prescribed displacements are applied in this many equal increments
            (ignored for a linear problem, which takes one linear solve).
        solver : ``"auto"`` | ``"amg"`` | ``"direct"`` | ``"gmres"`` | ``"minres"`` | ``"cg"``
            ``"auto"``: SuperLU below 10k free DOFs, AMG-preconditioned CG above.
        free_pieces : ``"error"`` | ``"drop"``
            A piece whose rigid motions are not removed by the constraints raises
            SingularSystemError naming it, or is fixed at zero and reported.
        rtol : float
            Newton tolerance on the free residual relative to the load.
        max_iterations : int
            Newton iterations per load step.
        linear_rtol : float
            Relative tolerance of the Krylov solver.
        u0 : ndarray (n_dofs,), optional
            Initial displacement.
        reuse_amg : bool
            Keep the AMG hierarchy across Newton iterations and load steps, rebuilding it only
            when CG needs clearly more iterations than with a fresh one (see
            :class:`~cutfem.fem.linsolve.AMGCache`); False builds one for every solve.

        Raises
        ------
        SingularSystemError, ConvergenceError, SolverError
        """
        t_start = time.perf_counter()
        run = self.load_steps(load_steps, solver=solver, free_pieces=free_pieces, rtol=rtol,
                              max_iterations=max_iterations, linear_rtol=linear_rtol, u0=u0,
                              reuse_amg=reuse_amg)
        steps: list[NewtonStats] = [step.stats for step in run]
        u = run.u
        E, g, _ = self.evaluate(u, 1.0, tangent=False)
        fixed = run.partition.fixed
        reactions = np.zeros(self.n_dofs)
        reactions[fixed] = g[fixed]
        run.timings.total = time.perf_counter() - t_start + self.setup_time
        return StaticResult(u=u, displacement=self.disc.node_displacements(u).copy(),
                            converged=all(st.converged for st in steps),
                            residuals=[r for st in steps for r in st.residuals], steps=steps,
                            iterations=sum(len(st.linear_iterations) for st in steps),
                            linear_iterations=[i for st in steps for i in st.linear_iterations],
                            timings=run.solver_timings, dropped_pieces=run.dropped_pieces,
                            energy=float(E), reactions=reactions)

    def transfer(self, values: np.ndarray, target: Problem) -> np.ndarray:
        """A DOF vector of this problem carried to ``target``, a problem on a mesh cut from
        this one's (see :func:`cutfem.fem.transfer.transfer_dofs`)."""
        if target.order != self.order:
            raise CutfemError(f"transfer: the target problem has order {target.order}, this "
                              f"one {self.order}")
        return transfer_dofs(self.emb, target.emb, values, self.order)

    # ---------------------------------------------------------------- mass
    def lumped_mass(self, density: float | None = None) -> np.ndarray:
        """Lumped mass per vector DOF from the material volume.

        P1: row sums of the consistent mass over the material (``density * V / 4`` per node of
        an uncut element). P2: HRZ lumping (the consistent diagonal scaled to the fragment mass),
        positive by construction.
        """
        rho = self.material.density if density is None else float(density)
        d = self.disc
        if self.order == 1:
            q = fragment_quadrature(self.emb, 1)
            return d.load_vector(q, np.full((len(q.w), d.components), rho))
        q = fragment_quadrature(self.emb, 5)

        phi, _ = shape_functions(2, q.X)
        diag = np.zeros((d.n_elements, d.nloc))
        np.add.at(diag, q.element, q.w[:, None] * phi**2)
        vol = d.thickness * np.bincount(q.element, weights=q.w, minlength=d.n_elements)
        tot = diag.sum(axis=1)
        scale = np.where(tot > 0, rho * vol / np.maximum(tot, 1e-300), 0.0)
        me = diag * scale[:, None]
        m = np.bincount(d.element_dofs.ravel(), weights=me.ravel(), minlength=d.n_scalar)
        return np.repeat(m, d.components)
