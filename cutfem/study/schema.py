"""The study file: a base scene, the parameters to vary, the quantities to collect, how to run.

A study file is data only, read with :mod:`tomllib` and checked with the scene schema's types
and rules (``docs/scene.md``): unknown keys are errors with a suggestion, every message names
the file and the key path, numbers are finite. On top of the file's own keys, every variant's
scene is validated before anything runs, so a value that the scene format rejects is reported
at once, naming the axis and the value (``study.toml: vary[0].values[3]: material.E: expected a
number (> 0), got -1.0``). The format is documented in ``docs/study.md``.

Public API: :func:`load_study`, :func:`validate_study_dict` and the frozen dataclasses of the
validated study (:class:`StudySpec` and its parts, :class:`Variant`).
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

from ..errors import SceneError, StudyError
from ..scene import SCENE_SCHEMA, SceneSpec, load_scene, validate_scene_dict
from ..scene.validator import (
    INVALID,
    Boolean,
    Context,
    FilePath,
    Integer,
    Key,
    List,
    String,
    Table,
    Tables,
    Type,
    check_document,
    describe,
    finite_number,
    read_toml,
    suggest,
)
from .quantities import check_quantity, quantity_name
from .variants import Token, check_key_path, combine, parse_key_path, scene_hash, set_value

# --------------------------------------------------------------------------- validated study


@dataclass(frozen=True)
class RangeSpec:
    """``vary.range``: ``num`` values from ``start`` to ``stop`` (both included)."""

    start: float
    stop: float
    num: int
    spacing: str = "linear"


@dataclass(frozen=True)
class VarySpec:
    """``[[vary]]``: one axis of the study (the range, if given, is expanded into ``values``)."""

    key: str
    values: tuple
    name: str
    labels: tuple | None = None
    range: RangeSpec | None = None

    @property
    def tokens(self) -> tuple[Token, ...]:
        """The key path as tokens (see :func:`cutfem.study.variants.parse_key_path`)."""
        return parse_key_path(self.key)


@dataclass(frozen=True)
class CollectSpec:
    """``[collect]``."""

    quantities: tuple[str, ...]
    outputs: bool = False
    plots: bool = True


@dataclass(frozen=True)
class RunSpec:
    """``[run]``: ``scheduler`` is ``"local"``, ``"serial"`` or a scheduler address."""

    scheduler: str = "local"
    workers: int | None = None


@dataclass(frozen=True)
class Variant:
    """One expanded variant: its index, parameters, validated scene and cache key."""

    index: int
    parameters: dict
    labels: dict
    scene: SceneSpec = field(repr=False)
    hash: str = ""

    @property
    def key(self) -> str:
        """Directory name of the variant under ``DIR/variants`` (16 hex digits of the hash)."""
        return self.hash[:16]


@dataclass(frozen=True)
class StudySpec:
    """A validated study with its variants expanded and their scenes validated."""

    scene: Mapping = field(repr=False)
    vary: tuple[VarySpec, ...]
    collect: CollectSpec
    run: RunSpec = RunSpec()
    combine: str = "grid"
    variants: tuple[Variant, ...] = field(default=(), repr=False)
    #: where the study came from (file name or ``"<dict>"``).
    source: str = field(default="<dict>", compare=False)
    #: where the base scene came from, and the directory of its relative file names.
    scene_source: str = field(default="<dict>", compare=False)
    scene_dir: Path = field(default=Path("."), compare=False)

    @property
    def parameters(self) -> tuple[str, ...]:
        """Names of the varied parameters (the table's parameter columns)."""
        return tuple(v.name for v in self.vary)


# --------------------------------------------------------------------------- types of the file


@dataclass(frozen=True)
class Value(Type):
    """Any TOML value (number, string, boolean, list, table); numbers must be finite."""

    name = "value"

    def check(self, value, path, ctx):
        if isinstance(value, float) and not math.isfinite(value):
            return ctx.error(path, f"expected a finite number, got {value}")
        if isinstance(value, list | tuple):
            items = [self.check(v, f"{path}[{i}]", ctx) for i, v in enumerate(value)]
            return INVALID if any(v is INVALID for v in items) else items
        if isinstance(value, Mapping):
            items = {k: self.check(v, f"{path}.{k}", ctx) for k, v in value.items()}
            return INVALID if any(v is INVALID for v in items.values()) else items
        if not isinstance(value, bool | int | float | str):
            return ctx.error(path, f"expected a TOML value, got {describe(value)}")
        return value


@dataclass(frozen=True)
class Scalar(Type):
    """A finite number that stays an integer when written as one (range ends)."""

    name = "number"

    def check(self, value, path, ctx):
        return finite_number(value, path, ctx)


@dataclass(frozen=True)
class KeyPath(Type):
    """A key path into a scene or a record: ``name(.name | [index])*``."""

    name = "key path"

    def check(self, value, path, ctx):
        if not isinstance(value, str):
            return ctx.error(path, f"expected a key path (string), got {describe(value)}")
        if parse_key_path(value) is None:
            return ctx.error(path, f"{value!r} is not a key path (keys joined by '.', "
                             "indices in brackets from 0, e.g. 'cut[0].plane.point')")
        return value


@dataclass(frozen=True)
class SceneRef(Type):
    """The base scene: a scene file name, or an inline ``[scene]`` table (kept as data)."""

    name = "scene file name or [scene] table"

    def check(self, value, path, ctx):
        if isinstance(value, str | PurePath):
            return FilePath().check(value, path, ctx)
        if isinstance(value, Mapping):
            return dict(value)
        return ctx.error(path, "expected a scene file name or a [scene] table, got "
                         f"{describe(value)}")


@dataclass(frozen=True)
class Scheduler(Type):
    """``"local"``, ``"serial"`` or a scheduler address (``tcp://host:8786``, ``host:8786``)."""

    name = 'string: "local", "serial" or a scheduler address'

    def check(self, value, path, ctx):
        if not isinstance(value, str) or not value.strip():
            return ctx.error(path, f"expected {self.name}")
        if value in ("local", "serial") or ":" in value:
            return value
        return ctx.error(path, f"expected \"local\", \"serial\" or a scheduler address such as "
                         f"'tcp://host:8786', got {value!r}"
                         + suggest(value, ["local", "serial"]))


def _finish_range(v: dict, path: str, ctx) -> dict:
    if v["spacing"] == "log" and (v["start"] <= 0 or v["stop"] <= 0):
        ctx.error(path, f"a log range needs start and stop > 0, got {v['start']} and "
                  f"{v['stop']}")
    return v


def range_values(r: RangeSpec) -> tuple:
    """The values of a range: linear or geometric, integers when start and stop are integers
    and every value is a whole number."""
    n, a, b = r.num, r.start, r.stop
    if n == 1:
        vals = [float(a)]
    elif r.spacing == "log":
        vals = [a * (b / a) ** (i / (n - 1)) for i in range(n)]
    else:
        vals = [a + (b - a) * i / (n - 1) for i in range(n)]
    vals[-1] = float(b) if n > 1 else vals[-1]
    if isinstance(a, int) and isinstance(b, int):
        whole = [round(x) for x in vals]
        if all(abs(x - w) <= 1e-9 * max(1.0, abs(w)) for x, w in zip(vals, whole, strict=True)):
            return tuple(int(w) for w in whole)
    return tuple(float(x) for x in vals)


def _finish_vary(v: dict, path: str, ctx) -> dict:
    if v["range"] is not None:
        v["values"] = range_values(v["range"])
    if v["name"] is None:
        v["name"] = v["key"]
    labels = v["labels"]
    if labels is not None and len(labels) != len(v["values"]):
        ctx.error(f"{path}.labels", f"expected {len(v['values'])} labels (one per value), got "
                  f"{len(labels)}")
    if labels is not None:
        v["labels"] = tuple(labels)
    v["values"] = tuple(v["values"])
    return v


RANGE = Table({
    "start": Key(Scalar(), required=True, doc="first value"),
    "stop": Key(Scalar(), required=True, doc="last value (included)"),
    "num": Key(Integer(min=1), required=True, doc="number of values"),
    "spacing": Key(String(("linear", "log")), default="linear",
                   doc="equal steps, or equal ratios"),
}, cls=RangeSpec, finish=_finish_range)

VARY = Table({
    "key": Key(KeyPath(), required=True, doc="key path of the varied scene value"),
    "values": Key(List(Value(), min_length=1, noun="values"), doc="the values"),
    "range": Key(RANGE, doc="a range of numbers instead of values"),
    "name": Key(String(), doc="column name of the parameter (default: the key)"),
    "labels": Key(List(Value(), min_length=1, noun="labels"),
                  doc="what the table and plots show for each value (default: the value)"),
}, cls=VarySpec, one_of=(("values", "range"),), finish=_finish_vary)

COLLECT = Table({
    "quantities": Key(List(KeyPath(), min_length=1, unique=True, noun="quantities"),
                      required=True, doc="key paths into each variant's record"),
    "outputs": Key(Boolean(), default=False, doc="keep every variant's output files"),
    "plots": Key(Boolean(), default=True, doc="plot each quantity against each parameter"),
}, cls=CollectSpec)

RUN = Table({
    "scheduler": Key(Scheduler(), default="local", doc="where the variants run"),
    "workers": Key(Integer(min=1), doc="worker processes of the local cluster"),
}, cls=RunSpec)

#: The whole study schema. ``docs/study.md`` documents every key in it.
STUDY_SCHEMA = Table({
    "scene": Key(SceneRef(), required=True, doc="the base scene"),
    "vary": Key(Tables(VARY), required=True, doc="the parameters to vary"),
    "combine": Key(String(("grid", "zip")), default="grid", doc="grid of the axes or zip"),
    "collect": Key(COLLECT, required=True, doc="what to collect"),
    "run": Key(RUN, fill=True, doc="how to run"),
}, cls=None)


# --------------------------------------------------------------------------- validation


def _raise(errors: list[str], source: str) -> None:
    errors = errors or [f"{source}: invalid study"]
    n = len(errors) - 1
    more = f" (and {n} more error{'s' if n > 1 else ''})" if n else ""
    exc = StudyError(errors[0] + more)
    exc.errors = errors
    raise exc


def validate_study_dict(d: Mapping[str, Any], source: str = "<dict>",
                        base_dir: str | os.PathLike | None = None) -> StudySpec:
    """Validate a study given as nested dicts (the parsed TOML), expand and check its variants.

    Parameters
    ----------
    d
        The study. ``d["scene"]`` is a scene file name or the scene as nested dicts.
    source
        Prefix of error messages (the study file name).
    base_dir
        Directory against which the scene file name (and an inline scene's file names) are
        resolved (default: the current one).

    Raises
    ------
    StudyError
        Naming the source and the key path of the first problem (``errors`` lists them all).
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    try:
        values = check_document(STUDY_SCHEMA, d, source, base)
    except SceneError as exc:
        _raise(list(getattr(exc, "errors", None) or [str(exc)]), source)
    if isinstance(values["scene"], PurePath):
        scene_path = Path(values["scene"])
        raw = _read_toml(scene_path, source)
        scene_source, scene_dir = str(scene_path), scene_path.parent
        _validate_scene(lambda: load_scene(scene_path), source)
    else:
        raw, scene_source, scene_dir = values["scene"], f"{source} [scene]", base
        _validate_scene(lambda: validate_scene_dict(raw, scene_source, scene_dir), source)
    spec = StudySpec(scene=raw, vary=values["vary"], collect=values["collect"],
                     run=values["run"], combine=values["combine"], source=source,
                     scene_source=scene_source, scene_dir=scene_dir)
    ctx = Context(source, base)
    _check_axes(spec, ctx)
    if ctx.errors:
        _raise(ctx.errors, source)
    variants = _expand(spec, ctx)
    if ctx.errors:
        _raise(ctx.errors, source)
    return dataclasses.replace(spec, variants=tuple(variants))


def _read_toml(path: Path, source: str) -> dict:
    try:
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(f"{source}: scene: cannot read {path}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{path}: invalid TOML: {exc}") from None


def _validate_scene(validate, source: str) -> SceneSpec:
    try:
        return validate()
    except StudyError:
        raise
    except SceneError as exc:
        _raise(list(getattr(exc, "errors", None) or [str(exc)]), source)


def _check_axes(spec: StudySpec, ctx: Context) -> None:
    if not spec.vary:
        ctx.error("vary", "expected at least one [[vary]] axis")
    names = [v.name for v in spec.vary]
    for i, v in enumerate(spec.vary):
        problem = check_key_path(v.tokens, spec.scene, SCENE_SCHEMA)
        if problem:
            ctx.error(f"vary[{i}].key", f"{v.key!r}: {problem}")
        if v.name in names[:i]:
            ctx.error(f"vary[{i}].name", f"duplicate parameter name {v.name!r}")
    if spec.combine == "zip":
        n = [len(v.values) for v in spec.vary]
        if len(set(n)) > 1:
            ctx.error("combine", f"zip needs axes of one length, got {n} values")
    probes = [p.get("name") for p in spec.scene.get("probe", []) if isinstance(p, Mapping)]
    for i, q in enumerate(spec.collect.quantities):
        problem = check_quantity(parse_key_path(q), [p for p in probes if isinstance(p, str)])
        if problem:
            ctx.error(f"collect.quantities[{i}]", f"{q!r}: {problem}")
    clash = set(names) & {quantity_name(parse_key_path(q)) for q in spec.collect.quantities}
    if clash:
        ctx.error("vary", f"parameter name(s) {sorted(clash)} clash with quantity names")


def _value_path(spec: StudySpec, axis: int, j: int) -> str:
    v = spec.vary[axis]
    return f"vary[{axis}].range (value {j}: {v.values[j]!r})" if v.range else \
        f"vary[{axis}].values[{j}]"


def _expand(spec: StudySpec, ctx: Context) -> list[Variant]:
    """Every variant's scene, validated; errors name the axis value or the combination."""
    bad_values = False
    for a, v in enumerate(spec.vary):            # each value alone: errors name the value
        for j, value in enumerate(v.values):
            d = set_value(spec.scene, v.tokens, value)
            errors = _scene_errors(d, f"{spec.source}: {_value_path(spec, a, j)}", spec)
            ctx.errors += errors
            bad_values = bad_values or bool(errors)
    if bad_values:
        return []
    variants = []
    for k, combo in enumerate(combine([v.values for v in spec.vary], spec.combine)):
        d = spec.scene
        params, labels = {}, {}
        for v, j in zip(spec.vary, combo, strict=True):
            d = set_value(d, v.tokens, v.values[j])
            params[v.name] = v.values[j]
            labels[v.name] = v.labels[j] if v.labels is not None else v.values[j]
        text = ", ".join(f"{n} = {_short(x)}" for n, x in labels.items())
        where = f"{spec.source}: variant {k} ({text})"
        try:
            scene = validate_scene_dict(d, source=where, base_dir=spec.scene_dir)
        except SceneError as exc:
            ctx.errors += list(getattr(exc, "errors", None) or [str(exc)])
            continue
        _check_reproducible(scene, where, ctx)
        variants.append(Variant(index=k, parameters=params, labels=labels, scene=scene,
                                hash=scene_hash(scene)))
    return variants


def _scene_errors(d: dict, source: str, spec: StudySpec) -> list[str]:
    try:
        validate_scene_dict(d, source=source, base_dir=spec.scene_dir)
    except SceneError as exc:
        return list(getattr(exc, "errors", None) or [str(exc)])
    return []


def _check_reproducible(scene: SceneSpec, where: str, ctx: Context) -> None:
    box = scene.mesh.box
    if box is not None and box.perturb > 0 and box.seed is None:
        ctx.errors.append(f"{where}: mesh.box.seed: a perturbed mesh in a study needs a seed "
                          "(without one every run, serial or distributed, draws another mesh)")


def _short(x: Any) -> str:
    text = repr(x)
    return text if len(text) <= 30 else text[:27] + "..."


def load_study(path: str | os.PathLike) -> StudySpec:
    """Read and validate a TOML study file (the scene file name is relative to its directory).

    Raises
    ------
    StudyError
        If the file cannot be read, is not valid TOML, or does not match the schema, or one of
        its variants is not a valid scene.
    """
    path = Path(path)
    data = read_toml(path, StudyError, "study")
    return validate_study_dict(data, source=str(path), base_dir=path.resolve().parent)
