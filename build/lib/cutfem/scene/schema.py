"""The scene file: a TOML description of a simulation, validated against a schema given as data.

A scene file is data only. It is parsed with :mod:`tomllib` and checked against
:data:`SCENE_SCHEMA`, a tree of :class:`Key` and type objects that says, for every section and
key, its type, whether it is required, its default, its allowed values and its range. Nothing in
the file is evaluated or executed: strings are compared with allowed values or used as file
names, never run. Validation errors are :class:`~cutfem.errors.SceneError` whose message names
the file and the key path (array indices count from 0), for example::

    scene.toml: load[1].acceleration: expected 3 numbers, got 2

Public API: :func:`load_scene`, :func:`validate_scene_dict`, :func:`scene_to_dict` and the frozen
dataclasses of the validated tree (:class:`SceneSpec` and its parts). The format is documented
key by key in ``docs/scene.md``.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

from ..errors import SceneError

# --------------------------------------------------------------------------- validated tree


@dataclass(frozen=True)
class BoxMeshSpec:
    """``mesh.box``: a generated box mesh (:func:`cutfem.box_mesh`)."""

    size: tuple[float, float, float]
    cells: tuple[int, int, int]
    pattern: str = "6tet"
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    perturb: float = 0.0
    seed: int | None = None


@dataclass(frozen=True)
class MeshSpec:
    """``[mesh]``: exactly one of ``box`` and ``file`` is set."""

    box: BoxMeshSpec | None = None
    file: Path | None = None


@dataclass(frozen=True)
class MaterialSpec:
    """``[material]``. Both parameter pairs are filled, whichever one the file gave."""

    model: str
    E: float
    nu: float
    lam: float
    mu: float
    density: float | None = None
    #: which pair the scene gave: ``"E-nu"`` or ``"lame"`` (the other pair is derived).
    parameters: str = field(default="E-nu", metadata={"dump": False})


@dataclass(frozen=True)
class DiscretizationSpec:
    """``[discretization]``."""

    order: int = 1
    integration: str = "element"
    min_fraction: float | None = None


@dataclass(frozen=True)
class PlaneCutSpec:
    """``cut.plane``: a square of half-size ``size`` centred at ``point``, normal ``normal``."""

    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    size: float | None = None


@dataclass(frozen=True)
class TrianglesSpec:
    """``cut.triangles``: a triangle surface given inline."""

    points: tuple[tuple[float, float, float], ...]
    triangles: tuple[tuple[int, int, int], ...]


@dataclass(frozen=True)
class CutSpec:
    """``[[cut]]``: exactly one of ``surface``, ``plane`` and ``triangles`` is set."""

    surface: Path | None = None
    plane: PlaneCutSpec | None = None
    triangles: TrianglesSpec | None = None
    time: float | None = None
    carve: bool = False


@dataclass(frozen=True)
class BoxRegionSpec:
    """``region.box``: the axis-aligned box ``[min, max]``."""

    min: tuple[float, float, float]
    max: tuple[float, float, float]


@dataclass(frozen=True)
class PlaneRegionSpec:
    """``region.plane``: the points on a plane."""

    point: tuple[float, float, float]
    normal: tuple[float, float, float]


@dataclass(frozen=True)
class RegionSpec:
    """A geometric region of the mesh boundary or volume: exactly one of side, box, plane."""

    side: str | None = None
    box: BoxRegionSpec | None = None
    plane: PlaneRegionSpec | None = None
    tolerance: float = 1e-6


@dataclass(frozen=True)
class BoundarySpec:
    """``[[boundary]]``: prescribed displacement on a region."""

    region: RegionSpec
    displacement: tuple[float, float, float] = (0.0, 0.0, 0.0)
    components: tuple[str, ...] = ("x", "y", "z")


@dataclass(frozen=True)
class GravityLoad:
    """``[[load]] kind = "gravity"``: body force ``density * acceleration``."""

    acceleration: tuple[float, float, float]
    kind: str = "gravity"


@dataclass(frozen=True)
class TractionLoad:
    """``[[load]] kind = "traction"``: force per unit rest area on a boundary region."""

    region: RegionSpec
    traction: tuple[float, float, float]
    kind: str = "traction"


@dataclass(frozen=True)
class PointLoad:
    """``[[load]] kind = "point"``: a force at the material point ``point``."""

    point: tuple[float, float, float]
    force: tuple[float, float, float]
    kind: str = "point"


@dataclass(frozen=True)
class SpringLoad:
    """``[[load]] kind = "spring"``: a linear spring between material points ``a`` and ``b``."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    stiffness: float
    rest_length: float | None = None
    kind: str = "spring"


