"""Compliance of the double cantilever beam against crack length, from a finished study.

    cutfem study docs/examples/study/dcb_study.toml --out out/dcb-study
    python docs/examples/study/plot_compliance.py out/dcb-study

reads ``out/dcb-study/results.json`` and writes ``out/dcb-study/compliance.png``: the compliance
C = 2 U / P^2 of every variant (U = energy.strain, Clapeyron's theorem for the linear problem)
next to the beam formula C = 8 (a + 0.673 h)^3 / (E b h^3) (REFERENCES.md 2.3 d), and prints
the table with the relative differences.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

E, B, H, P = 70000.0, 10.0, 10.0, 100.0        # MPa, mm (width), mm (arm), N (dcb.toml)


def beam_compliance(a):
    """8 (a + 0.673 h)^3 / (E b h^3) [mm/N]."""
    return 8 * (np.asarray(a, float) + 0.673 * H) ** 3 / (E * B * H**3)


def compliance_table(results: Path) -> list[tuple[float, float | None, float]]:
    """(a, C from the study or None for a failed variant, C of the beam formula) per row."""
    rows = json.loads((results / "results.json").read_text())["rows"]
    out = []
    for r in rows:
        c = 2 * r["energy.strain"] / P**2 if r["status"] == "ok" else None
        out.append((r["a"], c, float(beam_compliance(r["a"]))))
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study_dir", help="output directory of the study")
    args = ap.parse_args(argv)
    folder = Path(args.study_dir)
    table = compliance_table(folder)
    print(f"{'a [mm]':>8} {'C study [mm/N]':>16} {'C beam [mm/N]':>15} {'rel. diff':>10}")
    for a, c, ref in table:
        diff = "-" if c is None else f"{(c - ref) / ref:+.2%}"
        print(f"{a:8.1f} {c if c is not None else float('nan'):16.6e} {ref:15.6e} {diff:>10}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = np.array([t[0] for t in table if t[1] is not None])
    c = np.array([t[1] for t in table if t[1] is not None])
    fine = np.linspace(min(a), max(a), 200)
    fig, ax = plt.subplots(figsize=(5.6, 4.0))
    ax.plot(fine, beam_compliance(fine), "-", color="grey",
            label="beam theory 8(a + 0.673h)$^3$/(Ebh$^3$)")
    ax.plot(a, c, "o", color="C3", ms=5, label="cutfem study: 2U/P$^2$ (P2, h = 4 mm)")
    ax.set_xlabel("crack length a [mm]")
    ax.set_ylabel("compliance C [mm/N]")
    ax.set_title("Double cantilever beam: compliance against crack length", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = folder / "compliance.png"
    fig.savefig(path, dpi=100)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
