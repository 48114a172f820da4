"""The validation report's tasks: every variant of every case, and the conditioning comparison.

Each task runs wherever :class:`cutfem.study.TaskRunner` puts it (this process, a local Dask
cluster, a remote one) and returns only small, plain data: the variant's measurements, its VTK
files as bytes and the arrays of its picture, never the embedded mesh itself (pickling the
exact cutting state costs more than the smaller cases take to run). The report is assembled
from these outcomes in the calling process, the same way whatever the scheduler.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .runner import CASES, VARIANTS, CaseResult, run_variant, save_artifact


@dataclass(frozen=True)
class ReportTask:
    """One task: a variant of a case (``kind = "case"``) or the conditioning comparison
    (``kind = "remeshing"``)."""

    kind: str
    quick: bool
    name: str = ""
    order: int = 0
    integration: str = ""


@dataclass
class VariantOutcome:
    """A finished variant: its result (without the mesh), wall seconds inside the task, its
    VTK files (name -> bytes) and the arrays of its picture (:func:`picture_data`)."""

    result: CaseResult
    seconds: float
    files: dict[str, bytes] = field(default_factory=dict)
    picture: dict | None = None


def report_tasks(quick: bool) -> list[ReportTask]:
    """Every task of the report: the conditioning comparison (the longest task, so that it
    does not finish last on a cluster), then every variant of every case."""
    return [ReportTask("remeshing", quick)] + [ReportTask("case", quick, name, order, integ)
                                              for name in CASES for order, integ in VARIANTS]


def run_report_task(task: ReportTask) -> Any:
    """A :class:`VariantOutcome`, or for the remeshing task ``(rows or error text, seconds)``."""
    t0 = time.perf_counter()
    if task.kind == "remeshing":
        return remeshing_rows(task.quick), time.perf_counter() - t0
    res = run_variant(task.name, task.order, task.integration, task.quick)
    files, pic = {}, None
    if res.artifact is not None:
        emb, disp = res.artifact
        files = _vtk_bytes(res)
        pic = picture_data(emb, disp)
        res.artifact = None
    return VariantOutcome(res, time.perf_counter() - t0, files, pic)


def _vtk_bytes(res: CaseResult) -> dict[str, bytes]:
    with tempfile.TemporaryDirectory() as tmp:
        save_artifact(res, tmp)
        return {p.name: p.read_bytes() for p in sorted(Path(tmp).iterdir())}


def picture_data(emb, disp: np.ndarray) -> dict:
    """What the report's picture draws: the deformed material surface (displacement scaled
    for view), ``|u|`` at its vertices, and the scale; a 2D mesh's material triangles seen from
    above (:func:`cutfem.validation.two_d.picture_data`)."""
    rest = emb.mesh.p.T
    if rest.shape[1] == 2:
        from .two_d import picture_data as planar_picture_data

        return planar_picture_data(emb, disp)
    size = float(np.max(rest.max(0) - rest.min(0)))
    dmax = float(np.max(np.linalg.norm(disp, axis=1))) if len(disp) else 0.0
    scale = 0.0 if dmax == 0 else min(1.0, 0.1 * size / dmax) if dmax > 0.1 * size else \
        0.1 * size / dmax
    pts, tris = emb.surface(rest + scale * disp)
    s = emb.material_surface()
    dmag = np.linalg.norm(np.einsum("nk,nkd->nd", s.vertex_bary,
                                    disp[s.element_nodes[s.vertex_element]]), axis=1)
    return {"points": np.asarray(pts, float), "triangles": np.asarray(tris), "dmag": dmag,
            "scale": scale}


def remeshing_rows(quick: bool) -> list[dict] | str | None:
    """The conditioning comparison's rows, the error text if it failed, None if absent."""
    try:
        from . import remeshing
    except ImportError:
        return None
    try:
        return remeshing.remeshing_table(quick)
    except ImportError as exc:                                   # a missing dependency: say so
        return f"Not run: {exc}."
    except Exception as exc:                                     # report, do not hide
        return f"remeshing_table failed: {type(exc).__name__}: {exc}"