LoadSpec = GravityLoad | TractionLoad | PointLoad | SpringLoad


@dataclass(frozen=True)
class SolverSpec:
    """``[solver]``."""

    linear: str = "amg"
    rtol: float = 1e-8
    newton_tol: float = 1e-8
    max_newton: int = 25
    load_steps: int = 1
    free_pieces: str = "error"


@dataclass(frozen=True)
class TimeSpec:
    """``[time]``: present only for dynamics."""

    dt: float
    t_end: float
    scheme: str = "backward-euler"


@dataclass(frozen=True)
class ProbeSpec:
    """``[[probe]]``: a material point whose displacement goes into ``summary.json``."""

    name: str
    point: tuple[float, float, float]


@dataclass(frozen=True)
class OutputSpec:
    """``[output]``."""

    every: int = 1
    fields: tuple[str, ...] = ()
    p2_output: bool = False
    surface: bool = True


@dataclass(frozen=True)
class SceneSpec:
    """A validated scene with every default filled in."""

    mesh: MeshSpec
    material: MaterialSpec
    discretization: DiscretizationSpec = DiscretizationSpec()
    cut: tuple[CutSpec, ...] = ()
    boundary: tuple[BoundarySpec, ...] = ()
    load: tuple[LoadSpec, ...] = ()
    solver: SolverSpec = SolverSpec()
    time: TimeSpec | None = None
    probe: tuple[ProbeSpec, ...] = ()
    output: OutputSpec = OutputSpec()
    #: where the scene came from (file name or ``"<dict>"``); not part of the scene's value.
    source: str = field(default="<dict>", compare=False, metadata={"dump": False})
    #: directory against which relative file names were resolved.
    base_dir: Path = field(default=Path("."), compare=False, metadata={"dump": False})

    @property
    def dynamic(self) -> bool:
        """True when the scene has a ``[time]`` section."""
        return self.time is not None


# --------------------------------------------------------------------------- schema machinery


class _Invalid:
    def __repr__(self) -> str:
        return "<invalid>"


INVALID: Any = _Invalid()
_FILL = object()


class _Context:
    """Collects the errors of one validation."""

    def __init__(self, source: str, base_dir: Path):
        self.source = source
        self.base_dir = base_dir
        self.errors: list[str] = []

    def error(self, path: str, message: str) -> Any:
        self.errors.append(f"{self.source}: {path or '<top>'}: {message}")
        return INVALID


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _describe(value: Any) -> str:
    """How a value of the wrong type is named in messages (never its evaluation)."""
    if isinstance(value, bool):
        return f"a boolean ({str(value).lower()})"
    if isinstance(value, str):
        text = value if len(value) <= 40 else value[:37] + "..."
        return f"a string ({text!r})"
    if isinstance(value, int):
        return f"an integer ({value})"
    if isinstance(value, float):
        return f"a number ({value})"
    if isinstance(value, list | tuple):
        return f"a list of {len(value)} items"
    if isinstance(value, Mapping):
        return "a table"
    return f"a {type(value).__name__}"


def _suggest(word: str, choices: Sequence[str]) -> str:
    lowered = {str(c).lower(): c for c in choices}
    close = difflib.get_close_matches(str(word).lower(), list(lowered), n=1, cutoff=0.6)
    return f"; did you mean {lowered[close[0]]!r}?" if close else ""


class Type:
    """Base of the schema types: ``check`` converts a raw value or reports an error."""

    #: short description for the docs and messages
    name = "value"

    def check(self, value: Any, path: str, ctx: _Context) -> Any:  # pragma: no cover
        raise NotImplementedError


@dataclass(frozen=True)
class Key:
    """One key of a table: its type, whether it is required, its default and its meaning.

    ``default`` is the value used when the key is absent (already in its validated form);
    ``fill=True`` on a table-valued key validates an empty table instead (all defaults).
    """

    type: Type
    required: bool = False
    default: Any = None
    doc: str = ""
    fill: bool = False


