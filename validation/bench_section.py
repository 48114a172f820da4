"""The ``Benchmarks`` section of the validation report: the latest figures of the bench scripts.

The report does not run the benchmarks (they take minutes); it reads every
``validation/bench/*.json`` that the scripts wrote through
:mod:`cutfem.validation.bench._results` and shows, per benchmark, its table (the ``columns`` in
order, with their labels), its targets (met in green, not met in red), the machine, the date and
the command that reruns it, and one log-log plot per ``scaling`` entry: the measured points, the
least-squares line of log y over log x and its exponent. A file in another shape, or one that
cannot be read, is listed as "not in the benchmark format" with the command to rerun; it never
stops the report.

:func:`bench_section` returns ``(html, markdown)``; :func:`load` reads the folder.
"""

from __future__ import annotations

import html
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .report_format import finish_plot, html_table, md_table, png_base64, pyplot

#: Folder of the bench scripts and their JSON files.
DEFAULT_DIR = Path(__file__).resolve().parent / "bench"
TARGET_HEAD = ["what", "target", "measured", "met"]
SCALING_HEAD = ["scaling", "x", "y", "points", "fitted exponent", "exponent in file"]
#: Keys of the _results format that are shown in their own place (the rest is "also recorded").
KNOWN_KEYS = {"bench", "title", "command", "date", "machine", "columns", "rows", "targets",
              "scaling"}


@dataclass
class Bench:
    """One benchmark result file in the :mod:`cutfem.validation.bench._results` format."""

    path: Path
    doc: dict
    columns: list[tuple[str, str]] = field(default_factory=list)

    @property
    def name(self) -> str:
        return str(self.doc.get("bench") or self.path.stem)

    @property
    def title(self) -> str:
        return str(self.doc.get("title") or self.name)


@dataclass
class Rejected:
    """A JSON file that is not a readable benchmark result."""

    path: Path
    reason: str


def rerun(stem: str) -> str:
    """The command that rewrites ``<stem>.json``."""
    return f"python validation/bench/{stem}.py"


# ---------------------------------------------------------------------------- reading
def _columns(raw) -> list[tuple[str, str]]:
    """``[[key, label], ...]`` (a bare key is its own label); ValueError if malformed."""
    if not isinstance(raw, list):
        raise ValueError("'columns' is not a list")
    out = []
    for c in raw:
        if isinstance(c, str):
            out.append((c, c))
        elif isinstance(c, (list, tuple)) and len(c) == 2 and isinstance(c[0], str):
            out.append((c[0], str(c[1])))
        else:
            raise ValueError(f"column {c!r} is not [key, label]")
    return out


def check(doc) -> list[tuple[str, str]]:
    """Columns of ``doc`` if it is in the benchmark format, else ValueError saying why."""
    if not isinstance(doc, dict):
        raise ValueError(f"top level is a {type(doc).__name__}, not an object")
    missing = [k for k in ("columns", "rows") if k not in doc]
    if missing:
        raise ValueError("no " + " / ".join(f"'{k}'" for k in missing))
    if not isinstance(doc["rows"], list) or not all(isinstance(r, dict) for r in doc["rows"]):
        raise ValueError("'rows' is not a list of objects")
    for key in ("targets", "scaling"):
        val = doc.get(key) or []
        if not isinstance(val, list) or not all(isinstance(t, dict) for t in val):
            raise ValueError(f"'{key}' is not a list of objects")
    return _columns(doc["columns"])


def load(bench_dir: str | Path | None = None) -> tuple[list[Bench], list[Rejected]]:
    """Every ``*.json`` of ``bench_dir`` (default :data:`DEFAULT_DIR`), sorted by name."""
    bench_dir = Path(bench_dir) if bench_dir is not None else DEFAULT_DIR
    good, bad = [], []
    for path in sorted(bench_dir.glob("*.json")):
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            good.append(Bench(path, doc, check(doc)))
        except (OSError, UnicodeDecodeError, ValueError) as exc:   # JSONDecodeError too
            bad.append(Rejected(path, f"{type(exc).__name__}: {exc}"))
    return good, bad


def scripts(bench_dir: str | Path | None = None) -> list[Path]:
    """The bench scripts of ``bench_dir`` (``*.py`` not starting with ``_``)."""
    bench_dir = Path(bench_dir) if bench_dir is not None else DEFAULT_DIR
    return sorted(p for p in bench_dir.glob("*.py") if not p.name.startswith("_"))


