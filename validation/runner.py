"""Refinement sequences, error / rate / time bookkeeping for the validation cases.

A case module (``cutfem.validation.cases.<name>``) exposes

* ``NAME``, ``TITLE``, ``SECTION`` (of ``REFERENCES.md``), ``QUANTITY`` (what is measured),
  ``REFERENCE`` (the value), ``REFERENCE_LABEL`` (formula / source), ``TOL`` (relative tolerance at
  the finest level), ``EXPECTED_RATE`` (``{order: rate}`` of the measured functional, or the string
  ``"exact"``), ``RATE_CHECKED`` (``True`` where the solution is smooth enough for the 0.3 rule),
  ``RATE_NOTE`` (why a rate is what it is), ``REQUIRED`` (the variants that must meet ``TOL``;
  ``QUICK_REQUIRED`` replaces it in quick mode where the quick meshes are too coarse for a
  variant to be meaningful);
* ``levels(order, quick) -> list`` the refinement sequence of one variant;
* ``run(level_sizes, order, integration, quick) -> CaseResult``.

:func:`run_case` runs one case over every variant (P1 / P2 x element / fragment integration) and
returns a :class:`CaseReport` with rates, pass / fail and the Pareto front of error against wall
time.
"""

from __future__ import annotations

import importlib
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Every case runs these (order, integration) variants.
VARIANTS: tuple[tuple[int, str], ...] = ((1, "element"), (1, "fragment"),
                                         (2, "element"), (2, "fragment"))

#: Case modules, in report order.
CASES: tuple[str, ...] = (
    "cantilever", "pure_bending", "cut_patch_uniaxial", "cut_patch_bending", "cut_midspan",
    "split_shear", "split_moment", "layers", "edge_crack", "dcb", "free_fall", "nh_homogeneous",
    "elastica",
    # two dimensions (cutfem.validation.two_d): plane stress, cut by segments, carved by polylines
    "cantilever_2d", "split_shear_2d", "cut_midspan_2d", "edge_crack_2d", "kirsch_2d",
)

#: Half-width of the band around an expected rate that counts as agreement.
RATE_BAND = 0.3


def variant_label(order: int, integration: str) -> str:
    """Short label such as ``"P2-fragment"``."""
    return f"P{order}-{integration}"


@dataclass
class LevelResult:
    """One mesh of a refinement sequence.

    Attributes
    ----------
    level : int
        Index in the sequence.
    cells : tuple
        Box cells ``(nx, ny, nz)`` (or another mesh description).
    h : float
        Characteristic element size (used for rates).
    dofs : int
        Number of vector DOFs.
    value : float
        Measured quantity.
    error : float
        Relative error against the reference (or the case's own error measure).
    times : dict
        Wall seconds per stage (``mesh``, ``cut``, ``setup``, ``assembly``, ``linear``,
        ``solve_total``, ``total``).
    newton : int
        Newton iterations (linear solves).
    krylov : int
        Total Krylov (CG) iterations (0 for direct solves).
    extra : dict
        Further measured numbers shown in the case table.
    """

    level: int
    cells: tuple
    h: float
    dofs: int
    value: float
    error: float
    times: dict
    newton: int = 1
    krylov: int = 0
    extra: dict = field(default_factory=dict)

    @property
    def total_time(self) -> float:
        return float(self.times.get("total", float("nan")))


@dataclass
class CaseResult:
    """Outcome of one variant of a case over its refinement sequence.

    ``artifact`` holds ``(emb, displacement (n_nodes, 3))`` of the finest level, used for the
    picture and the VTK files; the runner removes it after writing them.
    """

    name: str
    order: int
    integration: str
    levels: list[LevelResult]
    artifact: tuple | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        return variant_label(self.order, self.integration)


@dataclass
class VariantSummary:
    """Rates and pass / fail of one variant."""

    label: str
    order: int
    integration: str
    final_error: float
    rate: float | None
    expected_rate: float | str | None
    rate_ok: bool | None
    within_tol: bool
    required: bool
    tol: float = math.nan
    negative: bool = False


@dataclass
class CaseReport:
    """Everything the report shows about one case."""

    name: str
    title: str
    section: str
    quantity: str
    reference: float
    reference_label: str
    rate_note: str
    results: list[CaseResult]
    variants: list[VariantSummary]
    best_error: float
    best_variant: str
    tol_text: str
    time_to_1pc: float | None
    time_to_1pc_variant: str | None
    passed: bool
    wall: float
    files: dict = field(default_factory=dict)
    error_message: str | None = None