@dataclass(frozen=True)
class Number(Type):
    """A finite number (TOML integer or float), optionally bounded."""

    min: float | None = None
    max: float | None = None
    min_open: bool = False
    max_open: bool = False

    @property
    def name(self) -> str:  # type: ignore[override]
        return "number" + self._range()

    def _range(self) -> str:
        parts = []
        if self.min is not None:
            parts.append(f"{'>' if self.min_open else '>='} {self.min:g}")
        if self.max is not None:
            parts.append(f"{'<' if self.max_open else '<='} {self.max:g}")
        return f" ({', '.join(parts)})" if parts else ""

    def check(self, value, path, ctx):
        if isinstance(value, bool) or not isinstance(value, int | float):
            return ctx.error(path, f"expected a number, got {_describe(value)}")
        if isinstance(value, float) and not math.isfinite(value):
            return ctx.error(path, f"expected a finite number, got {value}")
        x = float(value)
        if not math.isfinite(x):
            return ctx.error(path, f"expected a finite number, got {value}")
        low = self.min is not None and (x <= self.min if self.min_open else x < self.min)
        high = self.max is not None and (x >= self.max if self.max_open else x > self.max)
        if low or high:
            return ctx.error(path, f"expected a number{self._range()}, got {value}")
        return x


@dataclass(frozen=True)
class Integer(Type):
    """An integer, optionally bounded or restricted to a set of values."""

    min: int | None = None
    max: int | None = None
    choices: tuple[int, ...] = ()

    @property
    def name(self) -> str:  # type: ignore[override]
        if self.choices:
            return "integer, one of " + ", ".join(map(str, self.choices))
        if self.min is not None and self.max is not None:
            return f"integer in [{self.min}, {self.max}]"
        return "integer" + (f" (>= {self.min})" if self.min is not None else "")

    def check(self, value, path, ctx):
        if isinstance(value, bool) or not isinstance(value, int):
            return ctx.error(path, f"expected an integer, got {_describe(value)}")
        if self.choices and value not in self.choices:
            return ctx.error(path, f"expected one of {list(self.choices)}, got {value}")
        if (self.min is not None and value < self.min) or (
                self.max is not None and value > self.max):
            return ctx.error(path, f"expected an {self.name}, got {value}")
        return int(value)


@dataclass(frozen=True)
class Boolean(Type):
    """``true`` or ``false``."""

    name = "boolean"

    def check(self, value, path, ctx):
        if not isinstance(value, bool):
            return ctx.error(path, f"expected true or false, got {_describe(value)}")
        return value


@dataclass(frozen=True)
class String(Type):
    """A string, optionally one of ``choices`` (``aliases`` map other spellings to them)."""

    choices: tuple[str, ...] = ()
    aliases: tuple[tuple[str, str], ...] = ()

    @property
    def name(self) -> str:  # type: ignore[override]
        if not self.choices:
            return "string"
        return "string, one of " + ", ".join(f'"{c}"' for c in self.choices)

    def check(self, value, path, ctx):
        if not isinstance(value, str):
            return ctx.error(path, f"expected a string, got {_describe(value)}")
        value = dict(self.aliases).get(value, value)
        if self.choices and value not in self.choices:
            allowed = ", ".join(repr(c) for c in self.choices)
            return ctx.error(path, f"expected one of {allowed}, got {value!r}"
                             + _suggest(value, self.choices))
        if not self.choices and not value.strip():
            return ctx.error(path, "expected a non-empty string")
        return value


@dataclass(frozen=True)
class List(Type):
    """A list of items of one type; ``length`` fixes its length."""

    item: Type
    length: int | None = None
    min_length: int = 0
    unique: bool = False
    nonzero: bool = False
    noun: str = "items"

    @property
    def name(self) -> str:  # type: ignore[override]
        count = str(self.length) if self.length is not None else "list of"
        return f"{count} {self.noun}" if self.length is not None else f"list of {self.noun}"

    def check(self, value, path, ctx):
        what = f"{self.length} {self.noun}" if self.length is not None else f"a list of {self.noun}"
        if not isinstance(value, list | tuple):
            return ctx.error(path, f"expected {what}, got {_describe(value)}")
        if self.length is not None and len(value) != self.length:
            return ctx.error(path, f"expected {what}, got {len(value)}")
        if len(value) < self.min_length:
            return ctx.error(path, f"expected at least {self.min_length} {self.noun}, "
                             f"got {len(value)}")
        items = tuple(self.item.check(v, f"{path}[{i}]", ctx) for i, v in enumerate(value))
        if any(v is INVALID for v in items):
            return INVALID
        if self.unique and len(set(items)) != len(items):
            return ctx.error(path, f"expected distinct {self.noun}, got {list(items)}")
        if self.nonzero and all(v == 0 for v in items):
            return ctx.error(path, "expected a non-zero vector")
        return items


