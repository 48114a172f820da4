"""Translation of a validated scene (:class:`~cutfem.scene.specs.SceneSpec`) into the public
calls a Python user makes: the mesh, the cutting surfaces, the regions and a
:class:`~cutfem.fem.Problem` with only the effects that the scene names. Nothing here computes
physics; errors of the library are re-raised as :class:`~cutfem.errors.SceneError` with the
scene file and the key path that led to them.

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

from ..errors import CutfemError, ResourceError, SceneError
from ..fem import Problem, as_region, make_material
from ..fem.planar import planar
from .diagnose import region_text
from .footprint import require_box_scene, require_scene
from .specs import CutSpec, RegionSpec, SceneSpec, SpringLoad, scene_to_dict

#: Names of every effect a scene can build, in the order ``summary.json`` lists them.
EFFECTS = ("elasticity", "dirichlet", "gravity", "traction", "point_load", "spring", "bending",
           "mass", "newton", "cut", "carve", "progressive_cut", "probe", "blade", "fracture",
           "error_estimate", "refinement")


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
    """The uncut mesh of ``[mesh]``: a ``skfem.MeshTet``, or a ``skfem.MeshTri`` for a 2D
    scene (one with a ``[planar]`` section), after the estimate of the whole run has been
    checked against the available memory (ResourceError)."""
    from ..box_meshes import box_mesh
    from ..mesh_input import read_mesh

    m = spec.mesh
    key = "mesh.box" if m.box is not None else "mesh.file"
    try:
        if m.box is not None:
            b = m.box
            require_box_scene(spec)            # before generating: a refusal in milliseconds
            mesh = box_mesh(b.size, b.cells, b.pattern, origin=b.origin, perturb=b.perturb,
                            seed=b.seed)
        else:
            mesh = read_mesh(m.file, orient=m.orient)
            require_scene(spec, mesh.p.shape[1], mesh.t.shape[1], mesh.p.shape[0])
    except (SceneError, ResourceError):
        raise
    except CutfemError as exc:
        raise SceneError(f"{spec.source}: {key}: {exc}") from None
    dim = mesh.p.shape[0]
    if (dim == 2) != (spec.planar is not None):
        need = "a [planar] section (the 2D model)" if dim == 2 else "no [planar] section"
        raise SceneError(f"{spec.source}: {key}: a {dim}D mesh needs {need}")
    return mesh


def cut_surface(spec: SceneSpec, index: int, bounds: tuple[np.ndarray, np.ndarray]
                ) -> tuple[np.ndarray, np.ndarray]:
    """Points (k, 3) and triangles (t, 3) of ``[[cut]]`` number ``index``.

    ``bounds`` (lo, hi) of the mesh sizes a plane without ``size`` so that it crosses the whole
    mesh. Raises SceneError naming the key when a surface file cannot be read or is malformed.
    A 2D scene's cut is ``(points (k, 2), segments (s, 2))``.
    """
    from ..cutting.soup import as_triangle_soup
    from ..examples import plane_square

    c: CutSpec = spec.cut[index]
    where = f"{spec.source}: cut[{index}]"
    if spec.planar is not None:
        return _cut_segments(c, where)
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


def _cut_segments(c: CutSpec, where: str) -> tuple[np.ndarray, np.ndarray]:
    """The segment soup of a 2D scene's cut (inline, or the line cells of a file)."""
    from ..cutting.segments import as_segment_soup, polyline
    from ..errors import MeshError
    from ..mesh_input import read_meshio

    if c.polyline is not None:
        return as_segment_soup(polyline(np.asarray(c.polyline.points, float),
                                        closed=c.polyline.closed), where=where)
    if c.segments is not None:
        return as_segment_soup((np.asarray(c.segments.points, float),
                                np.asarray(c.segments.segments, np.int64)), where=where)
    try:
        m = read_meshio(c.surface, "polyline")
    except MeshError as exc:
        raise SceneError(f"{where}.surface: {exc}") from None
    return as_segment_soup(m, where=f"{where}.surface")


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
    """Mean edge length of a ``skfem.MeshTet`` (or of a ``skfem.MeshTri``)."""
    p = mesh.p
    e = mesh.edges if p.shape[0] == 3 else mesh.facets
    return float(np.mean(np.linalg.norm(p[:, e[1]] - p[:, e[0]], axis=0)))


