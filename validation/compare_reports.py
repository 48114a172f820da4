"""Compare the numeric tables of two validation reports (``report.md``), timings aside.

``python validation/compare_reports.py OLD/report.md NEW/report.md`` lists every table cell
whose numbers differ (largest relative difference first: section, column, row, old -> new),
skipping timing columns and the Benchmarks section; tables are paired by section title and
header, so a section only one report has is left out of the comparison. It checks that a
change left the results of the report alone: errors and rates should agree to their printed
digits, except where they sit at round-off.
"""

from __future__ import annotations

import argparse
import re

NUMBER = re.compile(r"[-+]?\d*\.?\d+(?:e[-+]?\d+)?", re.I)
TIMING = re.compile(r"time|seconds|wall|\bs\b|cpu|ms\b", re.I)


def tables(path: str) -> list[dict]:
    """Markdown tables of a report: section title, header and rows of cells."""
    out, cur, title = [], None, None
    for line in open(path, encoding="utf-8"):
        line = line.rstrip("\n")
        if line.startswith("#"):
            title = line.strip("# ")
        if not line.startswith("|"):
            if cur is not None:
                out.append(cur)
            cur = None
            continue
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cur is None:
            cur = {"title": title or "", "head": cells, "rows": []}
        elif not set("".join(cells)) <= set("-: "):
            cur["rows"].append(cells)
    if cur is not None:
        out.append(cur)
    return out


def cell_difference(x: str, y: str) -> float:
    """Largest relative difference of the numbers in two cells (inf if they differ in text)."""
    if x == y:
        return 0.0
    if NUMBER.sub("#", x) != NUMBER.sub("#", y):
        return float("inf")
    pairs = zip(map(float, NUMBER.findall(x)), map(float, NUMBER.findall(y)), strict=True)
    return max((abs(u - v) / max(abs(u), abs(v), 1e-300) for u, v in pairs), default=0.0)


def _keyed(tabs: list[dict]) -> dict:
    """Tables by (section title, header, how many such tables came before in the section)."""
    out, seen = {}, {}
    for t in tabs:
        key = (t["title"], tuple(t["head"]))
        seen[key] = seen.get(key, -1) + 1
        out[(*key, seen[key])] = t
    return out


def _paired(old: list[dict], new: list[dict]) -> list[tuple[dict, dict]]:
    """The tables of both reports with the same section, header and place in the section: a
    section or table that only one report has (a new case, a new section) is not compared,
    and does not shift the pairing of the others."""
    a, b = _keyed(old), _keyed(new)
    return [(a[k], b[k]) for k in a if k in b]


def differences(old: str, new: str) -> list[tuple]:
    """(relative difference, section, column, row, old cell, new cell) of differing cells."""
    found = []
    for ta, tb in _paired(tables(old), tables(new)):
        if "bench" in ta["title"].lower():
            continue
        if ta["head"] != tb["head"] or len(ta["rows"]) != len(tb["rows"]):
            found.append((float("inf"), ta["title"], "(table layout)", "", "", ""))
            continue
        for ra, rb in zip(ta["rows"], tb["rows"], strict=True):
            for head, x, y in zip(ta["head"], ra, rb, strict=False):
                d = 0.0 if TIMING.search(head) else cell_difference(x, y)
                if d > 0:
                    found.append((d, ta["title"], head, ra[0], x, y))
    return sorted(found, key=lambda f: -f[0])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old")
    parser.add_argument("new")
    parser.add_argument("--most", type=int, default=200)
    args = parser.parse_args(argv)
    found = differences(args.old, args.new)
    print(f"{len(found)} differing cells (timings excluded)")
    for d, title, head, row, x, y in found[:args.most]:
        print(f"{d:.2e} | {title} | {head} | {row} | {x} -> {y}")


if __name__ == "__main__":
    main()
