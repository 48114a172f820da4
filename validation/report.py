"""The validation report: one self-contained HTML page plus the same tables as Markdown.

``python -m cutfem.validation.report --out DIR [--quick]`` (or :func:`build_report`) runs every
case of :data:`cutfem.validation.runner.CASES` over P1 / P2 and element / fragment integration,
writes ``DIR/index.html`` (images embedded as base64 PNG), ``DIR/report.md``, per case the PNG
plots and ``DIR/<case>/<variant>.vtu`` + ``_surface.vtp`` (open in ParaView). The last section,
"Benchmarks", shows the latest figures of ``validation/bench/*.json``
(:mod:`cutfem.validation.bench_section`; the report does not run the benchmarks), plots in
``DIR/bench/``.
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

from .report_format import finish_plot as _finish
from .report_format import fmt as _fmt
from .report_format import html_table, md_table
from .report_format import png_base64 as _b64
from .report_format import pyplot as _plt
from .runner import CASES, VARIANTS, CaseReport, pairwise_rates, pareto_front, run_case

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


def picture(emb, disp: np.ndarray, path: Path, title: str = "") -> Path | None:
    """Off-screen pyvista picture of the deformed cut mesh (displacement scaled for view)."""
    try:
        import pyvista as pv
    except ImportError:                                   # pragma: no cover
        return None
    from cutfem.render import quiet_vtk

    quiet_vtk()
    pv.OFF_SCREEN = True
    rest = emb.mesh.p.T
    if rest.shape[1] == 2:                                # a 2D mesh: its material triangles
        from .two_d import picture_data

        d = picture_data(emb, disp)
        pts, tris, dmag, scale = d["points"], d["triangles"], d["dmag"], d["scale"]
    else:
        size = float(np.max(rest.max(0) - rest.min(0)))
        dmax = float(np.max(np.linalg.norm(disp, axis=1))) if len(disp) else 0.0
        scale = 0.0 if dmax == 0 else min(1.0, 0.1 * size / dmax) if dmax > 0.1 * size else \
            0.1 * size / dmax
        pts, tris = emb.surface(rest + scale * disp)
        s = emb.material_surface()
        dmag = np.linalg.norm(np.einsum("nk,nkd->nd", s.vertex_bary,
                                        disp[s.element_nodes[s.vertex_element]]), axis=1)
    faces = np.hstack([np.full((len(tris), 1), 3), tris]).ravel()
    poly = pv.PolyData(np.asarray(pts, float), faces)
    poly.point_data["|u|"] = dmag
    p = pv.Plotter(off_screen=True, window_size=(900, 420))
    p.add_mesh(poly, scalars="|u|", show_edges=True, edge_color="#444444", line_width=0.3,
               cmap="viridis", scalar_bar_args={"title": "|u|", "n_labels": 3})
    p.add_text(f"{title}  (displacement x {scale:.3g})", font_size=9)
    p.view_vector((0.0, 0.0, 1.0) if rest.shape[1] == 2 else (0.25, -0.35, 1.0),
                  viewup=(0.0, 1.0, 0.0))
    p.camera.zoom(1.2)
    p.screenshot(str(path))
    p.close()
    return path


# ---------------------------------------------------------------------------- remeshing
def remeshing_section(quick: bool) -> tuple[str, str] | None:
    """(html, markdown) of the conditioning comparison (:mod:`cutfem.validation.remeshing`)."""
    try:
        from . import remeshing
    except ImportError:
        return None
    try:
        rows = remeshing.remeshing_table(quick)
    except ImportError as exc:                                   # a missing dependency: say so
        msg = f"Not run: {exc}."
        return f"<p>{html.escape(msg)}</p>", msg
    except Exception as exc:                                     # report, do not hide
        msg = f"remeshing_table failed: {type(exc).__name__}: {exc}"
        return f'<p class="failtext">{html.escape(msg)}</p>', f"**{msg}**"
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
                 bench_dir: str | Path | None = None) -> Path:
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

    Returns
    -------
    Path
        ``out/index.html``.
    """
    from tqdm import tqdm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    bar = tqdm(total=len(CASES) * len(VARIANTS), desc="validation", file=sys.stderr,
               disable=not (progress and sys.stderr.isatty()))
    reports: list[CaseReport] = []
    for name in CASES:
        bar.set_postfix_str(name)
        case_dir = out / name
        try:
            rep = run_case(name, quick=quick, out_dir=case_dir,
                           on_variant=lambda _lab: bar.update(1))
        except Exception as exc:                                 # pragma: no cover
            print(f"case {name} failed: {exc}", file=sys.stderr)
            continue
        case_dir.mkdir(parents=True, exist_ok=True)
        rep.files["convergence"] = convergence_plot(rep, case_dir / "convergence.png")
        rep.files["accuracy_time"] = accuracy_time_plot(rep, case_dir / "accuracy_time.png")
        pick = next((r for r in rep.results if r.label == "P2-fragment" and r.artifact),
                    next((r for r in rep.results if r.artifact), None))
        if pick is not None:
            try:
                rep.files["picture"] = picture(*pick.artifact, case_dir / "deformed.png",
                                               f"{name}, {pick.label}, finest level")
            except Exception as exc:                             # pragma: no cover
                print(f"picture of {name} failed: {exc}", file=sys.stderr)
        for r in rep.results:
            r.artifact = None
        reports.append(rep)
    bar.close()
    wall = time.perf_counter() - t_start
    _write(out, reports, quick, wall, bench_dir)
    return out / "index.html"


