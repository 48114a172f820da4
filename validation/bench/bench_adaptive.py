"""Time to 1 % and 0.5 %: adaptive refinement of the embedding mesh against uniform P2 meshes.

For the DCB and the edge crack (:mod:`validation.adaptive`): the estimator routes (layered
embedding mesh refined in the plane, its z-steps halved in the columns where a tetrahedron's
smallest dihedral angle would drop below the case's bound: ``local`` layers; or whole layers
halved: ``bounded`` layers; re-cut at every level) until the error is below 0.5 %, with the
smallest dihedral angle of every level, and the uniform P2 levels of the case that bracket 1 %
and 0.5 %, each timed from the geometry to the answer. Interleaved (local, bounded, uniform,
local, bounded) and each adaptive time the best of its two runs, so that a change of the
machine's load between them shows. The first local run goes on past 0.5 % until a level has
``validation.adaptive.MAX_DOFS`` DOFs, for its observed rate in DOFs (slope of -log|error|
against log DOFs over the last three levels; also over the last three levels up to 0.5 %, the
range the bounded route has). The uniform time for an accuracy is
that of the first uniform level reaching it, and its log-log interpolation between the two
levels around it (the stricter of the two is what the target compares with).

    python validation/bench/bench_adaptive.py            # tens of minutes (uniform 450k DOFs)
    python validation/bench/bench_adaptive.py --quick    # 1 % only, a minute or two
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from _results import write  # noqa: E402

from cutfem.validation import adaptive as A  # noqa: E402

#: uniform levels (cells through the depth) around 1 % and 0.5 % in the report's sequences
BRACKETS = {"dcb": {0.01: (13, 17), 0.005: (25, 33)},
            "edge_crack": {0.01: (20, 30), 0.005: (40, 50)}}


ROUTES = {"local": A.EST, "bounded": A.EST_BOUNDED}


def adaptive_time(case, target, route, extend=False):
    """Hits (first level within each target) and all levels of an estimator route; with
    ``extend`` it goes on past ``target`` until a level has ``A.MAX_DOFS`` DOFs."""
    study = A.CrackStudy(case)
    hit = {}

    def stop(_lev):
        st = study.steps[-1]
        for t in A.TARGETS:
            if t not in hit and abs(st.error) <= t:
                hit[t] = st
        return abs(st.error) <= target and (not extend or st.dofs >= A.MAX_DOFS)

    A.run_adaptive(study, route, 16, on_level=stop)
    return hit, study.steps


def rate_to(steps, target):
    """Observed rate over the last three levels up to the first within ``target``."""
    k = next((i for i, s in enumerate(steps) if abs(s.error) <= target), len(steps) - 1)
    return A.rate_in_dofs(steps[:k + 1])


def uniform_level(case, ny):
    """One uniform P2 level (``ny`` cells through the depth), timed from the geometry."""
    study = A.CrackStudy(case)
    A.run_uniform(study, quick=False, levels=(ny,))
    return study.steps[-1]


def interpolate(a, b, target):
    """Time at |error| = target on the log-log line through two uniform levels."""
    ea, eb = abs(a.error), abs(b.error)
    if not (ea > target >= eb):
        return None
    s = math.log(target / ea) / math.log(eb / ea)
    return math.exp(math.log(a.elapsed) + s * (math.log(b.elapsed) - math.log(a.elapsed)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 % only")
    args = ap.parse_args(argv)
    targets = (0.01,) if args.quick else A.TARGETS
    rows, checks, levels = [], [], []
    for case in A.cases():
        runs = {name: [adaptive_time(case, min(targets), r,
                                     extend=name == "local" and not args.quick)]
                for name, r in ROUTES.items()}
        uni = {t: [uniform_level(case, ny) for ny in BRACKETS[case.name][t]] for t in targets}
        for name, r in ROUTES.items():
            runs[name].append(adaptive_time(case, min(targets), r))
        for name, (first, _) in runs.items():
            steps = first[1]
            levels.append({"case": case.name, "route": name,
                           "levels": [{"dofs": s.dofs, "error_pc": 100 * s.error,
                                       "min_dihedral": round(s.min_dihedral, 3),
                                       "elapsed_s": s.elapsed} for s in steps],
                           "rate_last3": A.rate_in_dofs(steps),
                           "rate_last3_to_target": rate_to(steps, min(targets))})
            print(f"{case.name} {name}: " + ", ".join(
                f"{s.dofs}/{100 * s.error:.3f}%/{s.min_dihedral:.2f}deg/{s.elapsed:.1f}s"
                for s in steps) + f" | rate last 3 {levels[-1]['rate_last3']} | to "
                f"{100 * min(targets)} % {levels[-1]['rate_last3_to_target']}", flush=True)
        for t in targets:
            a, b = uni[t]
            reach = next((s for s in (a, b) if abs(s.error) <= t), None)
            interp = interpolate(a, b, t)
            ref = min(x for x in (interp, None if reach is None else reach.elapsed)
                      if x is not None) if (interp or reach) else None
            for name in ROUTES:
                ada = min((h[t] for h, _ in runs[name] if t in h), key=lambda s: s.elapsed,
                          default=None)
                angles = [s.min_dihedral for s in runs[name][0][1]]
                row = {"case": case.name, "route": name, "target_pc": 100 * t,
                       "adaptive_s": None if ada is None else ada.elapsed,
                       "adaptive_dofs": None if ada is None else ada.dofs,
                       "adaptive_error_pc": None if ada is None else 100 * ada.error,
                       "uniform_level_s": None if reach is None else reach.elapsed,
                       "uniform_level_dofs": None if reach is None else reach.dofs,
                       "uniform_level_error_pc": None if reach is None else 100 * reach.error,
                       "uniform_interp_s": interp,
                       "adaptive_min_dihedral_per_level": [round(a, 3) for a in angles],
                       "adaptive_dihedral_bound": case.min_dihedral,
                       "uniform_level_min_dihedral":
                           None if reach is None else reach.min_dihedral,
                       "speedup": None if (ada is None or ref is None) else ref / ada.elapsed}
                rows.append(row)
                print(" | ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                 for k, v in row.items()), flush=True)
                if t != 0.005:
                    continue
                checks.append({"what": f"{case.name}: {name} adaptive time to 0.5 % against "
                                       "uniform P2",
                               "target": "at most 1/5",
                               "measured": "-" if row["speedup"] is None else
                               f"1/{row['speedup']:.1f}",
                               "met": bool(row["speedup"] and row["speedup"] >= 5)})
                checks.append({"what": f"{case.name}: smallest dihedral angle of the {name} "
                                       "adaptive levels against the uniform mesh at 0.5 %",
                               "target": f">= {case.min_dihedral} degrees (the bound), no "
                                         "worse than the uniform mesh",
                               "measured": f"{min(angles):.2f} degrees (uniform "
                                           f"{row['uniform_level_min_dihedral']})",
                               "met": bool(min(angles) >= case.min_dihedral and reach is not None
                                           and min(angles) >= reach.min_dihedral)})
    write(__file__, title="Adaptive refinement against uniform P2: time to 1 % and 0.5 %",
          rows=rows, targets=checks, extra={"levels": levels},
          columns=[("case", "case"), ("route", "route"), ("target_pc", "target %"),
                   ("adaptive_s", "adaptive [s]"),
                   ("adaptive_dofs", "adaptive DOFs"), ("uniform_level_s", "uniform [s]"),
                   ("uniform_level_dofs", "uniform DOFs"),
                   ("uniform_interp_s", "uniform interp. [s]"), ("speedup", "speed-up")])
    return 0


if __name__ == "__main__":
    t0 = time.perf_counter()
    code = main()
    print(f"{time.perf_counter() - t0:.0f} s")
    sys.exit(code)
