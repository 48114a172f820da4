"""Builders: from the validated scene (:class:`~cutfem.scene.schema.SceneSpec`) to the objects
that are simulated (mesh, cutting surfaces, regions, :class:`~cutfem.fem.Problem` with only the
effects that the scene names).

Every builder records what it built in a :class:`BuildLog`, which ``summary.json`` reports
(``effects``), so that a reader sees what was and what was not simulated: a scene without
``[time]`` never builds a mass matrix, one without gravity never assembles a body force, and so
on. The log counts what was actually constructed (the effect objects added to the problem, the
mass matrices assembled), not what the scene asked for.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from ..errors import CutfemError, SceneError
from ..fem import Box, Plane, Problem, Side, make_material
from ..fem.effects import Spring, Term
from .schema import CutSpec, RegionSpec, SceneSpec, SpringLoad

#: Names of every effect a scene can build, in the order ``summary.json`` lists them.
EFFECTS = ("elasticity", "dirichlet", "gravity", "traction", "point_load", "spring", "mass",
           "newton", "cut", "carve", "progressive_cut", "probe")


@dataclass
class BuildLog:
    """What a run built: effect name -> number of times it was constructed."""

    counts: dict = field(default_factory=dict)

    def add(self, name: str, n: int = 1) -> None:
        """Record that ``name`` was built ``n`` more times."""
        if name not in EFFECTS:
            raise ValueError(f"unknown effect name {name!r}")
        self.counts[name] = self.counts.get(name, 0) + int(n)

    @property
    def built(self) -> list[str]:
        """Names of the effects built at least once, in :data:`EFFECTS` order."""
        return [e for e in EFFECTS if self.counts.get(e, 0) > 0]

    @property
    def not_built(self) -> list[str]:
        """Names of the effects never built."""
        return [e for e in EFFECTS if self.counts.get(e, 0) == 0]

    def as_dict(self) -> dict:
        return {"built": self.built, "not_built": self.not_built,
                "counts": {e: self.counts[e] for e in self.built}}


# --------------------------------------------------------------------------- mesh and cuts


def build_mesh(spec: SceneSpec):
    """The uncut tetrahedral mesh of ``[mesh]`` (a ``skfem.MeshTet``)."""
    from ..box_meshes import box_mesh
    from ..mesh_input import read_mesh

    m = spec.mesh
    try:
        if m.box is not None:
            b = m.box
            return box_mesh(b.size, b.cells, b.pattern, origin=b.origin, perturb=b.perturb,
                            seed=b.seed)
        return read_mesh(m.file)
    except SceneError:
        raise
    except CutfemError as exc:
        key = "mesh.box" if m.box is not None else "mesh.file"
        raise SceneError(f"{spec.source}: {key}: {exc}") from None


def cut_surface(spec: SceneSpec, index: int, bounds: tuple[np.ndarray, np.ndarray]
                ) -> tuple[np.ndarray, np.ndarray]:
    """Points (k, 3) and triangles (t, 3) of ``[[cut]]`` number ``index``.

    ``bounds`` (lo, hi) of the mesh sizes a plane without ``size`` so that it crosses the whole
    mesh. Raises SceneError naming the key when a surface file cannot be read or is malformed.
    """
    from ..cutting.soup import as_triangle_soup
    from ..examples import plane_square

    c: CutSpec = spec.cut[index]
    where = f"{spec.source}: cut[{index}]"
    if c.plane is not None:
        lo, hi = (np.asarray(b, float) for b in bounds)
        half = c.plane.size
        if half is None:
            centre = 0.5 * (lo + hi)
            half = float(np.linalg.norm(hi - lo) + np.linalg.norm(np.subtract(c.plane.point,
                                                                              centre)))
        return plane_square(c.plane.point, c.plane.normal, half)
    if c.triangles is not None:
        return as_triangle_soup((np.asarray(c.triangles.points, float),
                                 np.asarray(c.triangles.triangles, np.int64)), where=where)
    return read_surface(c.surface, where=f"{where}.surface")


def read_surface(path: str | os.PathLike, where: str = "surface"
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle surface file (any format meshio reads) as validated (points, triangles).

    Errors name the scene key ``where``; meshio's own printing is silenced.
    """
    from ..cutting.soup import as_triangle_soup
    from ..errors import MeshError
    from ..mesh_input import read_meshio

    try:
        m = read_meshio(path, "triangle surface")
    except MeshError as exc:
        raise SceneError(f"{where}: {exc}") from None
    if not any(cb.type == "triangle" for cb in m.cells):
        raise SceneError(f"{where}: {path}: has no triangles")
    return as_triangle_soup(m, where=where)


# --------------------------------------------------------------------------- regions


def mean_edge_length(mesh) -> float:
    """Mean edge length of a ``skfem.MeshTet``."""
    p = mesh.p
    e = mesh.edges
    return float(np.mean(np.linalg.norm(p[:, e[1]] - p[:, e[0]], axis=0)))


