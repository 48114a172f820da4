"""Quantities a study collects: key paths into a variant's record (``summary.json`` + energy).

A quantity is a key path like those of the scene (``counts.pieces``, ``timings.total``,
``probes.tip.displacement``, ``probes.tip.displacement[1]``, ``newton[0].iterations``,
``energy.strain``) into the variant's record: the run's ``summary.json`` (``docs/outputs.md``)
plus ``energy`` (computed in the variant's task from the final state: ``strain``, the stored
elastic energy, and ``potential``, the total potential energy with the loads at their full
value). A value that is a list of numbers becomes one column per component (``name[0]``,
``name[1]``, ...).

The first levels of the record are checked before the study runs (:func:`check_quantity`),
so that a misspelt quantity is an error with a suggestion, not a column of blanks.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ..scene.validator import suggest
from .variants import Token, format_key_path

#: Keys of the record that a quantity may start with, and (where the set of keys is fixed)
#: the keys below them (``docs/outputs.md``).
SECTIONS: dict[str, tuple[str, ...] | None] = {
    "counts": ("elements", "nodes", "pieces", "original_elements", "original_nodes",
               "cut_elements", "dofs", "dropped_pieces"),
    "timings": ("mesh", "cut", "assemble", "solve", "output", "total"),
    "energy": ("strain", "potential"),
    "volume": ("material", "pieces"),
    "solve": ("kind", "mass_matrix", "newton_loop", "steps", "converged", "solver_timings"),
    "probes": None,
    "cuts": None,
    "newton": None,
    "frames": None,
}

#: Columns whose values are wall-clock times (they differ between runs of the same study).
TIMING_PREFIXES = ("timings.", "solve.solver_timings.", "seconds")


def is_timing(column: str) -> bool:
    """True for a column that holds wall-clock seconds (``timings.*``, solver timings)."""
    return column.startswith(TIMING_PREFIXES) or ".seconds" in column


def check_quantity(tokens: Sequence[Token], probe_names: Sequence[str]) -> str | None:
    """Why ``tokens`` cannot be a quantity of a run of a scene with these probes, or None."""
    head = tokens[0]
    if head not in SECTIONS:
        return f"unknown quantity section {head!r}" + suggest(str(head), list(SECTIONS))
    keys = SECTIONS[head]
    if len(tokens) == 1:
        return None if head == "volume" else (
            f"{head!r} is a section; name a value in it (for example {_example(head)})")
    second = tokens[1]
    if keys is not None:
        if not isinstance(second, str) or second not in keys:
            return f"unknown key {second!r} in {head}" + suggest(str(second), list(keys))
        return None
    if head == "probes":
        if second not in probe_names:
            known = ", ".join(repr(p) for p in probe_names) or "none"
            return (f"no probe named {second!r} in the scene (probes: {known})"
                    + suggest(str(second), list(probe_names)))
        if len(tokens) < 3 or tokens[2] not in ("displacement", "point"):
            return (f"a probe quantity is probes.{second}.displacement (or .point), optionally "
                    "with a component index such as [1]")
        return None
    if not isinstance(second, int):
        return f"{head} is a list: give an index, for example {head}[0]"
    return None


def _example(head: str) -> str:
    keys = SECTIONS.get(head)
    return f"{head}.{keys[0]}" if keys else f"{head}[0]"


def lookup(record: Mapping, tokens: Sequence[Token]) -> Any:
    """The value at ``tokens`` in ``record``, or None where the record has no such entry."""
    node: Any = record
    for tok in tokens:
        if isinstance(tok, int):
            if not isinstance(node, list | tuple) or tok >= len(node):
                return None
        elif not isinstance(node, Mapping) or tok not in node:
            return None
        node = node[tok]
    return node


def scalar_columns(name: str, value: Any) -> dict[str, Any]:
    """Columns of one quantity: ``{name: scalar}``, one per component of a list of numbers,
    or ``{name: None}`` for a value that is missing or not a scalar (a table, say)."""
    if _is_scalar(value):
        return {name: value}
    if isinstance(value, list | tuple) and value and all(_is_scalar(v) for v in value):
        return {f"{name}[{i}]": v for i, v in enumerate(value)}
    return {name: None}


def _is_scalar(value: Any) -> bool:
    if isinstance(value, bool | str):
        return True
    return isinstance(value, int | float) and math.isfinite(value)


def quantity_name(tokens: Sequence[Token]) -> str:
    """The column name of a quantity (its key path)."""
    return format_key_path(tokens)
