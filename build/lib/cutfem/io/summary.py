"""``summary.json``: the machine-readable record of a run, written atomically.

Values are converted to plain JSON: numpy scalars to numbers, numpy arrays and tuples to
(nested) lists, paths to strings. A NaN or an infinity anywhere is an error
(:class:`~cutfem.io.atomic.OutputError` naming the key path) rather than the invalid JSON token
``NaN`` that Python's :mod:`json` would otherwise write.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from .atomic import OutputError, write_text


def to_jsonable(value: Any, where: str = "summary") -> Any:
    """Convert ``value`` to JSON-compatible Python objects, rejecting NaN and infinity.

    Parameters
    ----------
    value
        Mappings with string keys, lists, tuples, numpy arrays and scalars, numbers, strings,
        booleans, ``None``, paths and dataclass instances (sets are refused: no order).
    where
        Key path used in error messages.

    Raises
    ------
    OutputError
        For non-finite numbers, non-string keys and unsupported types.
    """
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.generic):
        return to_jsonable(value.item(), where)
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise OutputError(f"{where}: {value} is not a finite number; JSON cannot hold it")
        return float(value)
    if isinstance(value, PurePath):
        return str(value)
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), where)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_jsonable({f.name: getattr(value, f.name) for f in dataclasses.fields(value)},
                           where)
    if isinstance(value, Mapping):
        return {_key(k, where): to_jsonable(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise OutputError(f"{where}: cannot write a {type(value).__name__} to JSON")


def _key(key: Any, where: str) -> str:
    if not isinstance(key, str):
        raise OutputError(f"{where}: keys must be strings, got {key!r}")
    return key


def write_summary(path: str | os.PathLike, summary: Mapping[str, Any]) -> Path:
    """Write ``summary`` as indented JSON to ``path`` atomically.

    Nothing is written when a value cannot be converted (see :func:`to_jsonable`).
    """
    data = to_jsonable(summary)
    text = json.dumps(data, indent=2, allow_nan=False, ensure_ascii=False) + "\n"
    return write_text(path, text)


def read_summary(path: str | os.PathLike) -> dict[str, Any]:
    """Read a ``summary.json`` back into a dict."""
    with open(path, encoding="utf-8") as f:
        return json.load(f)
