"""The validation report: one self-contained HTML page plus the same tables as Markdown.

``python -m cutfem.validation.report --out DIR [--quick]`` (or :func:`build_report`) runs every
case of :data:`cutfem.validation.runner.CASES` over P1 / P2 and element / fragment integration,
writes ``DIR/index.html`` (images embedded as base64 PNG), ``DIR/report.md``, per case the PNG
plots and ``DIR/<case>/<variant>.vtu`` + ``_surface.vtp`` (open in ParaView). The last section,
"Benchmarks", shows the latest figures of ``validation/bench/*.json``
(:mod:`cutfem.validation.bench_section`; the report does not run the benchmarks), plots in
``DIR/bench/``.

Every variant of every case (and the conditioning comparison) is one task of
:class:`cutfem.study.TaskRunner`: serially in this process by default, or with ``--workers N``
(``cutfem report --workers N``) on a local Dask cluster, or with ``--scheduler ADDRESS`` on a
running one. The report does not depend on where the tasks ran, apart from its timings, which
each task measures itself.
"""

from __future__ import annotations

import argparse
import html
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from cutfem.io import write_bytes
from cutfem.study import TaskFailure, TaskRunner

from .report_format import finish_plot as _finish
from .report_format import fmt as _fmt
from .report_format import html_table, md_table
from .report_format import png_base64 as _b64
from .report_format import pyplot as _plt
from .runner import (
    CASES,
    VARIANTS,
    CaseReport,
    CaseResult,
    load_case,
    pairwise_rates,
    pareto_front,
    summarize,
)
from .tasks import (
    ReportTask,
    VariantOutcome,
    picture_data,
    remeshing_rows,
    report_tasks,
    run_report_task,
)

COLORS = {"P1-element": "#1f77b4", "P1-fragment": "#17becf", "P2-element": "#d62728",
          "P2-fragment": "#ff7f0e"}
MARKERS = {"element": "s", "fragment": "o"}


# ---------------------------------------------------------------------------- formatting


def _status(v) -> str:
    if v.negative:
        return "pass (neg. control)" if v.within_tol else "FAIL (neg. control)"
    if not v.required and not math.isfinite(v.tol):
        return "info"
    if not v.required:
        return "pass" if v.within_tol else "beyond tol (not required)"
    return "pass" if v.within_tol else "FAIL"


def _rate_text(v) -> str:
    if isinstance(v.expected_rate, str):
        return v.expected_rate
    exp = "-" if v.expected_rate is None else f"{v.expected_rate:g}"
    obs = "-" if v.rate is None else f"{v.rate:.2f}"
    mark = "" if v.rate_ok is None else (" ok" if v.rate_ok else " OUT")
    return f"{obs} / {exp}{mark}"


def summary_rows(reports: list[CaseReport]) -> list[list[str]]:
    """Rows of the summary table (strings)."""
    rows = []
    for r in reports:
        rates = {v.order: [] for v in r.variants}
        for v in r.variants:
            if v.integration == "fragment" or not rates[v.order]:
                rates[v.order] = [_rate_text(v)]
        t1 = "-" if r.time_to_1pc is None else f"{r.time_to_1pc:.2f} s ({r.time_to_1pc_variant})"
        rows.append([r.name, f"{r.reference:.6g}", f"{_fmt(r.best_error)} ({r.best_variant})",
                     t1, "; ".join(rates.get(1, ["-"])), "; ".join(rates.get(2, ["-"])),
                     r.tol_text, "PASS" if r.passed else "FAIL"])
    return rows


SUMMARY_HEAD = ["case", "reference", "best error (variant)", "time to 1 % error",
                "P1 rate obs / exp (fragment)", "P2 rate obs / exp (fragment)", "tolerance",
                "result"]
LEVEL_HEAD = ["variant", "level", "cells", "DOFs", "value", "rel. error", "rate", "Newton",
              "CG its", "mesh+cut [s]", "setup [s]", "assembly [s]", "linear [s]", "total [s]"]
VARIANT_HEAD = ["variant", "finest error", "tolerance", "rate obs / exp", "status"]


