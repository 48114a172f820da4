"""Plots of a study: every numeric quantity against every parameter, ``DIR/plots/*.png``.

One picture per (quantity column, parameter), named ``<quantity>__<parameter>.png`` (characters
other than letters, digits, ``.``, ``-`` and ``_`` become ``_``). With several parameters, one
line per combination of the others (a scatter when there are more than eight); a parameter
whose values are lists (points of a cut, say) is plotted only through its ``labels``. Failed
variants appear as red dashed lines at their parameter value. The folder is replaced as a
whole (atomically), so it never mixes pictures of two runs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..io import atomic_output_dir
from .schema import StudySpec

MAX_LINES = 8


def _is_number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _plottable_parameter(rows: Sequence[dict], name: str) -> bool:
    vals = [r[name] for r in rows]
    return all(_is_number(v) for v in vals) or all(isinstance(v, str) for v in vals)


def _numeric_columns(rows: Sequence[dict], columns: Sequence[str]) -> list[str]:
    ok = [r for r in rows if r["status"] == "ok"]
    return [c for c in columns
            if sum(_is_number(r.get(c)) for r in ok) >= 1
            and all(r.get(c) is None or _is_number(r.get(c)) for r in ok)]


def file_name(quantity: str, parameter: str) -> str:
    """Picture name of a quantity against a parameter."""
    clean = re.compile(r"[^A-Za-z0-9._-]")
    return f"{clean.sub('_', quantity)}__{clean.sub('_', parameter)}.png"


def write_plots(folder: Path, spec: StudySpec, rows: list[dict]) -> list[Path]:
    """Write the pictures into ``folder`` (replaced as a whole); returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = [p for p in spec.parameters if _plottable_parameter(rows, p)]
    skip = {"variant", "seconds", *spec.parameters}
    qcols = _numeric_columns(rows, [c for c in rows[0] if c not in skip]) if rows else []
    names = []
    with atomic_output_dir(folder) as tmp:
        for q in qcols:
            for p in params:
                fig = _figure(plt, rows, q, p, [o for o in spec.parameters if o != p])
                name = file_name(q, p)
                fig.savefig(Path(tmp) / name, dpi=90)
                plt.close(fig)
                names.append(name)
    return [folder / n for n in names]


def _figure(plt, rows: list[dict], q: str, p: str, others: list[str]):
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    categorical = isinstance(rows[0][p], str)
    order = list(dict.fromkeys(r[p] for r in rows))

    def xpos(v):
        return order.index(v) if categorical else v

    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(repr(r[o]) for o in others), []).append(r)
    scatter = len(groups) > MAX_LINES
    for key, members in groups.items():
        pts = sorted((xpos(r[p]), r[q]) for r in members
                     if r["status"] == "ok" and _is_number(r.get(q)))
        if not pts:
            continue
        label = ", ".join(f"{o} = {k}" for o, k in zip(others, key, strict=True)) or None
        if scatter:
            ax.plot([x for x, _ in pts], [y for _, y in pts], "o", ms=4, color="C0")
        else:
            ax.plot([x for x, _ in pts], [y for _, y in pts], "o-", ms=4, label=label)
    failed = sorted({xpos(r[p]) for r in rows if r["status"] != "ok"})
    for i, x in enumerate(failed):
        ax.axvline(x, color="red", ls="--", lw=1, label="failed" if i == 0 else None)
    if categorical:
        ax.set_xticks(range(len(order)), [str(o) for o in order], rotation=30, ha="right")
    ax.set_xlabel(p)
    ax.set_ylabel(q)
    ax.set_title(f"{q} against {p}", fontsize=10)
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
