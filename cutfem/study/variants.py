"""Variants of a study: key paths into a scene, the grid (or zip) of the varied values, hashes.

A key path names one value of a scene the way error messages do: keys joined by dots, list and
array-of-tables indices in brackets, counting from 0 (``cut[0].triangles.points``,
``mesh.box.cells[0]``, ``material.E``). :func:`check_key_path` checks a path against the scene
schema and the base scene before anything runs; :func:`set_value` writes a value into a copy of
the base scene; :func:`combine` makes the variants of several axes (a grid, or the axes zipped);
:func:`scene_hash` is the key of a variant's cached result: the hash of its fully expanded scene,
with every file it reads replaced by the hash of the file's contents.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path, PurePath
from typing import Any

from ..scene import scene_to_dict
from ..scene.validator import List, Table, Tables, Tagged, suggest
from ..version import __version__

#: Changing this invalidates every cached variant (the meaning of a cached record changed).
CACHE_VERSION = 1

_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")
_INDEX = re.compile(r"\[(\d+)\]")

Token = str | int


def parse_key_path(path: str) -> tuple[Token, ...] | None:
    """The tokens of a key path (keys as strings, indices as integers), or None if malformed.

    >>> parse_key_path("cut[0].triangles.points")
    ('cut', 0, 'triangles', 'points')
    """
    tokens: list[Token] = []
    for part in path.split("."):
        m = _SEGMENT.fullmatch(part)
        if m is None:
            return None
        tokens.append(m.group(1))
        tokens += [int(i) for i in _INDEX.findall(m.group(2))]
    return tuple(tokens)


def format_key_path(tokens: Sequence[Token]) -> str:
    """The key path of ``tokens`` (inverse of :func:`parse_key_path`)."""
    out = ""
    for t in tokens:
        out += f"[{t}]" if isinstance(t, int) else (f".{t}" if out else t)
    return out


def check_key_path(tokens: Sequence[Token], scene: Mapping, schema: Table) -> str | None:
    """Why ``tokens`` cannot name a value of ``scene`` under ``schema``, or None if it can.

    Keys are checked against the schema (unknown keys get a suggestion); indices must exist in
    the base scene (a study cannot invent a ``[[cut]]``); tables that the base scene leaves out
    (``[solver]``, say) are created.
    """
    typ: Any = schema
    raw: Any = scene
    for depth, tok in enumerate(tokens):
        where = format_key_path(tokens[:depth]) or "the scene"
        if isinstance(typ, Tagged):
            kind = raw.get(typ.tag) if isinstance(raw, Mapping) else None
            if kind not in typ.variants:
                return f"{where} has no valid {typ.tag!r}, so its keys are unknown"
            typ = typ.variants[kind]
        if isinstance(tok, str):
            if not isinstance(typ, Table):
                return f"{where} is not a table (cannot take the key {tok!r})"
            if tok not in typ.keys:
                return f"unknown key {tok!r} in {where}" + suggest(tok, list(typ.keys))
            typ = typ.keys[tok].type
            raw = raw.get(tok) if isinstance(raw, Mapping) else None
        else:
            if not isinstance(typ, Tables | List):
                return f"{where} is not a list (cannot take the index [{tok}])"
            n = len(raw) if isinstance(raw, list | tuple) else 0
            if tok >= n:
                return (f"index [{tok}] out of range: {where} has {n} entr"
                        f"{'y' if n == 1 else 'ies'} in the base scene")
            typ = typ.table if isinstance(typ, Tables) else typ.item
            raw = raw[tok]
    return None


def set_value(scene: Mapping, tokens: Sequence[Token], value: Any) -> dict:
    """A deep copy of ``scene`` with ``value`` at ``tokens`` (missing tables are created)."""
    out = copy.deepcopy(dict(scene))
    node: Any = out
    for tok, nxt in zip(tokens[:-1], tokens[1:], strict=True):
        if isinstance(tok, str) and tok not in node:
            node[tok] = {} if isinstance(nxt, str) else []
        node = node[tok]
    node[tokens[-1]] = copy.deepcopy(value)
    return out


def combine(axes: Sequence[Sequence[Any]], mode: str) -> list[tuple[int, ...]]:
    """Index tuples of the variants: the grid of the axes (last axis fastest) or their zip."""
    if mode == "zip":
        return [(i,) * len(axes) for i in range(len(axes[0]))] if axes else []
    return list(itertools.product(*(range(len(a)) for a in axes)))


def _digest_files(obj: Any) -> Any:
    """``obj`` (a validated scene part) with every path replaced by its file's content hash."""
    if isinstance(obj, PurePath):
        digest = hashlib.sha256(Path(obj).read_bytes()).hexdigest()
        return f"sha256:{digest}{obj.suffix}"
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.replace(obj, **{f.name: _digest_files(getattr(obj, f.name))
                                           for f in dataclasses.fields(obj)
                                           if f.init and f.metadata.get("dump", True)})
    if isinstance(obj, tuple):
        return tuple(_digest_files(v) for v in obj)
    return obj


def scene_hash(spec: Any) -> str:
    """SHA-256 (hex) of a validated scene with its defaults filled in and its files' contents.

    Two scenes have the same hash exactly when they describe the same computation: the same
    values (floats compared bit for bit through their shortest round-trip repr), the same
    defaults and the same input files (by content, wherever they are stored).
    """
    doc = {"cache": CACHE_VERSION, "cutfem": __version__,
           "scene": scene_to_dict(_digest_files(spec))}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()