def level_rows(r: CaseReport) -> list[list[str]]:
    rows = []
    for res in r.results:
        rates = pairwise_rates(res.levels)
        for lv, rate in zip(res.levels, rates, strict=True):
            t = lv.times
            rows.append([res.label, str(lv.level), "x".join(map(str, lv.cells)), str(lv.dofs),
                         f"{lv.value:.7g}", _fmt(lv.error), _fmt(rate, ".2f"), str(lv.newton),
                         str(lv.krylov), f"{t.get('mesh', 0) + t.get('cut', 0):.3f}",
                         f"{t.get('setup_problem', 0) + t.get('setup', 0):.3f}",
                         f"{t.get('assembly', 0):.3f}", f"{t.get('linear', 0):.3f}",
                         f"{lv.total_time:.3f}"])
        for n in res.notes:
            rows.append([res.label, "-", "-", "-", "-", n, "", "", "", "", "", "", "", ""])
    return rows


def extra_rows(r: CaseReport, names: dict) -> list[list[str]]:
    """Rows of the quantities a case reports beside its measured one (``REPORTED``: name ->
    label), per variant and level."""
    return [[res.label, str(lv.level), *(_fmt(lv.extra.get(k), ".4g") for k in names)]
            for res in r.results for lv in res.levels]


def variant_rows(r: CaseReport) -> list[list[str]]:
    return [[v.label, _fmt(v.final_error), _fmt(v.tol, ".0e") if math.isfinite(v.tol) else "-",
             _rate_text(v), _status(v)] for v in r.variants]






# ---------------------------------------------------------------------------- plots


def convergence_plot(r: CaseReport, path: Path) -> Path:
    """Relative error against element size, per variant, with the expected slopes."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    for res in r.results:
        lv = [x for x in res.levels if x.error > 0]
        if not lv:
            continue
        ax.loglog([x.h for x in lv], [x.error for x in lv], marker=MARKERS[res.integration],
                  color=COLORS[res.label], label=res.label)
    for v in r.variants:
        if isinstance(v.expected_rate, (int, float)) and v.integration == "fragment":
            res = next(x for x in r.results if x.label == v.label)
            lv = [x for x in res.levels if x.error > 0]
            if len(lv) >= 2:
                h = np.array([lv[0].h, lv[-1].h])
                e = lv[-1].error * (h / lv[-1].h) ** v.expected_rate
                ax.loglog(h, e, ls=":", color=COLORS[v.label], lw=1,
                          label=f"slope {v.expected_rate:g}")
    return _finish(plt, fig, ax, path, "element size h [model units]", r.name)




def accuracy_time_plot(r: CaseReport, path: Path) -> Path:
    """Error against wall time for every level of every variant; Pareto front marked."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    pts = []
    for res in r.results:
        lv = [x for x in res.levels if x.error > 0]
        if not lv:
            continue
        t = [x.total_time for x in lv]
        e = [x.error for x in lv]
        pts += list(zip(t, e, strict=True))
        ax.loglog(t, e, marker=MARKERS[res.integration], color=COLORS[res.label],
                  label=res.label)
    front = pareto_front(pts)
    if front:
        ax.loglog([p[0] for p in front], [p[1] for p in front], color="k", lw=2.5, alpha=0.35,
                  drawstyle="steps-post", label="Pareto front")
    ax.axhline(0.01, color="grey", ls="--", lw=0.8)
    return _finish(plt, fig, ax, path, "wall time per solve, incl. mesh + cut [s]",
                   f"{r.name}: accuracy vs time")


def render_picture(data: dict, path: Path, title: str = "") -> Path | None:
    """Off-screen pyvista picture of :func:`cutfem.validation.tasks.picture_data`."""
    try:
        import pyvista as pv
    except ImportError:                                   # pragma: no cover
        return None
    from cutfem.render import quiet_vtk

    quiet_vtk()
    pv.OFF_SCREEN = True
    tris = data["triangles"]
    faces = np.hstack([np.full((len(tris), 1), 3), tris]).ravel()
    poly = pv.PolyData(data["points"], faces)
    poly.point_data["|u|"] = data["dmag"]
    p = pv.Plotter(off_screen=True, window_size=(900, 420))
    p.add_mesh(poly, scalars="|u|", show_edges=True, edge_color="#444444", line_width=0.3,
               cmap="viridis", scalar_bar_args={"title": "|u|", "n_labels": 3})
    p.add_text(f"{title}  (displacement x {data['scale']:.3g})", font_size=9)
    p.view_vector(data.get("view", (0.25, -0.35, 1.0)), viewup=(0.0, 1.0, 0.0))
    p.camera.zoom(1.2)
    p.screenshot(str(path))
    p.close()
    return path