def region_for(region: RegionSpec, mean_edge: float, bounds) -> object:
    """The :mod:`cutfem.fem.regions` region of a scene region (the same dictionary form).

    The scene's ``tolerance`` is a fraction of the mean edge length; the fem regions take
    tolerances relative to the largest extent of the mesh, so it is converted here.
    """
    lo, hi = (np.asarray(b, float) for b in bounds)
    scale = max(float(np.max(hi - lo)), 1e-300)
    form = {k: v for k, v in scene_to_dict(region).items() if k != "tolerance"}
    return as_region({**form, "tol": region.tolerance * mean_edge / scale})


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
    if spec.planar is not None:
        # a membrane has no stiffness against wrinkling: Newton takes the projected tangent
        material = planar(material, spec.planar.model,
                          projected=spec.planar.model == "membrane")
        kwargs["thickness"] = spec.planar.thickness
    prob = Problem(emb, material, order=d.order, integration=d.integration, **kwargs)
    log.add("elasticity")
    if spec.planar is not None and spec.planar.bending is not None:
        prob.add_bending(spec.planar.bending)
        log.add("bending")
    h = mean_edge_length(emb.base_mesh)
    bounds = prob.bounds
    for i, bc in enumerate(spec.boundary):
        comps = [("x", "y", "z").index(c) for c in bc.components]
        try:
            prob.add_dirichlet(region_for(bc.region, h, bounds), bc.displacement,
                               components=comps)
        except CutfemError:
            raise SceneError(f"{src}: boundary[{i}].region: the {region_text(bc.region)} "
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
                raise SceneError(f"{key}.region: the {region_text(load.region)} selects no "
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
    except CutfemError as exc:
        raise SceneError(f"{src}: [[load]]: {exc}") from None
    return prob


def _add_spring(prob: Problem, emb, load: SpringLoad, key: str) -> None:
    _check_inside(emb, [load.a], f"{key}.a")
    _check_inside(emb, [load.b], f"{key}.b")
    a = np.asarray([load.a], float)
    b = np.asarray([load.b], float)
    L = load.rest_length
    if L is None:
        L = float(np.linalg.norm(a - b))
    prob.add_spring(a, b, load.stiffness, rest_length=L)


def _check_inside(emb, points: Sequence, key: str) -> None:
    try:
        emb.locate(points)
    except CutfemError:
        raise SceneError(f"{key}: {list(points[0])} lies outside the mesh") from None


# --------------------------------------------------------------------------- blades and fracture


def build_blades(spec: SceneSpec, log: BuildLog) -> list:
    """The :class:`~cutfem.cutting.blade.Blade` of every ``[[blade]]``."""
    from ..cutting.blade import Blade

    blades = [Blade(edge=b.edge, velocity=b.velocity, path=b.path, start=b.start, stop=b.stop,
                    stitch=b.stitch, name=f"blade[{i}]") for i, b in enumerate(spec.blade)]
    if blades:
        log.add("blade", len(blades))
    return blades


def build_fracture(spec: SceneSpec, emb, log: BuildLog):
    """The :class:`~cutfem.fem.fracture.Fracture` of ``[fracture]`` (None without one) and the
    mesh with its initial cracks cut in; returns ``(fracture, emb, seed steps)``."""
    from ..fem.fracture import Fracture

    f = spec.fracture
    if f is None:
        return None, emb, []
    fr = Fracture(strength=f.strength, criterion=f.criterion, toughness=f.toughness,
                  max_cracks_per_step=f.max_cracks_per_step,
                  max_initiations_per_step=f.max_initiations_per_step, direction=f.direction)
    log.add("fracture")
    seeds = []
    for i, c in enumerate(f.initial):
        box = None if c.box is None else (c.box.min, c.box.max)
        try:
            emb, rec = fr.seed(emb, c.point, c.normal, box=box)
        except CutfemError as exc:
            raise SceneError(f"{spec.source}: fracture.initial[{i}]: {exc}") from None
        if not rec.events:
            raise SceneError(f"{spec.source}: fracture.initial[{i}]: the plane crosses no "
                             "tetrahedron (in the box)")
        seeds.append(rec)
    return fr, emb, seeds
