"""The scene file's schema: every section and key, their cross checks, and loading a scene.

:data:`SCENE_SCHEMA` is a tree of :mod:`cutfem.scene.validator` types that says, for every
section and key, its type, whether it is required, its default, its allowed values and its
range; the values it produces are the dataclasses of :mod:`cutfem.scene.specs`. The vocabulary
comes from the layers that use it, so there is one source of truth: material names and the
conversions between E, nu and the Lame parameters from :mod:`cutfem.fem.materials`, the
fragment floor from :data:`cutfem.fem.DEFAULT_MIN_FRACTION`, the region kinds and sides from
:mod:`cutfem.fem.regions`, the closedness test of a carve surface from
:func:`cutfem.cutting.soup.check_closed`. Errors are :class:`~cutfem.errors.SceneError` naming
the file and the key path (array indices count from 0), for example::

    scene.toml: load[1].acceleration: expected 3 numbers, got 2

Public API: :func:`load_scene`, :func:`validate_scene_dict`; the spec classes and
:func:`~cutfem.scene.specs.scene_to_dict` are those of :mod:`cutfem.scene.specs` (``cutfem.scene``
exports both). The format is documented key by key in ``docs/scene.md``.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..box_meshes import PATTERNS, PATTERNS_2D
from ..cutting.soup import check_closed
from ..errors import SceneError, SurfaceError
from ..fem.materials import MATERIALS, LinearElastic, lame_from_E_nu
from ..fem.problem import DEFAULT_MIN_FRACTION
from ..fem.regions import REGION_KINDS, SIDES
from .dimensions import check_dimensions
from .schema2d import PLANAR, POLYLINE, SEGMENTS, check_planar_carve, finish_box_mesh
from .schema_cuts import BLADE, FRACTURE, finish_box_region
from .specs import (
    AdaptSpec,
    BoundarySpec,
    BoxMeshSpec,
    BoxRegionSpec,
    CutSpec,
    DiscretizationSpec,
    GravityLoad,
    MaterialSpec,
    MeshSpec,
    OutputSpec,
    PlaneCutSpec,
    PlaneRegionSpec,
    PointLoadSpec,
    ProbeSpec,
    RegionSpec,
    SceneSpec,
    SolverSpec,
    SpringLoad,
    TimeSpec,
    TractionLoad,
    TrianglesSpec,
)
from .validator import (
    Boolean,
    Context,
    FilePath,
    Integer,
    Key,
    List,
    Number,
    String,
    Table,
    Tables,
    Tagged,
    check_document,
    check_indices,
    join_path,
    read_toml,
    vec3,
    vector,
)

__all__ = [
    "MODELS", "MODEL_ALIASES", "OUTPUT_FIELDS", "SCENE_SCHEMA", "SIDES", "Key", "Table", "Tables",
    "Tagged", "load_scene", "validate_scene_dict",
]


def _finish_mesh(v: dict, path: str, ctx: Context) -> dict:
    if v["orient"] and v["box"] is not None:
        ctx.error(join_path(path, "orient"), "only applies to mesh.file (a generated box has "
                  "no inverted tetrahedra)")
    return v


def _finish_material(v: dict, path: str, ctx: Context) -> dict:
    young = v["E"] is not None or v["nu"] is not None
    lame = v["lam"] is not None or v["mu"] is not None
    if young and lame:
        return ctx.error(path, "give either E and nu or lam and mu, not both")
    if not young and not lame:
        return ctx.error(path, "missing elastic constants: give E and nu, or lam and mu")
    pair = ("E", "nu") if young else ("lam", "mu")
    for a, b in (pair, pair[::-1]):
        if v[a] is None:
            return ctx.error(join_path(path, a), f"missing required key (given {b})")
    if young:
        v["lam"], v["mu"] = lame_from_E_nu(v["E"], v["nu"])
        v["parameters"] = "E-nu"
        return v
    lam, mu = v["lam"], v["mu"]
    if 3 * lam + 2 * mu <= 0:
        return ctx.error(join_path(path, "lam"), f"the bulk modulus lam + 2 mu / 3 must be "
                         f"positive, got lam = {lam:g}, mu = {mu:g}")
    lame = LinearElastic(lam=lam, mu=mu)              # fem's conversion (checked just above)
    v["E"], v["nu"] = lame.E, lame.nu
    v["parameters"] = "lame"
    return v


def _finish_discretization(v: dict, path: str, ctx: Context) -> dict:
    if v["integration"] == "fragment" and v["min_fraction"] is None:
        v["min_fraction"] = DEFAULT_MIN_FRACTION
    elif v["integration"] == "element" and v["min_fraction"] is not None:
        ctx.error(join_path(path, "min_fraction"),
                  'only applies to integration = "fragment" (integration is "element")')
    return v


def _finish_triangles(v: dict, path: str, ctx: Context) -> dict:
    return check_indices(v, "triangles", path, ctx)


def _finish_cut(v: dict, path: str, ctx: Context) -> dict:
    if v["carve"]:
        if v["plane"] is not None:
            ctx.error(join_path(path, "carve"), "a plane is not a closed surface; carve needs a "
                      "closed surface (surface or triangles)")
        elif v["triangles"] is not None:
            _check_closed(v["triangles"], join_path(path, "carve"), ctx)
        else:
            check_planar_carve(v, join_path(path, "carve"), ctx)
        if v["time"] is not None:
            ctx.error(join_path(path, "time"), "carving is a meshing step before the simulation; "
                      "a carve cut cannot have a time")
    return v


def _check_closed(tri: TrianglesSpec, path: str, ctx: Context) -> None:
    """The closedness test of the carve itself (:func:`cutfem.cutting.soup.check_closed`)."""
    try:
        check_closed(np.asarray(tri.points, float), np.asarray(tri.triangles, np.int64),
                     where="the triangles")
    except SurfaceError as exc:
        ctx.error(path, str(exc))


def _finish_time(v: dict, path: str, ctx: Context) -> dict:
    if v["dt"] > v["t_end"]:
        ctx.error(join_path(path, "dt"), f"dt = {v['dt']:g} is larger than t_end = {v['t_end']:g}")
    return v


def _finish_scene(v: dict, path: str, ctx: Context) -> dict:
    time, material = v["time"], v["material"]
    check_dimensions(v, ctx)
    for i, _ in enumerate(v["blade"]):
        if time is None:
            ctx.error(f"blade[{i}]", "a blade moves in time: it needs a [time] section "
                      "(dynamics)")
    fr = v["fracture"]
    if fr is not None and fr.criterion == "energy-release-rate" and time is not None:
        ctx.error("fracture.criterion", "energy-release-rate compares static solves of the cut "
                  "and the uncut mesh: it needs a static scene (no [time])")
    for i, cut in enumerate(v["cut"]):
        if cut.time is not None and time is None:
            ctx.error(f"cut[{i}].time", "a cut time needs a [time] section (dynamics)")
        elif cut.time is not None and cut.time > time.t_end:
            ctx.error(f"cut[{i}].time", f"{cut.time:g} is after time.t_end = {time.t_end:g}")
    if time is not None and material.density is None:
        ctx.error("material.density", "missing: dynamics (a [time] section) needs a density")
    for i, load in enumerate(v["load"]):
        if load.kind == "gravity" and material.density is None:
            ctx.error("material.density", f"missing: the gravity load load[{i}] needs a density")
    names = [p.name for p in v["probe"]]
    for i, name in enumerate(names):
        if name in names[:i]:
            ctx.error(f"probe[{i}].name", f"duplicate probe name {name!r}")
    adapt = v["adapt"]
    if adapt is not None:
        if time is not None:
            ctx.error("adapt", "adaptive refinement is for static scenes (no [time] section)")
        if v["fracture"] is not None:
            ctx.error("adapt", "adaptive refinement refines a fixed set of cuts; it cannot be "
                      "combined with [fracture] (cracks that the run makes)")
        if adapt.refinement is None:
            adapt = v["adapt"] = dataclasses.replace(
                adapt, refinement="bisect" if v["mesh"].box is None else "local-layers")
        if adapt.refinement != "bisect" and v["mesh"].box is None:
            ctx.error("adapt.refinement", f"\"{adapt.refinement}\" refines a [mesh] box in "
                      "its x-y plane; a mesh file needs \"bisect\"")
        if adapt.strategy == "fronts" and not any(not c.carve for c in v["cut"]):
            ctx.error("adapt.strategy", "\"fronts\" needs a [[cut]] (its fronts are refined)")
    v["output"] = _finish_output(v["output"], v, ctx)
    return v


def _finish_output(out: OutputSpec, v: dict, ctx: Context) -> OutputSpec:
    dynamic = v["time"] is not None
    if out.p2_output and v["discretization"].order != 2:
        ctx.error("output.p2_output", "needs discretization.order = 2")
    if "velocity" in (out.fields or ()) and not dynamic:
        ctx.error("output.fields", "velocity is only available in dynamics (a [time] section)")
    if out.fields is not None and not out.fields:
        ctx.error("output.fields", "an empty list would write no fields; leave the key out to "
                  "write all of them, or name at least one of " + ", ".join(OUTPUT_FIELDS))
    if "error_estimate" in (out.fields or ()) and dynamic:
        ctx.error("output.fields", "error_estimate is only available in a static scene")
    if out.fields is None:
        # the estimate costs a recovery pass: by default only where [adapt] computes it anyway
        fields = tuple(f for f in OUTPUT_FIELDS if (dynamic or f != "velocity") and (
            f != "error_estimate" or v["adapt"] is not None))
        out = dataclasses.replace(out, fields=fields)
    return out


def _finish_adapt(v: dict, path: str, ctx: Context) -> dict:
    if v["strategy"] == "fronts" and v["target_error"] is not None:
        ctx.error(join_path(path, "target_error"), "needs strategy = \"estimator\"")
    return v



OUTPUT_FIELDS = ("displacement", "velocity", "piece", "parent", "material_fraction", "stress",
                 "von_mises", "strain_energy_density", "error_estimate")


def _model_names() -> tuple[tuple[str, ...], tuple[tuple[str, str], ...]]:
    """Canonical model names (the first name of each class in fem's table) and the aliases."""
    canonical: dict = {}
    for name, cls in MATERIALS.items():
        canonical.setdefault(cls, name)
    aliases = tuple((name, canonical[cls]) for name, cls in MATERIALS.items()
                    if canonical[cls] != name)
    return tuple(canonical.values()), aliases


MODELS, MODEL_ALIASES = _model_names()

_POSITIVE = Number(min=0.0, min_open=True)

REGION = Table({
    "side": Key(String(SIDES), doc="a side of the mesh's bounding box: all boundary nodes with "
                "x = min x for \"x-\", and so on"),
    "box": Key(Table({
        "min": Key(vector(), required=True, doc="lower corner"),
        "max": Key(vector(), required=True, doc="upper corner"),
    }, cls=BoxRegionSpec, finish=finish_box_region), doc="the nodes inside an axis-aligned box"),
    "plane": Key(Table({
        "point": Key(vector(), required=True, doc="a point on the plane (a line in 2D)"),
        "normal": Key(vector(nonzero=True), required=True, doc="the plane's normal (any "
                      "length)"),
    }, cls=PlaneRegionSpec), doc="the nodes on a plane"),
    "tolerance": Key(Number(min=0.0), default=1e-6, doc="distance tolerance, as a fraction of "
                     "the mean edge length of the mesh"),
}, cls=RegionSpec, one_of=(REGION_KINDS,), doc="a geometric region (cutfem.fem.regions)")

MESH = Table({
    "box": Key(Table({
        "size": Key(vector(), required=True, doc="extent of the box along x, y, z (two sizes: "
                    "a 2D rectangle, with a [planar] section)"),
        "cells": Key(List(Integer(min=1), min_length=2, max_length=3, noun="integers"),
                     required=True, doc="number of cubes (squares) along each axis"),
        "pattern": Key(String(PATTERNS + PATTERNS_2D), doc="tetrahedra per cube: 5tet, 6tet "
                       "(Kuhn, the default) or bcc; triangles per square in 2D: 2tri (the "
                       "default), 2tri-alt or 4tri"),
        "origin": Key(vector(), doc="lower corner of the box (default: the origin)"),
        "perturb": Key(Number(min=0.0, max=0.2, max_open=True), default=0.0,
                       doc="random displacement of interior nodes, fraction of the cube edge"),
        "seed": Key(Integer(min=0), doc="seed of the perturbation"),
    }, cls=BoxMeshSpec, finish=finish_box_mesh), doc="a generated box mesh"),
    "file": Key(FilePath(), doc="a tetrahedral mesh file in any format meshio reads (a "
                "planar triangle mesh for a 2D scene)"),
    "orient": Key(Boolean(), default=False, doc="reorder the nodes of inverted tetrahedra "
                  "(clockwise triangles of a planar mesh) of the file (otherwise they are an "
                  "error)"),
}, cls=MeshSpec, one_of=(("box", "file"),), finish=_finish_mesh)

MATERIAL = Table({
    "model": Key(String(MODELS, MODEL_ALIASES), default="linear",
                 doc="the constitutive model (any name of cutfem.fem.materials.MATERIALS)"),
    "E": Key(_POSITIVE, doc="Young's modulus (with nu)"),
    "nu": Key(Number(min=-1.0, max=0.5, min_open=True, max_open=True),
              doc="Poisson's ratio (with E)"),
    "lam": Key(Number(), doc="first Lame parameter (with mu)"),
    "mu": Key(_POSITIVE, doc="shear modulus (with lam)"),
    "density": Key(_POSITIVE, doc="mass density; required by dynamics and gravity"),
}, cls=MaterialSpec, finish=_finish_material)

DISCRETIZATION = Table({
    "order": Key(Integer(choices=(1, 2)), default=1, doc="polynomial order of the elements"),
    "integration": Key(String(("element", "fragment")), default="element",
                       doc="integrate over whole tetrahedra or over the material fragments"),
    "min_fraction": Key(Number(min=0.0, max=1.0, min_open=True), doc="floor of the material "
                        f"fraction in fragment integration (default {DEFAULT_MIN_FRACTION:g} "
                        "with fragment)"),
}, cls=DiscretizationSpec, finish=_finish_discretization)

CUT = Table({
    "surface": Key(FilePath(), doc="a triangle surface file (any format meshio reads)"),
    "plane": Key(Table({
        "point": Key(vec3(), required=True, doc="centre of the square"),
        "normal": Key(vec3(nonzero=True), required=True, doc="normal of the square"),
        "size": Key(_POSITIVE, doc="half the side of the square (default: crosses the mesh)"),
    }, cls=PlaneCutSpec), doc="a planar square cut"),
    "triangles": Key(Table({
        "points": Key(List(vec3(), min_length=3, noun="points [x, y, z]"), required=True,
                      doc="vertex coordinates"),
        "triangles": Key(List(List(Integer(min=0), length=3, noun="indices"), min_length=1,
                              noun="triangles [i, j, k]"), required=True,
                         doc="vertex indices (from 0) of each triangle"),
    }, cls=TrianglesSpec, finish=_finish_triangles), doc="a triangle surface given inline"),
    "polyline": POLYLINE,
    "segments": SEGMENTS,
    "time": Key(Number(min=0.0), doc="when the cut happens (dynamics only)"),
    "carve": Key(Boolean(), default=False, doc="keep only the material inside this closed "
                 "surface (closed polyline in 2D)"),
}, cls=CutSpec, one_of=(("surface", "plane", "triangles", "polyline", "segments"),),
    finish=_finish_cut)

BOUNDARY = Table({
    "region": Key(REGION, required=True, doc="where the displacement is prescribed"),
    "displacement": Key(vector(), doc="prescribed displacement (default zero)"),
    "components": Key(List(String(("x", "y", "z")), min_length=1, unique=True,
                           noun="components"),
                      doc="which components are prescribed (others stay free; default all)"),
}, cls=BoundarySpec)

LOAD = Tagged("kind", {
    "gravity": Table({
        "kind": Key(String(("gravity",)), required=True),
        "acceleration": Key(vector(), required=True, doc="acceleration of gravity"),
    }, cls=GravityLoad),
    "traction": Table({
        "kind": Key(String(("traction",)), required=True),
        "region": Key(REGION, required=True, doc="the loaded part of the boundary"),
        "traction": Key(vector(), required=True, doc="force per unit rest area"),
    }, cls=TractionLoad),
    "point": Table({
        "kind": Key(String(("point",)), required=True),
        "point": Key(vector(), required=True, doc="the material point (rest position)"),
        "force": Key(vector(), required=True, doc="the force"),
    }, cls=PointLoadSpec),
    "spring": Table({
        "kind": Key(String(("spring",)), required=True),
        "a": Key(vector(), required=True, doc="first material point (rest position)"),
        "b": Key(vector(), required=True, doc="second material point (rest position)"),
        "stiffness": Key(_POSITIVE, required=True, doc="spring constant (force per length)"),
        "rest_length": Key(Number(min=0.0), doc="rest length (default: |b - a|)"),
    }, cls=SpringLoad),
})

SOLVER = Table({
    "linear": Key(String(("amg", "direct")), default="amg", doc="linear solver"),
    "rtol": Key(Number(min=0.0, max=1.0, min_open=True, max_open=True), default=1e-8,
                doc="relative tolerance of the iterative linear solver"),
    "newton_tol": Key(_POSITIVE, default=1e-8, doc="Newton tolerance, relative residual"),
    "max_newton": Key(Integer(min=1), default=25, doc="Newton iterations per step"),
    "load_steps": Key(Integer(min=1), default=1, doc="load increments of a static solve"),
    "free_pieces": Key(String(("error", "drop")), default="error",
                       doc="what to do with pieces without enough support in a static solve"),
}, cls=SolverSpec)

TIME = Table({
    "dt": Key(_POSITIVE, required=True, doc="time step"),
    "t_end": Key(_POSITIVE, required=True, doc="end time"),
    "scheme": Key(String(("backward-euler", "newmark")), default="backward-euler",
                  doc="implicit time integrator"),
}, cls=TimeSpec, finish=_finish_time)

PROBE = Table({
    "name": Key(String(), required=True, doc="name in summary.json"),
    "point": Key(vector(), required=True, doc="the material point (rest position)"),
}, cls=ProbeSpec)

OUTPUT = Table({
    "every": Key(Integer(min=1), default=1, doc="write every N-th frame (and the last)"),
    "fields": Key(List(String(OUTPUT_FIELDS), unique=True, noun="field names"),
                  doc="fields written to the volume and surface files (default: all)"),
    "p2_output": Key(Boolean(), default=False, doc="write quadratic tetra10 cells (order 2)"),
    "surface": Key(Boolean(), default=True, doc="write the material surface series"),
    "format": Key(String(("vtk", "xdmf")), default="vtk", doc="the volume series: VTU files "
                  "and a PVD collection, or one XDMF file with its HDF5 data"),
}, cls=OutputSpec)

#: ``[adapt] refinement`` values (cutfem.scene.adapt.adaptive_background)
REFINEMENTS = ("local-layers", "bounded-layers", "layers", "bisect")

ADAPT = Table({
    "strategy": Key(String(("estimator", "fronts")), default="estimator",
                    doc="what marks the tetrahedra to refine"),
    "fraction": Key(Number(min=0.0, max=1.0, min_open=True), default=0.5,
                    doc="Doerfler fraction of the estimated squared error (estimator)"),
    "max_levels": Key(Integer(min=0), default=4, doc="refinements at most"),
    "target_error": Key(_POSITIVE, doc="stop at this estimated relative energy error"),
    "front_distance": Key(_POSITIVE, default=1.0,
                          doc="fronts: refine within this many element sizes of a front"),
    "refinement": Key(String(REFINEMENTS),
                      doc="\"local-layers\" (default for a [mesh] box): the box's layers "
                          "refined in the x-y plane, their z-steps halved only in the "
                          "columns where the angles need it; \"bounded-layers\": the same "
                          "with whole layers halved; \"layers\": in the plane only "
                          "(needles); \"bisect\" (default for a mesh file): tetrahedral "
                          "bisection"),
    "min_dihedral": Key(Number(min=0.0, max=45.0, min_open=True, max_open=True), default=5.0,
                        doc="local-layers, bounded-layers: smallest dihedral angle kept "
                            "(degrees)"),
    "bisections": Key(Integer(min=1), default=3, doc="bisections per level (bisect)"),
}, cls=AdaptSpec, finish=_finish_adapt)

#: The whole scene schema. ``docs/scene.md`` documents every key in it.
SCENE_SCHEMA = Table({
    "mesh": Key(MESH, required=True, doc="the tetrahedral mesh"),
    "material": Key(MATERIAL, required=True, doc="the material"),
    "discretization": Key(DISCRETIZATION, fill=True, doc="elements and integration"),
    "planar": Key(PLANAR, doc="the 2D model; present only for a 2D (triangle) mesh"),
    "cut": Key(Tables(CUT), default=(), doc="cuts, applied in order"),
    "boundary": Key(Tables(BOUNDARY), default=(), doc="prescribed displacements"),
    "load": Key(Tables(LOAD), default=(), doc="loads"),
    "solver": Key(SOLVER, fill=True, doc="solver settings"),
    "time": Key(TIME, doc="time stepping; present only for dynamics"),
    "probe": Key(Tables(PROBE), default=(), doc="probe points"),
    "output": Key(OUTPUT, fill=True, doc="output files"),
    "blade": Key(Tables(BLADE), default=(), doc="blades cutting during the run"),
    "fracture": Key(FRACTURE, doc="the fracture criterion; absent: nothing fractures"),
    "adapt": Key(ADAPT, doc="adaptive refinement of the embedding mesh; static scenes only"),
}, cls=None, finish=_finish_scene)


def validate_scene_dict(d: Mapping[str, Any], source: str = "<dict>",
                        base_dir: str | os.PathLike | None = None) -> SceneSpec:
    """Validate a scene given as nested dicts and lists (the parsed TOML) and fill defaults.

    Parameters
    ----------
    d
        The scene. Lists may also be tuples or numpy arrays.
    source
        Name used as the prefix of error messages (the scene file name).
    base_dir
        Directory against which relative file names are resolved (default: the current one).

    Returns
    -------
    SceneSpec

    Raises
    ------
    SceneError
        Naming the source and the key path of the first problem; its ``errors`` attribute
        lists every problem found.
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    values = check_document(SCENE_SCHEMA, d, source, base)
    return SceneSpec(**values, source=source, base_dir=base)


def load_scene(path: str | os.PathLike) -> SceneSpec:
    """Read and validate a TOML scene file; relative file names are relative to its directory.

    Raises
    ------
    SceneError
        If the file cannot be read, is not valid TOML, or does not match the schema.
    """
    path = Path(path)
    data = read_toml(path, SceneError, "scene")
    return validate_scene_dict(data, source=str(path), base_dir=path.resolve().parent)