def picture(emb, disp: np.ndarray, path: Path, title: str = "") -> Path | None:
    """Off-screen pyvista picture of the deformed cut mesh (displacement scaled for view)."""
    return render_picture(picture_data(emb, disp), path, title)




# ---------------------------------------------------------------------------- remeshing
def remeshing_section(quick: bool) -> tuple[str, str] | None:
    """(html, markdown) of the conditioning comparison (:mod:`cutfem.validation.remeshing`)."""
    return format_remeshing(remeshing_rows(quick))


def format_remeshing(rows: list[dict] | str | None) -> tuple[str, str] | None:
    """(html, markdown) of the comparison's rows (a string: the error it failed with)."""
    if isinstance(rows, str) and rows.startswith("Not run"):    # a missing dependency
        return f"<p>{html.escape(rows)}</p>", rows
    if isinstance(rows, str):
        return f'<p class="failtext">{html.escape(rows)}</p>', f"**{rows}**"
    if not rows:
        return None
    head = list(rows[0].keys())
    body = [[_fmt(r.get(k), ".4g") if isinstance(r.get(k), float) else str(r.get(k, ""))
             for k in head] for r in rows]
    return html_table(head, body), md_table(head, body)


# ---------------------------------------------------------------------------- build
CSS = """body{font-family:sans-serif;max-width:1250px;margin:auto;padding:1em}
table{border-collapse:collapse;font-size:12px;margin:0.5em 0}
td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}th{background:#eee}
tr.fail td{color:#c00;font-weight:bold}.failtext{color:#c00;font-weight:bold}
tr.met td{color:#080}code{font-size:11px}
img{max-width:100%}.row{display:flex;gap:1em;flex-wrap:wrap}"""


def build_report(out: str | Path, quick: bool = False, progress: bool = True,
                 bench_dir: str | Path | None = None, scheduler: str = "serial",
                 workers: int | None = None) -> Path:
    """Run every case and write the report.

    Parameters
    ----------
    out : path
        Output directory (created).
    quick : bool
        Small refinement sequences (CI).
    progress : bool
        Show a tqdm bar on stderr (only when stderr is a terminal).
    bench_dir : path, optional
        Folder of the benchmark JSON files shown in the Benchmarks section (default
        ``validation/bench``). They are read, not rerun.
    scheduler : ``"serial"``, ``"local"`` or a Dask scheduler address
        Where the tasks (every variant of every case, and the conditioning comparison) run
        (:class:`cutfem.study.TaskRunner`). The report is the same apart from its timings.
    workers : int, optional
        Worker processes of the local cluster (default: the cores).

    Returns
    -------
    Path
        ``out/index.html``.
    """
    from tqdm import tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    tasks = report_tasks(quick)
    results: dict[str, list] = {name: [None] * len(VARIANTS) for name in CASES}
    reports: dict[str, CaseReport] = {}
    remeshing = None
    bar = tqdm(total=len(tasks), desc="validation", file=sys.stderr,
               disable=not (progress and sys.stderr.isatty()))
    done = failed = 0
    with TaskRunner(scheduler, workers) as runner:
        description = runner.description
        for i, outcome in runner.run(run_report_task, tasks):
            task = tasks[i]
            outcome = _as_outcome(task, outcome, TaskFailure)
            done += 1
            if task.kind == "remeshing":
                remeshing = format_remeshing(outcome[0])
            else:
                failed += any(n.startswith("FAILED") for n in outcome.result.notes)
                _write_files(out / task.name, outcome.files)
                results[task.name][VARIANTS.index((task.order, task.integration))] = outcome
                if all(r is not None for r in results[task.name]):
                    reports[task.name] = _finish_case(task.name, results.pop(task.name), out,
                                                      quick)
            bar.update(1)
            bar.set_postfix_str(f"done {done}, running {min(runner.threads, len(tasks) - done)}"
                                f", failed {failed}")
    bar.close()
    wall = time.perf_counter() - t_start
    _write(out, [reports[n] for n in CASES if reports.get(n) is not None], quick, wall,
           bench_dir, remeshing, description)
    return out / "index.html"