def vec3(nonzero: bool = False) -> List:
    """Three finite numbers."""
    return List(Number(), length=3, nonzero=nonzero, noun="numbers")


@dataclass(frozen=True)
class FilePath(Type):
    """A file name, relative to the scene file's directory; the file must exist."""

    name = "file name (relative to the scene file)"

    def check(self, value, path, ctx):
        if not isinstance(value, str | PurePath):
            return ctx.error(path, f"expected a file name (string), got {_describe(value)}")
        if not str(value).strip():
            return ctx.error(path, "expected a file name, got an empty string")
        resolved = (ctx.base_dir / Path(value)).resolve()
        if not resolved.is_file():
            return ctx.error(path, f"file {str(value)!r} not found (looked for {resolved})")
        return resolved


Finish = Callable[[dict, str, _Context], dict]


@dataclass(frozen=True)
class Table(Type):
    """A table with known keys; unknown keys are errors.

    ``one_of`` lists groups of keys of which exactly one must be present; ``cls`` is the
    dataclass that is built from the validated values; ``finish`` cross-checks them.
    """

    keys: Mapping[str, Key]
    cls: type | None = None
    one_of: tuple[tuple[str, ...], ...] = ()
    finish: Finish | None = None
    doc: str = ""
    name = "table"

    def check(self, value, path, ctx):
        if not isinstance(value, Mapping):
            return ctx.error(path, f"expected a table, got {_describe(value)}")
        n_errors = len(ctx.errors)
        for key in value:
            if key not in self.keys:
                ctx.error(_join(path, str(key)), "unknown key" + _suggest(key, list(self.keys)))
        for group in self.one_of:
            present = [k for k in group if k in value]
            if len(present) != 1:
                got = "none" if not present else " and ".join(present)
                ctx.error(path, f"expected exactly one of {', '.join(group)}; got {got}")
        out = {name: self._value(name, key, value, path, ctx) for name, key in self.keys.items()}
        if len(ctx.errors) > n_errors or any(v is INVALID for v in out.values()):
            return INVALID
        if self.finish is not None:
            out = self.finish(out, path, ctx)
            if out is INVALID or len(ctx.errors) > n_errors:
                return INVALID
        return self.cls(**out) if self.cls is not None else out

    def _value(self, name: str, key: Key, table: Mapping, path: str, ctx: _Context) -> Any:
        where = _join(path, name)
        if name in table:
            return key.type.check(table[name], where, ctx)
        if key.required:
            return ctx.error(where, f"missing required key ({key.type.name})")
        if key.fill:
            return key.type.check({}, where, ctx)
        return key.default


@dataclass(frozen=True)
class Tables(Type):
    """A TOML array of tables (``[[name]]``)."""

    table: Type
    name = "array of tables"

    def check(self, value, path, ctx):
        if isinstance(value, Mapping):
            return ctx.error(path, f"expected an array of tables ([[{path}]]), got one table")
        if not isinstance(value, list | tuple):
            return ctx.error(path, f"expected an array of tables, got {_describe(value)}")
        items = tuple(self.table.check(v, f"{path}[{i}]", ctx) for i, v in enumerate(value))
        return INVALID if any(v is INVALID for v in items) else items


@dataclass(frozen=True)
class Tagged(Type):
    """A table whose key ``tag`` selects which of ``variants`` describes the other keys."""

    tag: str
    variants: Mapping[str, Table]
    name = "table"

    def check(self, value, path, ctx):
        if not isinstance(value, Mapping):
            return ctx.error(path, f"expected a table, got {_describe(value)}")
        kinds = tuple(self.variants)
        if self.tag not in value:
            return ctx.error(_join(path, self.tag), "missing required key (one of "
                             + ", ".join(repr(k) for k in kinds) + ")")
        kind = String(kinds).check(value[self.tag], _join(path, self.tag), ctx)
        if kind is INVALID:
            return INVALID
        return self.variants[kind].check(value, path, ctx)


# --------------------------------------------------------------------------- cross checks


