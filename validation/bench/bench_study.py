"""Studies and the validation report, serially and on a local Dask cluster: same tables, wall times.

Runs the 16-variant crack-length study of ``docs/examples/study/dcb_study.toml`` serially (in
this process) and on a ``LocalCluster`` of ``--workers`` processes, each into a fresh directory
(no cache), alternating ``--repeat`` times; checks that the two tables agree in every
non-timing cell, float for float, and prints the wall times and their ratio (best of the
repeats, the cluster's start included); ``--cells 75x15x1`` adds the same study on a finer mesh
(about 10 times the work per variant). ``--report`` does the same with the quick validation
report (``validation/compare_reports.py``: differing cells). Writes ``bench_study.json``
(``validation/bench/_results.py`` format).

    python validation/bench/bench_study.py                  # the study, 2 workers, 1 repeat
    python validation/bench/bench_study.py --repeat 3 --report --cells 75x15x1

Wall times on a shared machine are noisy (the load average at the end of each row is printed);
the ratio of runs side by side is what to read.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
STUDY = HERE.parents[1] / "docs" / "examples" / "study" / "dcb_study.toml"


def study_of(cells: str | None) -> dict:
    """The example study as data; with ``cells`` (``"75x15x1"``) a mesh axis of one value is
    added (heavier variants, the same crack lengths)."""
    import tomllib

    d = tomllib.loads(STUDY.read_text())
    d["scene"] = str(STUDY.parent / d["scene"])
    if cells:
        d["vary"].append({"key": "mesh.box.cells", "name": "cells",
                          "values": [[int(c) for c in cells.split("x")]]})
    return d


def _study(study: dict, out: Path, scheduler: str, workers: int):
    from cutfem.study import run_study

    t0 = time.perf_counter()
    r = run_study(study, out=out, scheduler=scheduler, workers=workers, progress="quiet")
    return r, time.perf_counter() - t0


def differing_cells(a: list[dict], b: list[dict]) -> int:
    """Cells (timings aside) that differ between two study tables."""
    from cutfem.study.quantities import is_timing

    keys = [k for k in a[0] if not is_timing(k)]
    return sum(x[k] != y[k] for x, y in zip(a, b, strict=True) for k in keys)


def bench_study(workers: int, repeat: int, tmp: Path, cells: str | None = None) -> dict:
    serial, dask = [], []
    tables = {}
    study = study_of(cells)
    for i in range(repeat):
        for kind, sched, times in (("serial", "serial", serial), ("dask", "local", dask)):
            r, wall = _study(study, tmp / f"{kind}{cells}{i}", sched, workers)
            times.append(wall)
            tables[kind] = r.rows
            print(f"  study, {r.scheduler}: {wall:.1f} s ({r.computed} variants, "
                  f"{r.failed} failed)", flush=True)
    return {"what": f"dcb_study ({len(tables['serial'])} variants, {cells or '25x5x1'})",
            "serial_s": min(serial), "dask_s": min(dask), "ratio": min(serial) / min(dask),
            "workers": workers, "load": os.getloadavg()[0],
            "differing_cells": differing_cells(tables["serial"], tables["dask"])}


def bench_report(workers: int, repeat: int, tmp: Path) -> dict:
    from cutfem.validation.compare_reports import differences
    from cutfem.validation.report import build_report

    serial, dask = [], []
    for i in range(repeat):
        for kind, sched, times in (("serial", "serial", serial), ("dask", "local", dask)):
            t0 = time.perf_counter()
            build_report(tmp / f"report-{kind}{i}", quick=True, progress=False,
                         scheduler=sched, workers=workers)
            times.append(time.perf_counter() - t0)
            print(f"  report --quick, {kind}: {times[-1]:.1f} s", flush=True)
    found = differences(str(tmp / "report-serial0" / "report.md"),
                        str(tmp / "report-dask0" / "report.md"))
    return {"what": "validation report --quick", "serial_s": min(serial), "dask_s": min(dask),
            "ratio": min(serial) / min(dask), "workers": workers, "load": os.getloadavg()[0],
            "differing_cells": len(found)}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--report", action="store_true", help="also the quick validation report")
    ap.add_argument("--cells", nargs="*", default=[], help="also the study on these meshes "
                    "(e.g. 75x15x1: heavier variants)")
    args = ap.parse_args(argv)
    from _results import write

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        rows.append(bench_study(args.workers, args.repeat, Path(tmp)))
        for cells in args.cells:
            rows.append(bench_study(args.workers, args.repeat, Path(tmp), cells))
        if args.report:
            rows.append(bench_report(args.workers, args.repeat, Path(tmp)))
    print(f"{'what':34} {'serial [s]':>10} {'dask [s]':>9} {'ratio':>6} {'differing':>9} "
          f"{'load':>5}")
    for r in rows:
        print(f"{r['what']:34} {r['serial_s']:10.1f} {r['dask_s']:9.1f} {r['ratio']:6.2f} "
              f"{r['differing_cells']:9d} {r['load']:5.1f}")
    targets = [{"what": f"{r['what']}: serial and Dask tables", "target": "0 differing cells",
                "measured": f"{r['differing_cells']} differing cells",
                "met": r["differing_cells"] == 0} for r in rows]
    write(__file__, title="Studies and the report: serial against a local Dask cluster",
          columns=[("what", "run"), ("workers", "workers"), ("serial_s", "serial [s]"),
                   ("dask_s", "Dask [s]"), ("ratio", "serial / Dask"),
                   ("differing_cells", "differing cells"), ("load", "load average")],
          rows=rows, targets=targets)


if __name__ == "__main__":
    main()