def _as_outcome(task: ReportTask, outcome, failure_type):
    """A finished task's outcome; a task whose worker failed becomes a failed variant (or a
    failed section), never a missing one."""
    if not isinstance(outcome, failure_type):
        return outcome
    msg = f"FAILED: {outcome.error}"
    if task.kind == "remeshing":
        return msg, 0.0
    return VariantOutcome(CaseResult(name=task.name, order=task.order,
                                     integration=task.integration, levels=[], notes=[msg]), 0.0)


def _write_files(folder: Path, files: dict[str, bytes]) -> None:
    if files:
        folder.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        write_bytes(folder / name, data)


def _finish_case(name: str, outcomes: list[VariantOutcome], out: Path, quick: bool):
    """Summary, plots and picture of a case whose variants have all finished."""
    case_dir = out / name
    results = [o.result for o in outcomes]
    try:
        rep = summarize(load_case(name), results, sum(o.seconds for o in outcomes), quick)
    except Exception as exc:                                     # pragma: no cover
        print(f"case {name} failed: {exc}", file=sys.stderr)
        return None
    case_dir.mkdir(parents=True, exist_ok=True)
    rep.files["convergence"] = convergence_plot(rep, case_dir / "convergence.png")
    rep.files["accuracy_time"] = accuracy_time_plot(rep, case_dir / "accuracy_time.png")
    pick = next((o for o in outcomes if o.result.label == "P2-fragment" and o.picture),
                next((o for o in outcomes if o.picture), None))
    if pick is not None:
        try:
            rep.files["picture"] = render_picture(pick.picture, case_dir / "deformed.png",
                                                  f"{name}, {pick.result.label}, finest level")
        except Exception as exc:                                 # pragma: no cover
            print(f"picture of {name} failed: {exc}", file=sys.stderr)
    return rep


def adaptive_report(out: Path, quick: bool) -> tuple[str, str]:
    """(html, markdown) of :mod:`validation.adaptive`; a failure is shown, never raised."""
    try:
        from .adaptive import adaptive_section

        return adaptive_section(out, quick)
    except Exception as exc:                                     # report, do not hide
        msg = f"adaptive section failed: {type(exc).__name__}: {exc}"
        return f'<p class="failtext">{html.escape(msg)}</p>', f"**{msg}**"


def benchmarks_section(out: Path, bench_dir: str | Path | None = None) -> tuple[str, str]:
    """(html, markdown) of the Benchmarks section; a failure is shown, never raised."""
    try:
        from .bench_section import bench_section

        return bench_section(out, bench_dir)
    except Exception as exc:                                     # report, do not hide
        msg = f"benchmarks section failed: {type(exc).__name__}: {exc}"
        return f'<p class="failtext">{html.escape(msg)}</p>', f"**{msg}**"


