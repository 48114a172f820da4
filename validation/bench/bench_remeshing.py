"""Virtual nodes against conforming (TetGen) remeshing: conditioning and stable time step.

Prints the table of :func:`cutfem.validation.remeshing.remeshing_table` (Markdown) and writes the
rows to ``bench_remeshing.json`` beside this file (``--json PATH``: also to another file).

    python validation/bench/bench_remeshing.py --quick          # about a minute
    python validation/bench/bench_remeshing.py --json out.json  # full: several minutes
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from _results import write  # noqa: E402

from cutfem.validation.remeshing import format_table, remeshing_table  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the large conforming meshes")
    ap.add_argument("--json", help="also write the rows to this JSON file")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    rows = remeshing_table(quick=args.quick)
    print(format_table(rows))
    print(f"\n{len(rows)} rows in {time.perf_counter() - t0:.1f} s")
    clean = [{k: (float(v) if hasattr(v, "dtype") else v) for k, v in r.items()} for r in rows]
    write(__file__, title="Virtual nodes against conforming remeshing: conditioning and time step",
          rows=clean, columns=[(k, k) for k in (clean[0] if clean else {})])
    if args.json:
        Path(args.json).write_text(json.dumps(clean, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