# ---------------------------------------------------------------------------- measurement
class Stopwatch:
    """Accumulate wall time per named stage.

    Examples
    --------
    >>> sw = Stopwatch()
    >>> with sw("mesh"):
    ...     pass
    >>> "mesh" in sw.times
    True
    """

    def __init__(self):
        self.times: dict[str, float] = {}
        self._t0 = time.perf_counter()

    def __call__(self, stage: str):
        return _Stage(self, stage)

    def add(self, stage: str, seconds: float) -> None:
        self.times[stage] = self.times.get(stage, 0.0) + float(seconds)

    def finish(self) -> dict:
        """Return the stage times plus ``total`` (since construction)."""
        out = dict(self.times)
        out["total"] = time.perf_counter() - self._t0
        return out


class _Stage:
    def __init__(self, sw: Stopwatch, stage: str):
        self.sw, self.stage = sw, stage

    def __enter__(self):
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.sw.add(self.stage, time.perf_counter() - self.t0)
        return False


def record_solve(sw: Stopwatch, res) -> tuple[int, int]:
    """Copy a :class:`~cutfem.fem.problem.StaticResult`'s stage timings into ``sw``.

    Returns ``(newton_iterations, krylov_iterations)``.
    """
    t = res.timings
    sw.add("setup", t.get("setup", 0.0))
    sw.add("assembly", t.get("assembly", 0.0))
    sw.add("linear", t.get("amg_setup", 0.0) + t.get("factorization", 0.0) + t.get("solve", 0.0))
    return int(res.iterations), int(sum(res.linear_iterations))


def rel_error(value: float, reference: float) -> float:
    """``|value - reference| / |reference|``."""
    return abs(value - reference) / abs(reference)


def observed_rate(levels: list[LevelResult], floor: float = 0.0) -> float | None:
    """Least-squares slope of ``log error`` against ``log h`` over the last three levels.

    Levels whose error is below ``floor`` (round-off or the reference's own accuracy) are
    ignored; ``None`` if fewer than two remain.
    """
    pts = [(lv.h, lv.error) for lv in levels if lv.error > floor and np.isfinite(lv.error)]
    pts = pts[-3:]
    if len(pts) < 2:
        return None
    x = np.log([p[0] for p in pts])
    y = np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def pairwise_rates(levels: list[LevelResult]) -> list[float | None]:
    """Rate between each level and the previous one (``None`` for the first)."""
    if not levels:
        return []
    out: list[float | None] = [None]
    for a, b in zip(levels[:-1], levels[1:], strict=True):
        if a.error > 0 and b.error > 0 and a.h != b.h:
            out.append(math.log(a.error / b.error) / math.log(a.h / b.h))
        else:
            out.append(None)
    return out