def _finish_box_mesh(v: dict, path: str, ctx: _Context) -> dict:
    if any(s <= 0 for s in v["size"]):
        ctx.error(_join(path, "size"), f"expected 3 positive numbers, got {list(v['size'])}")
    return v


def _finish_material(v: dict, path: str, ctx: _Context) -> dict:
    young = v["E"] is not None or v["nu"] is not None
    lame = v["lam"] is not None or v["mu"] is not None
    if young and lame:
        return ctx.error(path, "give either E and nu or lam and mu, not both")
    if not young and not lame:
        return ctx.error(path, "missing elastic constants: give E and nu, or lam and mu")
    pair = ("E", "nu") if young else ("lam", "mu")
    for a, b in (pair, pair[::-1]):
        if v[a] is None:
            return ctx.error(_join(path, a), f"missing required key (given {b})")
    if young:
        E, nu = v["E"], v["nu"]
        v["lam"] = E * nu / ((1 + nu) * (1 - 2 * nu))
        v["mu"] = E / (2 * (1 + nu))
        v["parameters"] = "E-nu"
        return v
    lam, mu = v["lam"], v["mu"]
    if 3 * lam + 2 * mu <= 0:
        return ctx.error(_join(path, "lam"), f"the bulk modulus lam + 2 mu / 3 must be "
                         f"positive, got lam = {lam:g}, mu = {mu:g}")
    v["E"] = mu * (3 * lam + 2 * mu) / (lam + mu)
    v["nu"] = lam / (2 * (lam + mu))
    v["parameters"] = "lame"
    return v


def _finish_discretization(v: dict, path: str, ctx: _Context) -> dict:
    if v["integration"] == "fragment" and v["min_fraction"] is None:
        v["min_fraction"] = 1e-3
    elif v["integration"] == "element" and v["min_fraction"] is not None:
        ctx.error(_join(path, "min_fraction"),
                  'only applies to integration = "fragment" (integration is "element")')
    return v


def _finish_triangles(v: dict, path: str, ctx: _Context) -> dict:
    n = len(v["points"])
    for i, tri in enumerate(v["triangles"]):
        bad = [j for j in tri if j >= n]
        if bad:
            ctx.error(f"{path}.triangles[{i}]", f"index {bad[0]} out of range: there are "
                      f"{n} points")
        elif len(set(tri)) != 3:
            ctx.error(f"{path}.triangles[{i}]", f"expected 3 distinct indices, got {list(tri)}")
    return v


def _is_closed(triangles: Sequence[Sequence[int]]) -> bool:
    count: dict[tuple[int, int], int] = {}
    for tri in triangles:
        for a, b in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            edge = (min(a, b), max(a, b))
            count[edge] = count.get(edge, 0) + 1
    return all(c == 2 for c in count.values())


def _finish_cut(v: dict, path: str, ctx: _Context) -> dict:
    if v["carve"]:
        if v["plane"] is not None:
            ctx.error(_join(path, "carve"), "a plane is not a closed surface; carve needs a "
                      "closed surface (surface or triangles)")
        elif v["triangles"] is not None and not _is_closed(v["triangles"].triangles):
            ctx.error(_join(path, "carve"), "the triangles are not a closed surface (every "
                      "edge must be shared by exactly two triangles)")
        if v["time"] is not None:
            ctx.error(_join(path, "time"), "carving is a meshing step before the simulation; "
                      "a carve cut cannot have a time")
    return v


def _finish_box_region(v: dict, path: str, ctx: _Context) -> dict:
    if any(a > b for a, b in zip(v["min"], v["max"], strict=True)):
        ctx.error(path, f"expected min <= max in every component, got min = {list(v['min'])}, "
                  f"max = {list(v['max'])}")
    return v


def _finish_time(v: dict, path: str, ctx: _Context) -> dict:
    if v["dt"] > v["t_end"]:
        ctx.error(_join(path, "dt"), f"dt = {v['dt']:g} is larger than t_end = {v['t_end']:g}")
    return v


def _finish_scene(v: dict, path: str, ctx: _Context) -> dict:
    time, material = v["time"], v["material"]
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
    v["output"] = _finish_output(v["output"], v, ctx)
    return v


def _finish_output(out: OutputSpec, v: dict, ctx: _Context) -> OutputSpec:
    dynamic = v["time"] is not None
    if out.p2_output and v["discretization"].order != 2:
        ctx.error("output.p2_output", "needs discretization.order = 2")
    if "velocity" in (out.fields or ()) and not dynamic:
        ctx.error("output.fields", "velocity is only available in dynamics (a [time] section)")
    if not out.fields:
        fields = tuple(f for f in OUTPUT_FIELDS if dynamic or f != "velocity")
        out = dataclasses.replace(out, fields=fields)
    return out