# ---------------------------------------------------------------------------- formatting
def fmt(v) -> str:
    """A table cell: integers as they are, floats to four significant digits (scientific
    below 1e-3 and from 1e6 on), booleans yes / no, lists and objects as compact JSON."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        a = abs(v)
        if a == 0:
            return "0"
        if a < 1e-3 or a >= 1e6:
            return f"{v:.3e}"
        if a >= 1e3:
            return f"{v:.0f}"
        return f"{v:.4g}"
    if isinstance(v, str):
        return v
    text = json.dumps(v, default=str)
    return text if len(text) <= 80 else text[:77] + "..."


def _machine(m) -> str:
    if isinstance(m, dict):
        return ", ".join(f"{k} {v}" for k, v in m.items() if v not in (None, ""))
    return "-" if m is None else str(m)


def _number(v) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v)


def _met(t: dict) -> tuple[str, str]:
    """(text, row class) of a target's ``met``."""
    met = t.get("met")
    if met is True:
        return "met", "met"
    if met is False:
        return "NOT met", "fail"
    return "not checked", ""


# ---------------------------------------------------------------------------- scaling
def fit(x, y) -> tuple[float, float, np.ndarray, np.ndarray] | None:
    """(exponent, log-intercept, x, y) of the least-squares line of log y over log x, on the
    positive finite points; None with fewer than two distinct x."""
    x = np.array([np.nan if _number(v) is None else _number(v) for v in x], float)
    y = np.array([np.nan if _number(v) is None else _number(v) for v in y], float)
    keep = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    x, y = x[keep], y[keep]
    if len(x) < 2 or np.ptp(np.log(x)) == 0:
        return None
    p, c = np.polyfit(np.log(x), np.log(y), 1)
    return float(p), float(c), x, y


def scaling_plot(b: Bench, entry: dict, path: Path) -> tuple[Path | None, float | None, int]:
    """Log-log plot of ``rows[*][y]`` over ``rows[*][x]`` with the fitted line.

    Returns (png path or None when nothing can be plotted, fitted exponent, number of points).
    """
    xk, yk = entry.get("x"), entry.get("y")
    rows = b.doc["rows"]
    xs = [r.get(xk) for r in rows]
    ys = [r.get(yk) for r in rows]
    pts = [(float(a), float(c)) for a, c in zip(xs, ys, strict=True)
           if _number(a) is not None and _number(c) is not None and a > 0 and c > 0
           and math.isfinite(a) and math.isfinite(c)]
    if not pts:
        return None, None, 0
    labels = dict(b.columns)
    res = fit(xs, ys)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    ax.loglog([p[0] for p in pts], [p[1] for p in pts], "o", color="#1f77b4", label="measured")
    label = str(entry.get("label") or f"{yk} over {xk}")
    if res is not None:
        p, c, x, _ = res
        line = np.geomspace(x.min(), x.max(), 50)
        ax.loglog(line, np.exp(c) * line ** p, "--", color="#d62728",
                  label=f"fit: exponent {p:.3f}")
        title = f"{b.title}\n{label}: exponent {p:.3f}"
    else:
        title = f"{b.title}\n{label}: too few points for an exponent"
    path.parent.mkdir(parents=True, exist_ok=True)
    finish_plot(plt, fig, ax, path, str(labels.get(xk, xk)), title,
                ylabel=str(labels.get(yk, yk)))
    return path, None if res is None else res[0], len(pts)


# ---------------------------------------------------------------------------- section
def _one(b: Bench, out: Path) -> tuple[list[str], list[str]]:
    """HTML and Markdown lines of one benchmark."""
    d = b.doc
    head = [label for _, label in b.columns]
    body = [[fmt(r.get(k)) for k, _ in b.columns] for r in d["rows"]]
    command = str(d.get("command") or rerun(b.path.stem))
    meta = (f"Measured {d.get('date', '(no date)')} on {_machine(d.get('machine'))}. "
            f"Rerun: ")
    H = [f"<h3 id='bench-{html.escape(b.name)}'>{html.escape(b.title)} "
         f"<small>({html.escape(b.path.name)})</small></h3>",
         f"<p>{html.escape(meta)}<code>{html.escape(command)}</code></p>"]
    M = [f"### {b.title} ({b.path.name})", "", f"{meta}`{command}`", ""]
    if body:
        H.append(html_table(head, body, row_classes=[""] * len(body)))
        M += [md_table(head, body), ""]
    else:
        H.append("<p>(no rows)</p>")
        M += ["(no rows)", ""]
    targets = d.get("targets") or []
    if targets:
        trows, tcls = [], []
        for t in targets:
            text, cls = _met(t)
            trows.append([fmt(t.get("what")), fmt(t.get("target")), fmt(t.get("measured")),
                          text])
            tcls.append(cls)
        H += ["<p><b>Targets</b></p>", html_table(TARGET_HEAD, trows, row_classes=tcls)]
        mrows = [r[:3] + ["**NOT met**" if c == "fail" else r[3]]
                 for r, c in zip(trows, tcls, strict=True)]
        M += ["Targets:", "", md_table(TARGET_HEAD, mrows), ""]
    srows, imgs, links = [], [], []
    for i, entry in enumerate(d.get("scaling") or []):
        stem = re.sub(r"[^A-Za-z0-9_.-]", "_", f"{b.path.stem}_{i}_{entry.get('y')}")
        png, p, n = scaling_plot(b, entry, out / "bench" / f"{stem}.png")
        stored = _number(entry.get("exponent"))
        xk, yk = entry.get("x"), entry.get("y")
        labels = dict(b.columns)
        srows.append([str(entry.get("label") or ""), str(labels.get(xk, xk)),
                      str(labels.get(yk, yk)),
                      str(n), "-" if p is None else f"{p:.3f}",
                      "-" if stored is None else f"{stored:.3f}"])
        if png is not None:
            imgs.append(f"<img src='data:image/png;base64,{png_base64(png)}' "
                        f"alt='{html.escape(stem)}'>")
            links.append(f"![{stem}](bench/{png.name})")
    if srows:
        H += ["<p><b>Scaling</b> (least-squares slope of log y over log x, all plotted "
              "points)</p>", html_table(SCALING_HEAD, srows, row_classes=[""] * len(srows)),
              "<div class='row'>", *imgs, "</div>"]
        M += ["Scaling (least-squares slope of log y over log x, all plotted points):", "",
              md_table(SCALING_HEAD, srows), "", *links, ""]
    extra = {k: v for k, v in d.items() if k not in KNOWN_KEYS}
    if extra:
        text = "; ".join(f"{k} = {json.dumps(v, default=str)}" for k, v in extra.items())
        text = text if len(text) <= 600 else text[:597] + "..."
        H.append(f"<p><small>Also recorded: {html.escape(text)}</small></p>")
        M += [f"Also recorded: {text}", ""]
    return H, M


