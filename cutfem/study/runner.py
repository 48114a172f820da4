"""Running a study: every variant one task, results cached per variant, table and plots.

:func:`run_study` is the Python entry point (``cutfem study`` uses it)::

    result = run_study("docs/examples/dcb_study.toml", out="out/dcb-study", scheduler="serial")
    result.rows[0]["energy.strain"]

The output directory ``DIR`` holds (``docs/study.md``)::

    DIR/.cutfem-study            marker: this directory was written by ``cutfem study``
    DIR/results.csv              one row per variant: parameters, quantities, status, error
    DIR/results.json             the same rows as JSON, with the study's counts and wall time
    DIR/variants/<key>/          per variant: variant.json (status, energy, seconds),
                                 summary.json and, with collect.outputs, the run's usual files
    DIR/plots/*.png              every quantity against every parameter

A variant is cached under the first 16 hex digits of its scene hash
(:func:`cutfem.study.variants.scene_hash`), so a study that was interrupted, or rerun with more
values, computes only the variants it does not have. A variant that fails with a cutfem error
(bad input, a piece without support, Newton not converging) is recorded with its error and
cached like a result (it would fail again); one that fails for any other reason (an internal
error, a worker that died) is recorded but not cached, so a rerun tries it again.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import CutfemError, StudyError
from ..io import atomic_output_dir, read_summary, to_jsonable, write_summary
from ..progress import Progress, as_progress
from ..scene import Scene
from ..version import __version__
from .execute import TaskFailure, TaskRunner
from .plots import write_plots
from .schema import StudySpec, Variant, load_study, validate_study_dict
from .tables import table_rows, write_tables

#: Marker file of a study directory (a directory without it is never written into).
STUDY_MARKER = ".cutfem-study"


@dataclass(frozen=True)
class VariantTask:
    """What a worker needs to run one variant: its scene and where to write its files."""

    scene: Any
    out: str | None = None


def run_variant(task: VariantTask) -> dict:
    """Run one variant's scene; return its record (never raises for a failed simulation).

    The record is ``{"status": "ok", "summary": ..., "energy": {"strain", "potential"},
    "seconds": ...}`` or ``{"status": "failed", "error": "...", "cacheable": bool, ...}``.
    """
    t0 = time.perf_counter()
    try:
        result = Scene(task.scene).run(out=task.out, progress="quiet")
        energy = {"strain": float(result.problem.elastic.energy(result.u)),
                  "potential": float(result.problem.energy(result.u))}
        summary = to_jsonable(result.summary)
    except CutfemError as exc:
        return _failure(exc, True, t0)
    except Exception as exc:                        # an internal error: recorded, not cached
        return _failure(exc, False, t0)
    return {"status": "ok", "summary": summary, "energy": to_jsonable(energy),
            "seconds": time.perf_counter() - t0, "outputs": task.out is not None}


def _failure(exc: BaseException, cacheable: bool, t0: float) -> dict:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return {"status": "failed", "error": f"{type(exc).__name__}: {text}",
            "cacheable": cacheable, "seconds": time.perf_counter() - t0, "outputs": False}


@dataclass
class StudyResult:
    """The outcome of :func:`run_study`.

    Attributes
    ----------
    spec : StudySpec
    rows : list of dict
        One per variant, in variant order: ``variant``, the parameters, the quantities,
        ``status`` (``"ok"`` or ``"failed"``), ``error``, ``seconds``, ``hash``.
    columns : list of str
        The column order of ``results.csv``.
    out : Path
    computed, cached : int
        Variants run by this call, and variants taken from ``DIR/variants``.
    failed : int
    wall : float
        Seconds of the whole call.
    scheduler : str
        Where the variants ran.
    plots : list of Path
    """

    spec: StudySpec
    rows: list[dict]
    columns: list[str]
    out: Path
    computed: int
    cached: int
    failed: int
    wall: float
    scheduler: str
    plots: list[Path] = field(default_factory=list)


def as_study(study: StudySpec | Mapping | str | os.PathLike,
             base_dir: str | os.PathLike | None = None) -> StudySpec:
    """A validated study from a spec, a study file name or nested dicts."""
    if isinstance(study, StudySpec):
        return study
    if isinstance(study, Mapping):
        return validate_study_dict(study, base_dir=base_dir)
    return load_study(study)


def run_study(study: StudySpec | Mapping | str | os.PathLike, out: str | os.PathLike,
              scheduler: str | None = None, workers: int | None = None,
              progress: Progress | str | bool | None = None,
              base_dir: str | os.PathLike | None = None) -> StudyResult:
    """Run every variant of a study (those not cached in ``out``) and write its table and plots.

    Parameters
    ----------
    study : StudySpec, path of a study file, or the study as nested dicts
    out : path
        The study directory (created, with its parents). An existing non-empty directory
        must have been written by a study (it holds the variant cache).
    scheduler : ``"local"``, ``"serial"`` or a Dask scheduler address, optional
        Default: the study's ``run.scheduler``.
    workers : int, optional
        Worker processes of the local cluster (default: ``run.workers``, else the cores).
    progress : Progress, level name or bool
        A bar with the variants done, running and failed (on a terminal only).
    base_dir : path, optional
        Directory of a dict study's relative file names (default: the current one).

    Returns
    -------
    StudyResult

    Raises
    ------
    StudyError
        A bad study, an unusable ``out``, a scheduler that cannot be reached.
    """
    t0 = time.perf_counter()
    spec = as_study(study, base_dir)
    prog = as_progress(progress)
    out = _prepare_dir(Path(out))
    sched = scheduler or spec.run.scheduler
    n_workers = workers or spec.run.workers
    if n_workers is not None and (isinstance(n_workers, bool) or not isinstance(n_workers, int)
                                  or n_workers < 1):
        raise StudyError(f"workers: expected a positive integer, got {n_workers!r}")
    records: dict[int, dict] = {}
    todo = []
    for v in spec.variants:
        rec = _cached(out, v, spec.collect.outputs)
        if rec is None:
            todo.append(v)
        else:
            records[v.index] = rec
    n_cached = len(records)
    prog.message(f"study {spec.source}: {len(spec.variants)} variants, {n_cached} cached, "
                 f"{len(todo)} to run")
    description = "cache"
    if todo:
        with TaskRunner(sched, n_workers) as runner:
            description = runner.description
            prog.message(f"running on {description}")
            _run_todo(runner, todo, spec, out, records, prog, n_cached)
    rows, columns = table_rows(spec, records)
    n_failed = sum(r["status"] != "ok" for r in rows)
    wall = time.perf_counter() - t0
    counts = {"variants": len(rows), "ok": len(rows) - n_failed, "failed": n_failed,
              "computed": len(todo), "cached": n_cached}
    write_tables(out, spec, rows, columns, counts, wall, description)
    plots = []
    if spec.collect.plots:
        plots = write_plots(out / "plots", spec, rows)
    return StudyResult(spec=spec, rows=rows, columns=columns, out=out, computed=len(todo),
                       cached=n_cached, failed=n_failed, wall=wall, scheduler=description,
                       plots=plots)


def _run_todo(runner: TaskRunner, todo: list[Variant], spec: StudySpec, out: Path,
              records: dict, prog: Progress, n_cached: int) -> None:
    """Run the variants of ``todo`` (one task per distinct scene) and store their records."""
    total = n_cached + len(todo)
    want_files = spec.collect.outputs
    same: dict[str, list[Variant]] = {}
    for v in todo:                        # variants with the same scene are computed once
        same.setdefault(v.hash, []).append(v)
    first = [group[0] for group in same.values()]
    tasks = [VariantTask(v.scene, str(out / "variants" / v.key) if want_files else None)
             for v in first]
    done = failed = 0
    left = len(first)
    with prog.bar(total, "variants", unit="variant") as bar:
        bar.update(n_cached)
        bar.set_postfix_str(_status(n_cached, min(runner.threads, left), 0))
        for i, rec in runner.run(run_variant, tasks, keys=[v.key for v in first]):
            group = same[first[i].hash]
            if isinstance(rec, TaskFailure):
                rec = {"status": "failed", "error": rec.error, "cacheable": False,
                       "seconds": None, "outputs": False}
            _store(out, group[0], rec)
            for v in group:
                records[v.index] = rec
                prog.message(f"variant {v.index} ({_params(v)}): {_outcome(rec)}")
            done += len(group)
            left -= 1
            failed += len(group) * (rec["status"] != "ok")
            bar.update(len(group))
            bar.set_postfix_str(_status(done + n_cached, min(runner.threads, left), failed))


def _outcome(rec: dict) -> str:
    what = "ok" if rec["status"] == "ok" else f"FAILED ({rec['error']})"
    seconds = rec.get("seconds")
    return what + (f", {seconds:.2f} s" if seconds is not None else "")


def _status(done: int, running: int, failed: int) -> str:
    return f"done {done}, running {running}, failed {failed}"


def _params(v: Variant) -> str:
    return ", ".join(f"{k} = {x!r}" for k, x in v.labels.items())


# --------------------------------------------------------------------------- the directory


def _prepare_dir(out: Path) -> Path:
    """Create the study directory (with its marker); refuse one that a study did not write."""
    if out.exists() and not out.is_dir():
        raise StudyError(f"{out}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not (out / STUDY_MARKER).exists():
        raise StudyError(f"{out}: exists, is not empty and was not written by cutfem study "
                         f"(no {STUDY_MARKER} file); choose another directory or empty it")
    try:
        (out / "variants").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StudyError(f"{out}: cannot create the study directory: {exc}") from None
    marker = out / STUDY_MARKER
    if not marker.exists():
        marker.write_text("written by cutfem study; variants/ caches every variant's result\n")
    return out


def _cached(out: Path, v: Variant, want_files: bool) -> dict | None:
    """The cached record of a variant, or None when it must run (again)."""
    folder = out / "variants" / v.key
    try:
        rec = json.loads((folder / "variant.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(rec, dict) or rec.get("hash") != v.hash:
        return None
    if rec.get("status") == "ok":
        if want_files and not rec.get("outputs"):
            return None
        try:
            rec["summary"] = read_summary(folder / "summary.json")
        except (OSError, ValueError):
            return None
        return rec
    return rec if rec.get("cacheable") else None


def _store(out: Path, v: Variant, rec: dict) -> None:
    """Write a variant's record into ``DIR/variants/<key>/`` (``variant.json`` last)."""
    folder = out / "variants" / v.key
    meta = {k: val for k, val in rec.items() if k != "summary"}
    meta.update(hash=v.hash, parameters=v.parameters, labels=v.labels,
                cutfem_version=__version__)
    if rec["status"] == "ok" and rec.get("outputs") and folder.is_dir():
        if not (folder / "summary.json").exists():
            write_summary(folder / "summary.json", rec["summary"])
        write_summary(folder / "variant.json", meta)
        return
    meta["outputs"] = False                 # this folder holds the record only, no run files
    with atomic_output_dir(folder) as tmp:
        if rec["status"] == "ok":
            write_summary(Path(tmp) / "summary.json", rec["summary"])
        write_summary(Path(tmp) / "variant.json", meta)