def benchmarks_section(out: Path, bench_dir: str | Path | None = None) -> tuple[str, str]:
    """(html, markdown) of the Benchmarks section; a failure is shown, never raised."""
    try:
        from .bench_section import bench_section

        return bench_section(out, bench_dir)
    except Exception as exc:                                     # report, do not hide
        msg = f"benchmarks section failed: {type(exc).__name__}: {exc}"
        return f'<p class="failtext">{html.escape(msg)}</p>', f"**{msg}**"


def _write(out: Path, reports: list[CaseReport], quick: bool, wall: float,
           bench_dir: str | Path | None = None) -> None:
    n_pass = sum(r.passed for r in reports)
    mode = "quick" if quick else "full"
    head = (f"{n_pass} of {len(reports)} cases pass; {mode} mode; wall time {wall:.0f} s on "
            f"{os.cpu_count()} cores. Errors are relative to the reference; rates are "
            "least-squares slopes of log(error) over log(h) on the last three levels (above "
            "the case's reference-accuracy floor). Expected rates: REFERENCES.md section 5. "
            "Timings include mesh generation and cutting (computed once per level and charged "
            "to every variant).")
    srows = summary_rows(reports)
    H = [f"<html><head><meta charset='utf-8'><title>cutfem validation</title>"
         f"<style>{CSS}</style></head><body><h1>cutfem validation report</h1>",
         f"<p>{html.escape(head)}</p>", "<h2>Summary</h2>",
         html_table(SUMMARY_HEAD, srows)]
    M = ["# cutfem validation report", "", head, "", "## Summary", "",
         md_table(SUMMARY_HEAD, srows), ""]
    rem = remeshing_section(quick)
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
        H += [html_table(VARIANT_HEAD, variant_rows(r)), html_table(LEVEL_HEAD, level_rows(r)),
              f"<p>VTK files: {html.escape(r.name)}/&lt;variant&gt;.vtu and _surface.vtp; "
              f"case wall time {r.wall:.1f} s.</p>"]
        M += [f"## {r.title} (REFERENCES {r.section}, {verdict})", "",
              f"Measured: {r.quantity}. Reference: {r.reference:.7g} = {r.reference_label}. "
              f"Tolerance: {r.tol_text}. Rates: {r.rate_note}.", ""]
        if not r.passed:
            M += ["**This case FAILS its stated tolerance or rate check.**", ""]
        for key in ("picture", "convergence", "accuracy_time"):
            if r.files.get(key):
                M.append(f"![{key}]({r.name}/{Path(r.files[key]).name})")
        M += ["", md_table(VARIANT_HEAD, variant_rows(r)), "",
              md_table(LEVEL_HEAD, level_rows(r)), "", f"Case wall time {r.wall:.1f} s.", ""]
    if any(r.name.endswith("_2d") for r in reports):
        from .two_d import section as two_d_section

        two_html, two_md = two_d_section(quick)
        H += ["<h2 id='two-dimensions'>Two dimensions: 2D against 3D</h2>", two_html]
        M += ["## Two dimensions: 2D against 3D", "", two_md, ""]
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
    args = ap.parse_args(argv)
    path = build_report(args.out, quick=args.quick, progress=not args.no_progress,
                        bench_dir=args.bench_dir)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
