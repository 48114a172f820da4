"""Formatting shared by the report and its Benchmarks section: numbers, tables, plots, images."""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path


def fmt(x, spec=".3e") -> str:
    """``x`` formatted with ``spec``; ``-`` for None and non-finite values."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return format(x, spec)


def md_table(head, rows) -> str:
    """Markdown table of string cells (a ``|`` in a cell becomes ``/``)."""
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(c.replace("|", "/") for c in row) + " |" for row in rows]
    return "\n".join(out)


def html_table(head, rows, status_col: int | None = None,
               row_classes: list[str] | None = None) -> str:
    """HTML table of string cells; a row is red (class ``fail``) when a cell says FAIL / OUT /
    beyond, or carries the class given in ``row_classes`` (one per row, "" for none)."""
    out = ["<table><tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in head) + "</tr>"]
    for i, row in enumerate(rows):
        if row_classes is not None:
            cls = f' class="{row_classes[i]}"' if row_classes[i] else ""
        else:
            bad = any(("FAIL" in c or " OUT" in c or "beyond" in c) for c in row)
            cls = ' class="fail"' if bad else ""
        out.append(f"<tr{cls}>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def pyplot():
    """matplotlib.pyplot on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def finish_plot(plt, fig, ax, path: Path, xlabel: str, title: str,
                ylabel: str = "relative error", legend_outside: bool = False) -> Path:
    """Labels, grid and legend of a log-log plot, then save and close it. ``legend_outside``:
    the legend right of the axes (many series: inside, it would hide some of their points)."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    if legend_outside:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    else:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def png_base64(path: Path | None) -> str:
    """The file at ``path`` as base64 text (for an embedded image); "" if there is none."""
    if path is None or not Path(path).exists():
        return ""
    return base64.b64encode(Path(path).read_bytes()).decode()
