"""One format for every benchmark's JSON, so the report can read them all the same way.

Each script calls :func:`write` once at the end. The file ``<script>.json`` beside the script
holds::

    {"bench": "bench_cut_scaling", "title": "...", "command": "python validation/bench/...",
     "date": "2026-12-12T14:00:00", "machine": {...},
     "columns": [["tets", "tetrahedra"], ["cpu_s", "CPU s"], ...],   # table order and labels
     "rows": [{...}, ...],
     "targets": [{"what": "...", "target": "...", "measured": "...", "met": true}],
     "scaling": [{"x": "cut_tets", "y": "cpu_s", "label": "...", "exponent": 0.97}]}

``scaling`` entries are what the report plots on log-log axes with the fitted exponent.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cutfem.io.atomic import write_text


def fit_exponent(x: Sequence[float], y: Sequence[float]) -> float | None:
    """Least-squares slope of log y against log x (None with fewer than two usable points)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = (x > 0) & (y > 0) & np.isfinite(x) & np.isfinite(y)
    if np.count_nonzero(keep) < 2 or np.ptp(np.log(x[keep])) == 0:
        return None
    return float(np.polyfit(np.log(x[keep]), np.log(y[keep]), 1)[0])


def machine() -> dict:
    """What the figures were measured on."""
    import numpy
    import scipy
    import skfem

    return {"machine": platform.machine(), "processor": platform.processor(),
            "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": numpy.__version__, "scipy": scipy.__version__,
            "scikit-fem": getattr(skfem, "__version__", "?")}


def scaling(rows: list[dict], x: str, y: str, label: str) -> dict:
    """A scaling entry: the fitted exponent of ``rows[*][y]`` against ``rows[*][x]``."""
    return {"x": x, "y": y, "label": label,
            "exponent": fit_exponent([r[x] for r in rows], [r[y] for r in rows])}


def write(script: str, *, title: str, columns: list[tuple[str, str]], rows: list[dict],
          targets: list[dict] | None = None, scalings: list[dict] | None = None,
          extra: dict | None = None) -> Path:
    """Write ``<script>.json`` atomically beside ``script`` (pass ``__file__``)."""
    path = Path(script).with_suffix(".json")
    doc = {"bench": path.stem, "title": title,
           "command": "python " + " ".join([f"validation/bench/{Path(script).name}",
                                            *sys.argv[1:]]),
           "date": datetime.datetime.now().isoformat(timespec="seconds"),
           "machine": machine(), "columns": [list(c) for c in columns], "rows": rows,
           "targets": targets or [], "scaling": scalings or [], **(extra or {})}
    write_text(path, json.dumps(doc, indent=2, default=_plain))
    return path


def _plain(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
