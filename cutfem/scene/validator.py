"""A validator for data files (TOML parsed into dicts and lists), driven by a schema given as data.

A schema is a tree of :class:`Key` and :class:`Type` objects (:class:`Number`, :class:`Integer`,
:class:`Boolean`, :class:`String`, :class:`List`, :class:`FilePath`, :class:`Table`,
:class:`Tables`, :class:`Tagged`) that says, for every key, its type, whether it is required, its
default, its allowed values and its range. :func:`check_document` checks a parsed document
against one and returns the validated values (dataclasses where a :class:`Table` names one);
every problem is collected with its key path (array indices from 0) and the first is raised as
a :class:`~cutfem.errors.SceneError` (``errors`` lists them all). Nothing is ever evaluated:
strings are compared with allowed values or used as file names.

This module knows nothing about scenes; :mod:`cutfem.scene.schema` is the scene file's schema.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path, PurePath
from typing import Any

from ..errors import SceneError


class _Invalid:
    def __repr__(self) -> str:
        return "<invalid>"


#: What a check returns for a value it rejected (after recording the error).
INVALID: Any = _Invalid()


class Context:
    """Collects the errors of one validation."""

    def __init__(self, source: str, base_dir: Path):
        self.source = source
        self.base_dir = base_dir
        self.errors: list[str] = []

    def error(self, path: str, message: str) -> Any:
        self.errors.append(f"{self.source}: {path or '<top>'}: {message}")
        return INVALID


def join_path(path: str, key: str) -> str:
    """The key path of ``key`` inside ``path`` (``"solver"`` + ``"rtol"``: ``"solver.rtol"``)."""
    return f"{path}.{key}" if path else key


def describe(value: Any) -> str:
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


def suggest(word: str, choices: Sequence[str]) -> str:
    """``"; did you mean 'x'?"`` for the choice closest to ``word``, or an empty string."""
    lowered = {str(c).lower(): c for c in choices}
    close = difflib.get_close_matches(str(word).lower(), list(lowered), n=1, cutoff=0.6)
    return f"; did you mean {lowered[close[0]]!r}?" if close else ""


class Type:
    """Base of the schema types: ``check`` converts a raw value or reports an error."""

    #: short description for the docs and messages
    name = "value"

    def check(self, value: Any, path: str, ctx: Context) -> Any:  # pragma: no cover
        raise NotImplementedError



def read_toml(path: Path, error: type[Exception], what: str) -> dict:
    """The parsed TOML of the data file ``path`` (a scene or a study): ``error`` naming the
    file when it cannot be read or is not valid TOML (``what``: "scene", "study")."""
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read the {what} file: {exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: invalid TOML: {exc}") from None


def finite_number(value: Any, path: str, ctx: Context) -> Any:
    """``value`` itself if it is a finite number (a TOML integer or float), else the error."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return ctx.error(path, f"expected a number, got {describe(value)}")
    if not math.isfinite(value):
        return ctx.error(path, f"expected a finite number, got {value}")
    return value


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
        if finite_number(value, path, ctx) is INVALID:
            return INVALID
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
            return ctx.error(path, f"expected an integer, got {describe(value)}")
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
            return ctx.error(path, f"expected true or false, got {describe(value)}")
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
            return ctx.error(path, f"expected a string, got {describe(value)}")
        value = dict(self.aliases).get(value, value)
        if self.choices and value not in self.choices:
            allowed = ", ".join(repr(c) for c in self.choices)
            return ctx.error(path, f"expected one of {allowed}, got {value!r}"
                             + suggest(value, self.choices))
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
    max_length: int | None = None

    @property
    def name(self) -> str:  # type: ignore[override]
        count = str(self.length) if self.length is not None else "list of"
        return f"{count} {self.noun}" if self.length is not None else f"list of {self.noun}"

    def check(self, value, path, ctx):
        what = f"{self.length} {self.noun}" if self.length is not None else f"a list of {self.noun}"
        if not isinstance(value, list | tuple):
            return ctx.error(path, f"expected {what}, got {describe(value)}")
        if self.length is not None and len(value) != self.length:
            return ctx.error(path, f"expected {what}, got {len(value)}")
        if len(value) < self.min_length:
            return ctx.error(path, f"expected at least {self.min_length} {self.noun}, "
                             f"got {len(value)}")
        if self.max_length is not None and len(value) > self.max_length:
            return ctx.error(path, f"expected at most {self.max_length} {self.noun}, "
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


def vector(nonzero: bool = False) -> List:
    """Two or three finite numbers: a point or vector of a 2D or 3D scene (the scene's cross
    checks then require the number its mesh and model take)."""
    return List(Number(), min_length=2, max_length=3, nonzero=nonzero, noun="numbers")


@dataclass(frozen=True)
class FilePath(Type):
    """A file name, relative to the scene file's directory; the file must exist."""

    name = "file name (relative to the scene file)"

    def check(self, value, path, ctx):
        if not isinstance(value, str | PurePath):
            return ctx.error(path, f"expected a file name (string), got {describe(value)}")
        if not str(value).strip():
            return ctx.error(path, "expected a file name, got an empty string")
        resolved = (ctx.base_dir / Path(value)).resolve()
        if not resolved.is_file():
            return ctx.error(path, f"file {str(value)!r} not found (looked for {resolved})")
        return resolved


def check_indices(v: dict, key: str, path: str, ctx: Context) -> dict:
    """Cross check of a table of ``points`` and index tuples ``v[key]`` (segments, triangles):
    every index names one of the points, and the indices of one tuple are distinct."""
    n = len(v["points"])
    for i, item in enumerate(v[key]):
        where = f"{path}.{key}[{i}]"
        bad = [j for j in item if j >= n]
        if bad:
            ctx.error(where, f"index {bad[0]} out of range: there are {n} points")
        elif len(set(item)) != len(item):
            ctx.error(where, f"expected {len(item)} distinct indices, got {list(item)}")
    return v


Finish = Callable[[dict, str, Context], dict]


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
            return ctx.error(path, f"expected a table, got {describe(value)}")
        n_errors = len(ctx.errors)
        for key in value:
            if key not in self.keys:
                ctx.error(join_path(path, str(key)), "unknown key" + suggest(key, list(self.keys)))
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

    def _value(self, name: str, key: Key, table: Mapping, path: str, ctx: Context) -> Any:
        where = join_path(path, name)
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
            return ctx.error(path, f"expected an array of tables, got {describe(value)}")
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
            return ctx.error(path, f"expected a table, got {describe(value)}")
        kinds = tuple(self.variants)
        if self.tag not in value:
            return ctx.error(join_path(path, self.tag), "missing required key (one of "
                             + ", ".join(repr(k) for k in kinds) + ")")
        kind = String(kinds).check(value[self.tag], join_path(path, self.tag), ctx)
        if kind is INVALID:
            return INVALID
        return self.variants[kind].check(value, path, ctx)


def normalize(value: Any) -> Any:
    """Turn numpy scalars and arrays (from Python-built scenes) into plain Python values."""
    if hasattr(value, "tolist") and type(value).__module__ == "numpy":
        return value.tolist()
    if isinstance(value, Mapping):
        return {k: normalize(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [normalize(v) for v in value]
    return value


def check_document(schema: Type, data: Any, source: str, base_dir: Path) -> Any:
    """Validate ``data`` against ``schema``; the validated values.

    Parameters
    ----------
    schema
        The root type (usually a :class:`Table`).
    data
        Nested dicts and lists (numpy arrays and scalars are converted first).
    source
        Prefix of every message (the file name).
    base_dir
        Directory against which :class:`FilePath` values are resolved.

    Raises
    ------
    SceneError
        Naming the source and the key path of the first problem; its ``errors`` attribute
        lists every problem found.
    """
    ctx = Context(source, base_dir)
    values = schema.check(normalize(data), "", ctx)
    if ctx.errors or values is INVALID:
        errors = ctx.errors or [f"{source}: invalid document"]
        n = len(errors) - 1
        more = f" (and {n} more error{'s' if n > 1 else ''})" if n else ""
        exc = SceneError(errors[0] + more)
        exc.errors = errors
        raise exc
    return values