# --------------------------------------------------------------------------- the schema

SIDES = ("x-", "x+", "y-", "y+", "z-", "z+")
OUTPUT_FIELDS = ("displacement", "velocity", "piece", "parent", "material_fraction", "stress",
                 "von_mises", "strain_energy_density")
MODELS = ("linear", "svk", "neo-hookean")
MODEL_ALIASES = (("st-venant-kirchhoff", "svk"), ("saint-venant-kirchhoff", "svk"),
                 ("neohookean", "neo-hookean"))

_POSITIVE = Number(min=0.0, min_open=True)

REGION = Table({
    "side": Key(String(SIDES), doc="a side of the mesh's bounding box: all boundary nodes with "
                "x = min x for \"x-\", and so on"),
    "box": Key(Table({
        "min": Key(vec3(), required=True, doc="lower corner"),
        "max": Key(vec3(), required=True, doc="upper corner"),
    }, cls=BoxRegionSpec, finish=_finish_box_region), doc="the nodes inside an axis-aligned box"),
    "plane": Key(Table({
        "point": Key(vec3(), required=True, doc="a point on the plane"),
        "normal": Key(vec3(nonzero=True), required=True, doc="the plane's normal (any length)"),
    }, cls=PlaneRegionSpec), doc="the nodes on a plane"),
    "tolerance": Key(Number(min=0.0), default=1e-6, doc="distance tolerance, as a fraction of "
                     "the mean edge length of the mesh"),
}, cls=RegionSpec, one_of=(("side", "box", "plane"),), doc="a geometric region")

MESH = Table({
    "box": Key(Table({
        "size": Key(vec3(), required=True, doc="extent of the box along x, y, z"),
        "cells": Key(List(Integer(min=1), length=3, noun="integers"), required=True,
                     doc="number of cubes along x, y, z"),
        "pattern": Key(String(("5tet", "6tet", "bcc")), default="6tet",
                       doc="tetrahedra per cube: 5, 6 (Kuhn), or a body-centred cubic lattice"),
        "origin": Key(vec3(), default=(0.0, 0.0, 0.0), doc="lower corner of the box"),
        "perturb": Key(Number(min=0.0, max=0.2, max_open=True), default=0.0,
                       doc="random displacement of interior nodes, fraction of the cube edge"),
        "seed": Key(Integer(min=0), doc="seed of the perturbation"),
    }, cls=BoxMeshSpec, finish=_finish_box_mesh), doc="a generated box mesh"),
    "file": Key(FilePath(), doc="a tetrahedral mesh file in any format meshio reads"),
}, cls=MeshSpec, one_of=(("box", "file"),))

MATERIAL = Table({
    "model": Key(String(MODELS, MODEL_ALIASES), default="linear",
                 doc='the constitutive model ("st-venant-kirchhoff" is accepted for "svk")'),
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
                        "fraction in fragment integration (default 1e-3 with fragment)"),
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
    "time": Key(Number(min=0.0), doc="when the cut happens (dynamics only)"),
    "carve": Key(Boolean(), default=False, doc="keep only the material inside this closed "
                 "surface"),
}, cls=CutSpec, one_of=(("surface", "plane", "triangles"),), finish=_finish_cut)

BOUNDARY = Table({
    "region": Key(REGION, required=True, doc="where the displacement is prescribed"),
    "displacement": Key(vec3(), default=(0.0, 0.0, 0.0), doc="prescribed displacement"),
    "components": Key(List(String(("x", "y", "z")), min_length=1, unique=True,
                           noun="components"), default=("x", "y", "z"),
                      doc="which components are prescribed (others stay free)"),
}, cls=BoundarySpec)

