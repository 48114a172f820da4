"""The study's table: one row per variant, every parameter and quantity a column.

``results.csv`` and ``results.json`` hold the same rows. Columns, in order: ``variant`` (its
index), the parameters (their labels, when the study gives labels), the quantities (a list of
numbers becomes one column per component, ``name[0]``, ``name[1]``...), ``status`` (``ok`` or
``failed``), ``error`` (empty when ok), ``seconds`` (the variant's wall time inside its task)
and ``hash`` (the variant's folder under ``variants/``). Floats are written with Python's
shortest round-trip representation, so reading the CSV gives back the exact numbers; lists and
tables are written as JSON; a missing value is an empty cell (``null`` in JSON).
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..io import to_jsonable, write_summary, write_text
from .quantities import lookup, scalar_columns
from .schema import StudySpec
from .variants import parse_key_path

#: Columns after the parameters and quantities.
TRAILING = ("status", "error", "seconds", "hash")


def _quantity_cells(spec: StudySpec, record: Mapping | None) -> dict[str, Any]:
    cells: dict[str, Any] = {}
    doc = None
    if record is not None and record.get("status") == "ok":
        doc = {**record.get("summary", {}), "energy": record.get("energy", {})}
    for q in spec.collect.quantities:
        value = lookup(doc, parse_key_path(q)) if doc is not None else None
        cells.update(scalar_columns(q, value))
    return cells


def table_rows(spec: StudySpec, records: Mapping[int, Mapping]) -> tuple[list[dict], list[str]]:
    """Rows (in variant order) and columns of the table from the variants' records."""
    per_variant = [(v, records.get(v.index)) for v in spec.variants]
    cells = [_quantity_cells(spec, rec) for _, rec in per_variant]
    qcols: list[str] = []
    for q in spec.collect.quantities:
        names = {c for cs in cells for c in cs if c == q or c.startswith(q + "[")}
        if any(c != q for c in names):
            n = max(int(c[len(q) + 1:-1]) for c in names if c != q) + 1
            qcols += [f"{q}[{i}]" for i in range(n)]
        else:
            qcols.append(q)
    columns = ["variant", *spec.parameters, *qcols, *TRAILING]
    rows = []
    for (v, rec), cs in zip(per_variant, cells, strict=True):
        rec = rec or {"status": "failed", "error": "not run"}
        row: dict[str, Any] = {"variant": v.index, **v.labels}
        row.update({c: cs.get(c) for c in qcols})
        row.update(status="ok" if rec.get("status") == "ok" else "failed",
                   error=rec.get("error") or "", seconds=rec.get("seconds"), hash=v.key)
        rows.append(row)
    return rows, columns


def csv_cell(value: Any) -> str:
    """How a value is written in ``results.csv``."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | tuple | Mapping):
        return json.dumps(to_jsonable(value), separators=(",", ":"))
    return str(value)


def csv_text(rows: Sequence[Mapping], columns: Sequence[str]) -> str:
    """The CSV text of the table (header line, then one line per row)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([csv_cell(r.get(c)) for c in columns])
    return buf.getvalue()


def write_tables(out: Path, spec: StudySpec, rows: list[dict], columns: list[str],
                 counts: dict, wall: float, scheduler: str) -> None:
    """Write ``results.csv`` and ``results.json`` atomically."""
    write_text(out / "results.csv", csv_text(rows, columns))
    values = {v.index: v.parameters for v in spec.variants}
    doc = {"study": spec.source, "scene": spec.scene_source,
           "parameters": list(spec.parameters),
           "quantities": list(spec.collect.quantities), "columns": columns,
           "counts": counts, "wall": wall, "scheduler": scheduler,
           "rows": [{**r, "values": values[r["variant"]]} for r in rows]}
    write_summary(out / "results.json", doc)


def read_results(out: str | Path) -> list[dict]:
    """The rows of a study's ``results.json``."""
    with open(Path(out) / "results.json", encoding="utf-8") as f:
        return json.load(f)["rows"]