def region_for(region: RegionSpec, mean_edge: float, bounds) -> object:
    """A :mod:`cutfem.fem.regions` region for a scene region.

    The scene's ``tolerance`` is a fraction of the mean edge length; the fem regions take
    tolerances relative to the largest extent of the mesh, so it is converted here.
    """
    lo, hi = (np.asarray(b, float) for b in bounds)
    scale = max(float(np.max(hi - lo)), 1e-300)
    tol = region.tolerance * mean_edge / scale
    if region.side is not None:
        return Side(region.side, tol=tol)
    if region.box is not None:
        return Box(region.box.min, region.box.max, tol=tol)
    return Plane(region.plane.point, region.plane.normal, tol=tol)


def _region_text(region: RegionSpec) -> str:
    if region.side is not None:
        return f"side {region.side!r}"
    if region.box is not None:
        return f"box {list(region.box.min)} to {list(region.box.max)}"
    return f"plane through {list(region.plane.point)} with normal {list(region.plane.normal)}"


# --------------------------------------------------------------------------- springs


class RestLengthSpring(Spring):
    """Springs with a rest length: energy ``1/2 k (|x(a) - x(b)| - L)^2`` (nonlinear).

    A zero rest length is the linear :class:`~cutfem.fem.effects.Spring`.
    """

    def __init__(self, a, b, stiffness, rest_length):
        super().__init__(a, b, stiffness)
        self.rest_length = rest_length

    def compile(self, disc, emb, material):
        lin = super().compile(disc, emb, material)
        L = np.broadcast_to(np.asarray(self.rest_length, float), (len(lin.k3) // 3,)).copy()
        term = _RestLengthTerm("spring", lin.D, lin.d0, lin.k3[::3], L)
        term.ends = lin.ends
        return term


class _RestLengthTerm(Term):
    """``1/2 sum_j k_j (|r_j| - L_j)^2`` with ``r = d0 + D u``; a positive semidefinite tangent.

    Not a :class:`~cutfem.fem.effects.SpringTerm`: it is nonlinear in ``u``, so a problem with
    it is solved by Newton's method (``Problem.is_linear`` is False).
    """

    is_load = False

    def __init__(self, name, D, d0, k, L):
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
        B = sp.block_diag(list(blocks), format="csr") if len(blocks) else None
        if B is None:
            return None
        return (self.D.T @ B @ self.D).tocsr()


# --------------------------------------------------------------------------- the problem


def build_problem(spec: SceneSpec, emb, log: BuildLog) -> Problem:
    """A :class:`~cutfem.fem.Problem` on ``emb`` with only the effects of the scene.

    Raises
    ------
    SceneError
        Naming the key path when a region selects nothing or a point lies outside the mesh.
    """
    src = spec.source
    mat = spec.material
    d = spec.discretization
    material = make_material(mat.model, lam=mat.lam, mu=mat.mu,
                             density=mat.density if mat.density is not None else 1.0)
    kwargs = {}
    if d.integration == "fragment":
        kwargs["min_fraction"] = d.min_fraction
    prob = Problem(emb, material, order=d.order, integration=d.integration, **kwargs)
    log.add("elasticity")
    h = mean_edge_length(emb.base_mesh)
    bounds = prob.bounds
    for i, bc in enumerate(spec.boundary):
        comps = [("x", "y", "z").index(c) for c in bc.components]
        try:
            prob.add_dirichlet(region_for(bc.region, h, bounds), bc.displacement,
                               components=comps)
        except CutfemError:
            raise SceneError(f"{src}: boundary[{i}].region: the {_region_text(bc.region)} "
                             "selects no nodes of the mesh") from None
        log.add("dirichlet")
    for i, load in enumerate(spec.load):
        key = f"{src}: load[{i}]"
        if load.kind == "gravity":
            prob.add_gravity(load.acceleration)
            log.add("gravity")
        elif load.kind == "traction":
            try:
                prob.add_traction(region_for(load.region, h, bounds), load.traction)
            except CutfemError:
                raise SceneError(f"{key}.region: the {_region_text(load.region)} selects no "
                                 "faces of the material surface") from None
            log.add("traction")
        elif load.kind == "point":
            _check_inside(emb, [load.point], f"{key}.point")
            prob.add_point_load(np.asarray([load.point], float),
                                np.asarray([load.force], float))
            log.add("point_load")
        elif load.kind == "spring":
            _add_spring(prob, emb, load, key)
            log.add("spring")
    try:
        _ = prob.terms                                        # compile (assemble) every term
    except SceneError as exc:
        raise SceneError(f"{src}: {exc}") from None
    return prob


def _add_spring(prob: Problem, emb, load: SpringLoad, key: str) -> None:
    _check_inside(emb, [load.a], f"{key}.a")
    _check_inside(emb, [load.b], f"{key}.b")
    a = np.asarray([load.a], float)
    b = np.asarray([load.b], float)
    L = load.rest_length
    if L is None:
        L = float(np.linalg.norm(a - b))
    if L == 0.0:
        prob.add_spring(a, b, load.stiffness)
    else:
        prob._add(RestLengthSpring(a, b, load.stiffness, L))


def _check_inside(emb, points: Sequence, key: str) -> None:
    try:
        emb.locate(points)
    except CutfemError:
        raise SceneError(f"{key}: {list(points[0])} lies outside the mesh") from None