def _write(out: Path, reports: list[CaseReport], quick: bool, wall: float,
           bench_dir: str | Path | None = None, rem: tuple[str, str] | None = None,
           where: str = "serial") -> None:
    n_pass = sum(r.passed for r in reports)
    mode = "quick" if quick else "full"
    head = (f"{n_pass} of {len(reports)} cases pass; {mode} mode; wall time {wall:.0f} s on "
            f"{os.cpu_count()} cores ({where}). Errors are relative to the reference; rates are "
            "least-squares slopes of log(error) over log(h) on the last three levels (above "
            "the case's reference-accuracy floor). Expected rates: REFERENCES.md section 5. "
            "Timings include mesh generation and cutting (computed once per level in each process "
            "and charged to every variant); each variant's stage times are measured inside "
            "its task.")
    srows = summary_rows(reports)
    H = [f"<html><head><meta charset='utf-8'><title>cutfem validation</title>"
         f"<style>{CSS}</style></head><body><h1>cutfem validation report</h1>",
         f"<p>{html.escape(head)}</p>", "<h2>Summary</h2>",
         html_table(SUMMARY_HEAD, srows)]
    M = ["# cutfem validation report", "", head, "", "## Summary", "",
         md_table(SUMMARY_HEAD, srows), ""]
    if rem is not None:
        H += ["<h2>Conditioning: cut mesh vs conforming remeshing</h2>", rem[0]]
        M += ["## Conditioning: cut mesh vs conforming remeshing", "", rem[1], ""]
    for r in reports:
        mod_doc = __import__(f"{__package__}.cases.{r.name}", fromlist=["x"]).__doc__ or ""
        verdict = "PASS" if r.passed else "FAIL"
        H += [f"<h2 id='{r.name}'>{html.escape(r.title)} "
              f"<small>(REFERENCES {r.section}, {verdict})</small></h2>",
              f"<p><b>Measured:</b> {html.escape(r.quantity)}. <b>Reference:</b> "
              f"{r.reference:.7g} = {html.escape(r.reference_label)}. <b>Tolerance:</b> "
              f"{html.escape(r.tol_text)}. <b>Rates:</b> {html.escape(r.rate_note)}.</p>",
              f"<pre style='font-size:11px;white-space:pre-wrap'>{html.escape(mod_doc)}</pre>"]
        if not r.passed:
            H.append("<p class='failtext'>This case FAILS its stated tolerance or rate "
                     "check (see the red rows).</p>")
        H.append("<div class='row'>")
        for key in ("picture", "convergence", "accuracy_time"):
            b = _b64(r.files.get(key))
            if b:
                H.append(f"<img src='data:image/png;base64,{b}' alt='{key}'>")
        H.append("</div>")
        reported = getattr(sys.modules[f"{__package__}.cases.{r.name}"], "REPORTED", {})
        extra_head = ["variant", "level", *reported.values()]
        H += [html_table(VARIANT_HEAD, variant_rows(r)), html_table(LEVEL_HEAD, level_rows(r))]
        if reported:
            H.append(html_table(extra_head, extra_rows(r, reported)))
        H.append(f"<p>VTK files: {html.escape(r.name)}/&lt;variant&gt;.vtu and _surface.vtp; "
                 f"case wall time {r.wall:.1f} s.</p>")
        M += [f"## {r.title} (REFERENCES {r.section}, {verdict})", "",
              f"Measured: {r.quantity}. Reference: {r.reference:.7g} = {r.reference_label}. "
              f"Tolerance: {r.tol_text}. Rates: {r.rate_note}.", ""]
        if not r.passed:
            M += ["**This case FAILS its stated tolerance or rate check.**", ""]
        for key in ("picture", "convergence", "accuracy_time"):
            if r.files.get(key):
                M.append(f"![{key}]({r.name}/{Path(r.files[key]).name})")
        M += ["", md_table(VARIANT_HEAD, variant_rows(r)), "",
              md_table(LEVEL_HEAD, level_rows(r)), ""]
        if reported:
            M += [md_table(extra_head, extra_rows(r, reported)), ""]
        M += [f"Case wall time {r.wall:.1f} s.", ""]
    if any(r.name.endswith("_2d") for r in reports):
        from .two_d import section as two_d_section

        two_html, two_md = two_d_section(quick)
        H += ["<h2 id='two-dimensions'>Two dimensions: 2D against 3D</h2>", two_html]
        M += ["## Two dimensions: 2D against 3D", "", two_md, ""]
    adapt_html, adapt_md = adaptive_report(out, quick)
    H += ["<h2 id='adaptive'>Adaptive refinement at crack fronts</h2>", adapt_html]
    M += ["## Adaptive refinement at crack fronts", "", adapt_md, ""]
    bench_html, bench_md = benchmarks_section(out, bench_dir)
    H += ["<h2 id='benchmarks'>Benchmarks</h2>", bench_html]
    M += ["## Benchmarks", "", bench_md, ""]
    H.append("</body></html>")
    (out / "index.html").write_text("\n".join(H), encoding="utf-8")
    (out / "report.md").write_text("\n".join(M), encoding="utf-8")


def main(argv=None) -> int:
    """Command line: ``python -m cutfem.validation.report --out DIR [--quick]``."""
    ap = argparse.ArgumentParser(prog="python -m cutfem.validation.report", description=__doc__)
    ap.add_argument("--out", required=True, help="output directory")
    ap.add_argument("--quick", action="store_true", help="small refinement sequences (CI)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--bench-dir", default=None,
                    help="folder of the benchmark JSON files (default validation/bench)")
    ap.add_argument("--workers", type=int, default=None,
                    help="run on a local Dask cluster of N worker processes")
    ap.add_argument("--scheduler", default=None,
                    help="run on a running Dask scheduler (tcp://host:8786)")
    args = ap.parse_args(argv)
    scheduler = args.scheduler or ("local" if args.workers else "serial")
    path = build_report(args.out, quick=args.quick, progress=not args.no_progress,
                        bench_dir=args.bench_dir, scheduler=scheduler, workers=args.workers)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