def pareto_front(points: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
    """Non-dominated ``(time, error)`` points, sorted by time."""
    front, best = [], math.inf
    for t, e in sorted(points):
        if e < best:
            front.append((t, e))
            best = e
    return front


# ---------------------------------------------------------------------------- cases
def load_case(name: str):
    """Import ``cutfem.validation.cases.<name>``."""
    return importlib.import_module(f"{__package__}.cases.{name}")


def tol_of(mod, r, quick: bool = False) -> float:
    """The case's tolerance for a variant (``TOL`` is a float, ``{order: tol}`` or
    ``{(order, integration): tol}``; ``QUICK_TOL`` of the same form, if given, in quick mode)."""
    tol = getattr(mod, "QUICK_TOL", mod.TOL) if quick else mod.TOL
    if isinstance(tol, dict):
        return float(tol.get((r.order, r.integration), tol.get(r.order, math.inf)))
    return float(tol)


def tol_text(tol) -> str:
    """Human-readable tolerance."""
    if isinstance(tol, dict):
        return ", ".join(f"{f'P{k}' if isinstance(k, int) else variant_label(*k)}: {v:.0e}"
                         for k, v in tol.items())
    return f"{tol:.0e}"


def summarize(mod, results: list[CaseResult], wall: float, quick: bool = False) -> CaseReport:
    """Rates, tolerance checks and pass / fail of a case from its variant results."""
    exp = mod.EXPECTED_RATE
    floor = float(getattr(mod, "ERROR_FLOOR", 0.0))
    required = set(getattr(mod, "REQUIRED", VARIANTS))
    if quick:
        required = set(getattr(mod, "QUICK_REQUIRED", required))
    checked = getattr(mod, "RATE_CHECKED", {})
    variants = []
    for r in results:
        fin = r.levels[-1].error if r.levels else math.inf
        er = exp if isinstance(exp, str) else exp.get(r.order) if exp else None
        if isinstance(er, dict):
            er = er.get(r.integration)
        rate = None if isinstance(er, str) else observed_rate(r.levels, floor)
        is_checked = checked.get((r.order, r.integration), False) if isinstance(
            checked, dict) else bool(checked)
        rate_ok = None
        if is_checked and isinstance(er, (int, float)):
            rate_ok = rate is not None and abs(rate - er) <= RATE_BAND
        variants.append(VariantSummary(
            label=r.label, order=r.order, integration=r.integration, final_error=fin,
            rate=rate, expected_rate=er, rate_ok=rate_ok,
            within_tol=bool(fin <= tol_of(mod, r, quick)),
            required=(r.order, r.integration) in required,
            tol=tol_of(mod, r, quick)))
    negative = set(getattr(mod, "NEGATIVE", []))
    for v in variants:
        if (v.order, v.integration) in negative:      # negative control: must NOT be exact
            v.within_tol = bool(v.final_error > v.tol)
            v.negative = True
    all_pts = [(lv.total_time, lv.error, r.label) for r in results for lv in r.levels]
    best = min(all_pts, key=lambda p: p[1]) if all_pts else (math.nan, math.inf, "-")
    ok1 = [p for p in all_pts if p[1] <= 0.01]
    t1 = min(ok1, key=lambda p: p[0]) if ok1 else None
    passed = bool(variants) and all(v.within_tol for v in variants if v.required) and (
        quick or all(v.rate_ok is not False for v in variants))     # quick: too few levels
    return CaseReport(
        name=mod.NAME, title=mod.TITLE, section=mod.SECTION, quantity=mod.QUANTITY,
        reference=float(mod.REFERENCE), reference_label=mod.REFERENCE_LABEL,
        rate_note=mod.RATE_NOTE, results=results, variants=variants, best_error=best[1],
        tol_text=tol_text(getattr(mod, "QUICK_TOL", mod.TOL) if quick else mod.TOL),
        best_variant=best[2], time_to_1pc=None if t1 is None else t1[0],
        time_to_1pc_variant=None if t1 is None else t1[2], passed=passed, wall=wall)


def run_variant(name: str, order: int, integration: str, quick: bool = False) -> CaseResult:
    """One variant of a case over its refinement sequence; a failure becomes a result (its
    ``notes`` say ``FAILED: ...``), never an exception."""
    mod = load_case(name)
    try:
        return mod.run(mod.levels(order, quick), order, integration, quick)
    except Exception as exc:                           # a failure is a result, never dropped
        return CaseResult(name=name, order=order, integration=integration, levels=[],
                          notes=[f"FAILED: {type(exc).__name__}: {exc}"])


def save_artifact(res: CaseResult, out_dir: str | Path) -> Path | None:
    """Write the finest level of a variant as ``out_dir/<variant>.vtu`` (+ ``_surface.vtp``)."""
    if res.artifact is None:
        return None
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    emb, disp = res.artifact
    path = out / f"{res.label}.vtu"
    emb.save(path, positions=emb.mesh.p.T + disp)
    return path


def run_case(name: str, quick: bool = False, out_dir: str | Path | None = None,
             variants: Iterable[tuple[int, str]] = VARIANTS,
             on_variant: Callable[[str], None] | None = None) -> CaseReport:
    """Run every variant of a case; write the finest level's VTK files into ``out_dir``.

    Parameters
    ----------
    name : str
        Module name in :mod:`cutfem.validation.cases`.
    quick : bool
        Use the case's quick (CI) refinement sequence.
    out_dir : path, optional
        Directory of this case's VTK files (``<variant>.vtu`` + ``_surface.vtp``).
    variants : iterable of (order, integration)
    on_variant : callable, optional
        Called with the variant label after each variant (progress display).
    """
    mod = load_case(name)
    t0 = time.perf_counter()
    results = []
    for order, integ in variants:
        res = run_variant(name, order, integ, quick)
        results.append(res)
        if out_dir is not None:
            save_artifact(res, out_dir)
        if on_variant is not None:
            on_variant(res.label)
    return summarize(mod, results, time.perf_counter() - t0, quick)