LOAD = Tagged("kind", {
    "gravity": Table({
        "kind": Key(String(("gravity",)), required=True),
        "acceleration": Key(vec3(), required=True, doc="acceleration of gravity"),
    }, cls=GravityLoad),
    "traction": Table({
        "kind": Key(String(("traction",)), required=True),
        "region": Key(REGION, required=True, doc="the loaded part of the boundary"),
        "traction": Key(vec3(), required=True, doc="force per unit rest area"),
    }, cls=TractionLoad),
    "point": Table({
        "kind": Key(String(("point",)), required=True),
        "point": Key(vec3(), required=True, doc="the material point (rest position)"),
        "force": Key(vec3(), required=True, doc="the force"),
    }, cls=PointLoad),
    "spring": Table({
        "kind": Key(String(("spring",)), required=True),
        "a": Key(vec3(), required=True, doc="first material point (rest position)"),
        "b": Key(vec3(), required=True, doc="second material point (rest position)"),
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
    "point": Key(vec3(), required=True, doc="the material point (rest position)"),
}, cls=ProbeSpec)

OUTPUT = Table({
    "every": Key(Integer(min=1), default=1, doc="write every N-th frame (and the last)"),
    "fields": Key(List(String(OUTPUT_FIELDS), unique=True, noun="field names"),
                  doc="fields written to the volume and surface files (default: all)"),
    "p2_output": Key(Boolean(), default=False, doc="write quadratic tetra10 cells (order 2)"),
    "surface": Key(Boolean(), default=True, doc="write the material surface series"),
}, cls=OutputSpec)

#: The whole scene schema. ``docs/scene.md`` documents every key in it.
SCENE_SCHEMA = Table({
    "mesh": Key(MESH, required=True, doc="the tetrahedral mesh"),
    "material": Key(MATERIAL, required=True, doc="the material"),
    "discretization": Key(DISCRETIZATION, fill=True, doc="elements and integration"),
    "cut": Key(Tables(CUT), default=(), doc="cuts, applied in order"),
    "boundary": Key(Tables(BOUNDARY), default=(), doc="prescribed displacements"),
    "load": Key(Tables(LOAD), default=(), doc="loads"),
    "solver": Key(SOLVER, fill=True, doc="solver settings"),
    "time": Key(TIME, doc="time stepping; present only for dynamics"),
    "probe": Key(Tables(PROBE), default=(), doc="probe points"),
    "output": Key(OUTPUT, fill=True, doc="output files"),
}, cls=None, finish=_finish_scene)


# --------------------------------------------------------------------------- public API


def _normalize(value: Any) -> Any:
    """Turn numpy scalars and arrays (from Python-built scenes) into plain Python values."""
    if hasattr(value, "tolist") and type(value).__module__ == "numpy":
        return value.tolist()
    if isinstance(value, Mapping):
        return {k: _normalize(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_normalize(v) for v in value]
    return value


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
    ctx = _Context(source, base)
    values = SCENE_SCHEMA.check(_normalize(d), "", ctx)
    if ctx.errors or values is INVALID:
        errors = ctx.errors or [f"{source}: invalid scene"]
        n = len(errors) - 1
        more = f" (and {n} more error{'s' if n > 1 else ''})" if n else ""
        exc = SceneError(errors[0] + more)
        exc.errors = errors
        raise exc
    return SceneSpec(**values, source=source, base_dir=base)


def load_scene(path: str | os.PathLike) -> SceneSpec:
    """Read and validate a TOML scene file; relative file names are relative to its directory.

    Raises
    ------
    SceneError
        If the file cannot be read, is not valid TOML, or does not match the schema.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: cannot read the scene file: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(f"{path}: invalid TOML: {exc}") from None
    return validate_scene_dict(data, source=str(path), base_dir=path.resolve().parent)


def scene_to_dict(spec: Any) -> Any:
    """Dump a :class:`SceneSpec` (or any part of it) to plain dicts, lists and numbers.

    Absent optional values are left out, paths become absolute path strings and only the
    elastic constants that the scene gave are written, so
    ``validate_scene_dict(scene_to_dict(s)) == s``. The result is JSON-serialisable, for
    echoing the inputs into ``summary.json``.
    """
    if dataclasses.is_dataclass(spec) and not isinstance(spec, type):
        skip = set()
        if isinstance(spec, MaterialSpec):
            skip = {"lam", "mu"} if spec.parameters == "E-nu" else {"E", "nu"}
        out = {}
        for f in dataclasses.fields(spec):
            value = getattr(spec, f.name)
            if f.metadata.get("dump", True) and f.name not in skip and value is not None:
                out[f.name] = scene_to_dict(value)
        return out
    if isinstance(spec, tuple | list):
        return [scene_to_dict(v) for v in spec]
    if isinstance(spec, PurePath):
        return str(spec)
    return spec