def bench_section(out: str | Path, bench_dir: str | Path | None = None) -> tuple[str, str]:
    """(html, markdown) of the Benchmarks section; plots go to ``out/bench/*.png``.

    Parameters
    ----------
    out : path
        The report's output directory (the Markdown links to ``bench/<plot>.png`` in it).
    bench_dir : path, optional
        Folder of the JSON files; default :data:`DEFAULT_DIR`.
    """
    out = Path(out)
    bench_dir = Path(bench_dir) if bench_dir is not None else DEFAULT_DIR
    good, bad = load(bench_dir)
    runs = scripts(bench_dir) or scripts(DEFAULT_DIR)
    intro = ("Latest figures written by the bench scripts (the report does not run them; "
             "rerun a script to refresh its figures). Folder: " + str(bench_dir) + ".")
    H = [f"<p>{html.escape(intro)}</p>"]
    M = [intro, ""]
    if not good and not bad:
        cmds = [rerun(p.stem) for p in runs] or [rerun("bench_<name>")]
        msg = "No benchmark results yet. Run the scripts:"
        H += [f"<p class='failtext'>{msg}</p>",
              "<ul>" + "".join(f"<li><code>{html.escape(c)}</code></li>" for c in cmds)
              + "</ul>"]
        M += [f"**{msg}**", "", *[f"* `{c}`" for c in cmds], ""]
        return "\n".join(H), "\n".join(M)
    targets = [t for b in good for t in (b.doc.get("targets") or [])]
    n_met = sum(t.get("met") is True for t in targets)
    n_not = sum(t.get("met") is False for t in targets)
    n_open = len(targets) - n_met - n_not
    summary = (f"{len(good)} benchmark(s); targets: {n_met} met, {n_not} not met"
               + (f", {n_open} not checked" if n_open else "") + ".")
    cls = " class='failtext'" if n_not else ""
    H.append(f"<p{cls}>{html.escape(summary)}</p>")
    M += [f"**{summary}**" if n_not else summary, ""]
    for r in bad:
        msg = f"{r.path.name}: not in the benchmark format, rerun {rerun(r.path.stem)} ({r.reason})"
        H.append(f"<p class='failtext'>{html.escape(msg)}</p>")
        M += [f"**{msg}**", ""]
    have = {b.path.stem for b in good} | {r.path.stem for r in bad}
    missing = [p for p in scripts(bench_dir) if p.stem not in have]
    if missing:
        msg = "No results yet: " + ", ".join(f"{p.name} (run {rerun(p.stem)})" for p in missing)
        H.append(f"<p>{html.escape(msg)}</p>")
        M += [msg, ""]
    for b in good:
        try:
            h, m = _one(b, out)
        except Exception as exc:                                 # report, do not crash
            msg = (f"{b.path.name}: could not be shown ({type(exc).__name__}: {exc}); "
                   f"rerun {rerun(b.path.stem)}")
            h, m = [f"<p class='failtext'>{html.escape(msg)}</p>"], [f"**{msg}**", ""]
        H += h
        M += m
    return "\n".join(H), "\n".join(M)
