"""Adaptive refinement of the embedding mesh against uniform meshes and conforming remeshing.

For the crack cases (:mod:`validation.cases.dcb`, :mod:`validation.cases.edge_crack`: partial
cuts whose fronts make the solution singular) several routes from the cut geometry to the
answer are timed in one run, each as a sequence of levels:

* ``uniform``: the case's own P2 fragment sequence (box meshes, one cell through the width,
  virtual nodes);
* ``adaptive, estimator``: the same solver on a layered embedding mesh with local z-steps
  (:class:`cutfem.local_layers.LocalLayeredMesh`) refined in the plane by the Zienkiewicz-Zhu
  estimate (Doerfler fraction 0.5), its z-steps halved in the columns where the in-plane
  refinement would make a tetrahedron's smallest dihedral angle drop below the case's bound
  (``CrackCase.min_dihedral``: no lower than the finest uniform mesh's, so the adaptive meshes
  are never worse shaped than the uniform ones they are compared with), re-cut exactly at
  every level (:func:`cutfem.fem.solve_adaptive`);
* ``adaptive, estimator (bounded layers)`` / ``adaptive, fronts``: the same with global layers
  (:class:`cutfem.refine.LayeredMesh`, whole layers halved where the bound needs it), by the
  estimate or towards the crack front;
* ``adaptive, in-plane only``: the estimator route with the layers kept (one through the
  width): the fewest DOFs, but needles along z whose angles shrink with every level;
* ``adaptive 3D, estimator``: the estimator with isotropic bisection of the tetrahedra
  (:func:`cutfem.refine.bisect`), which keeps the element shapes;
* ``conforming TetGen, uniform`` / ``conforming TetGen + estimator``: TetGen on the box with
  the crack as internal facets (quality ``-pq1.414/10``), nodes duplicated across the crack
  faces (:func:`validation.remeshing.split_along_facets`), solved by the same solver; refined
  uniformly (smaller maximum volume) or by the estimator with bisection.

Every level records the measured value against the case's reference, its wall time from the
geometry to the answer (an adaptive level's time is the sum of all levels up to it: the route
needs them), the estimate and, from the work of the load on the exact solution
(``WORK_REFERENCE`` of the case; the error in energy is ``|e|^2 = W - 2 f(u_h) + |u_h|^2`` for a
Galerkin solution), the exact energy-norm error and the estimator's effectivity index.

The layered meshes put the crack plane at a non-dyadic position inside its cell layer, so that
no refinement ever aligns mesh faces with it (the crack stays embedded, as in the uniform
sequence); the fronts lie on node lines, as in the cases.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import cutfem
from cutfem.fem import solve_adaptive
from cutfem.fem.estimate import estimate_error
from cutfem.local_layers import LocalLayeredMesh
from cutfem.mesh_input import make_tet_mesh
from cutfem.refine import LayeredMesh, mesh_min_dihedral

from .cases import _common as c
from .cases import dcb, edge_crack
from .remeshing import grid_plc, split_along_facets, tetgen_mesh
from .report_format import finish_plot, html_table, md_table, png_base64, pyplot

#: Relative accuracy of the references' work ``W``: below ``ASSESS_FACTOR`` times this the exact
#: energy error is not known well enough for an effectivity index.
REFERENCE_ACCURACY = 1e-4
ASSESS_FACTOR = 10.0
TARGETS = (0.01, 0.005)

UNIFORM = "uniform P2"
EST = "adaptive, estimator"
EST_BOUNDED = "adaptive, estimator (bounded layers)"
FRONTS = "adaptive, fronts"
IN_PLANE = "adaptive, in-plane only (needles)"
EST3D = "adaptive 3D bisection, estimator"
CONF = "conforming TetGen, uniform"
CONF_EST = "conforming TetGen + estimator"
ROUTES = (UNIFORM, EST, EST_BOUNDED, FRONTS, IN_PLANE, EST3D, CONF, CONF_EST)


@dataclass
class CrackCase:
    """A crack case and its meshes for the routes."""

    name: str
    module: object
    measure: Callable
    layered: tuple            # (x, y, z) grids of the first adaptive embedding mesh
    plc: tuple                # (grids, cuts) for grid_plc
    uniform_levels: tuple
    uniform_quick: tuple
    tetgen_sizes: tuple       # target edge lengths of the conforming uniform sequence
    min_dihedral: float       # degrees, bound of the adaptive layered meshes (EST, FRONTS)


def cases() -> list[CrackCase]:
    """DCB and edge crack (their geometry and references are the cases')."""
    x_ec = np.linspace(0.0, 200.0, 21)
    x_ec[10] = 103.0                          # the crack x = 100 at 10/13 of its cell
    return [
        CrackCase("dcb", dcb, dcb.compliance,
                  (np.linspace(0.0, 100.0, 11), np.array([0.0, 6.0, 13.0, 20.0]),
                   np.array([0.0, 10.0])),
                  (([0.0, 40.0, 100.0], [0.0, 10.0, 20.0], [0.0, 10.0]),
                   [(1, 10.0, (40.0, 100.0), (0.0, 10.0))]),
                  (3, 5, 9, 13, 17, 25, 33), (3, 5), (10.0, 7.0, 5.0, 3.5, 2.5),
                  3.5),                   # uniform ny = 33 (0.44 %): 3.47 degrees
        CrackCase("edge_crack", edge_crack, edge_crack.deflection,
                  (x_ec, np.linspace(0.0, 20.0, 6), np.array([0.0, 10.0])),
                  (([0.0, 100.0, 200.0], [0.0, 8.0, 20.0], [0.0, 10.0]),
                   [(0, 100.0, (0.0, 8.0), (0.0, 10.0))]),
                  (5, 10, 20, 30, 40, 50), (5, 10), (10.0, 7.0, 5.0, 3.5, 2.5),
                  2.3),                   # uniform ny = 50 (0.49 %): 2.29 degrees
    ]


@dataclass
class Step:
    """One level of one route."""

    route: str
    level: int
    dofs: int
    elements: int
    value: float
    error: float
    seconds: float
    elapsed: float
    eta: float
    energy_error: float | None
    effectivity: float | None
    min_dihedral: float
    estimate_seconds: float = 0.0


@dataclass
class CrackStudy:
    """All routes of one case."""

    case: CrackCase
    steps: list[Step] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    log: Callable | None = None

    def route(self, name: str) -> list[Step]:
        return [s for s in self.steps if s.route == name]


# ---------------------------------------------------------------------------- measurement
def build(case: CrackCase, emb):
    """The case's P2 fragment problem on an embedded mesh: clamped x-, the case's load."""
    pb = c.problem(emb, c.linear_material(), 2, "fragment")
    pb.add_dirichlet("x-")
    case.module.load(pb)
    return pb


def solver_options(pb) -> dict:
    """The cases' rule (:func:`validation.cases._common.solve`): direct below 80k DOFs."""
    return {"solver": "direct" if pb.n_dofs < 80000 else "amg"}


def exact_energy_error(case: CrackCase, pb, u, estimate) -> float | None:
    """``|u - u_h|_E`` from the work of the load on the exact solution, or None where it is
    below the reference's accuracy."""
    W = case.module.WORK_REFERENCE
    e2 = W - 2.0 * float(pb.load_vector() @ u) + estimate.energy_norm**2
    if e2 < ASSESS_FACTOR * REFERENCE_ACCURACY * W:
        return None
    return math.sqrt(e2)


def record(study, route, level, pb, u, est, seconds, elapsed, mindih, est_seconds=0.0):
    """Append one level's numbers to the study (and show them through ``study.log``)."""
    case = study.case
    value = float(case.measure(pb, u))
    err = exact_energy_error(case, pb, u, est)
    study.steps.append(Step(
        route=route, level=level, dofs=int(pb.n_dofs), elements=int(pb.emb.n_elements),
        value=value, error=(value - case.module.REFERENCE) / case.module.REFERENCE,
        seconds=float(seconds), elapsed=float(elapsed), eta=float(est.eta), energy_error=err,
        effectivity=None if err is None else float(est.eta / err), min_dihedral=float(mindih),
        estimate_seconds=float(est_seconds)))
    if study.log is not None:
        st = study.steps[-1]
        study.log(f"{case.name} | {route} | {level} | {st.dofs} DOFs | error {st.error:.3e} | "
                  f"effectivity {st.effectivity} | {st.elapsed:.1f} s")


# ---------------------------------------------------------------------------- routes
def run_uniform(study: CrackStudy, quick: bool, levels=None) -> None:
    """The case's uniform P2 sequence (its meshes, its cut, its solver rule; ``levels``: cells
    through the depth, default the case's); the estimate is computed for the effectivity but
    not charged to the route."""
    case, mod = study.case, study.case.module
    if levels is None:
        levels = case.uniform_quick if quick else case.uniform_levels
    for k, ny in enumerate(levels):
        t0 = time.perf_counter()
        mesh = cutfem.box_mesh(mod.SIZE, mod.cells(ny))
        emb = cutfem.EmbeddedMesh(mesh).cut(mod.CUT)
        pb = build(case, emb)
        res = pb.solve(**solver_options(pb))
        t1 = time.perf_counter()
        est = estimate_error(pb, res.u)
        record(study, UNIFORM, k, pb, res.u, est, t1 - t0, t1 - t0, mesh_min_dihedral(mesh),
               time.perf_counter() - t1)


#: DOF budget of an adaptive route (it stops at the first level above)
MAX_DOFS = 50_000
#: ... of the routes with global bounded layers: their layers double with the in-plane size at
#: the front, so a level past 0.5 % costs 3D factorizations of 50k DOFs and more (minutes, for
#: the rate alone)
BOUNDED_MAX_DOFS = 15_000


#: the routes that keep the case's angle bound
BOUNDED_ROUTES = (EST, EST_BOUNDED, FRONTS)


def run_adaptive(study: CrackStudy, route: str, max_levels: int,
                 on_level: Callable | None = None) -> None:
    """An adaptive virtual-node sequence (``EST``, ``EST_BOUNDED``, ``FRONTS``, ``IN_PLANE`` or
    ``EST3D``);
    ``on_level`` (optional) sees each level after it is recorded and stops the route by
    returning True."""
    case, mod = study.case, study.case.module
    t0 = time.perf_counter()
    layered = (LocalLayeredMesh if route == EST else LayeredMesh).tensor(*case.layered)
    background = layered.mesh if route == EST3D else layered
    start = time.perf_counter() - t0
    solve_adaptive(background, [mod.CUT], lambda emb: build(case, emb),
                   strategy="fronts" if route == FRONTS else "estimator", fraction=0.5,
                   front_distance=0.5, max_levels=max_levels,
                   max_dofs=BOUNDED_MAX_DOFS if route in (EST_BOUNDED, FRONTS) else MAX_DOFS,
                   bisections=3, solve=solver_options,
                   min_dihedral=case.min_dihedral if route in BOUNDED_ROUTES else None,
                   on_level=level_recorder(study, route, start, then=on_level))


def level_recorder(study: CrackStudy, route: str, start: float,
                   then: Callable | None = None) -> Callable:
    """The ``on_level`` of :func:`solve_adaptive` that records every level of ``route``: its
    time (level 0 with the ``start`` time before it) and the time so far; ``then(level)``, if
    given, sees the level after it is recorded, and its answer (True: stop) is returned."""
    elapsed = [start]

    def on_level(lev):
        elapsed[0] += lev.times["total"]
        record(study, route, lev.level, lev.problem, lev.result.u, lev.estimate,
               lev.times["total"] + (start if lev.level == 0 else 0.0), elapsed[0],
               lev.min_dihedral, lev.times["estimate"])
        return then(lev) if then is not None else None

    return on_level


def conforming(case: CrackCase, h: float):
    """TetGen quality mesh of the box with the crack facets (target edge length ``h``), and the
    crack facet triangles: ``(mesh, facet_points, facet_triangles)``."""
    pts, tris, is_cut = grid_plc(*case.plc)
    vol = h**3 / (6.0 * math.sqrt(2.0))                        # regular tetrahedron
    nodes, tets = tetgen_mesh(pts, tris, f"pq1.414/10a{vol:.6g}Q")
    return make_tet_mesh(nodes, tets, orient=True), pts, tris[is_cut]


def split(mesh, fpts, ftris):
    """The conforming mesh with its nodes duplicated across the crack facets."""
    p, t = split_along_facets(mesh.p.T, mesh.t.T, fpts, ftris)
    return cutfem.EmbeddedMesh((p, t))


def run_conforming(study: CrackStudy) -> None:
    """TetGen meshes of decreasing size, each from the geometry to the answer."""
    case = study.case
    for k, h in enumerate(case.tetgen_sizes):
        t0 = time.perf_counter()
        mesh, fpts, ftris = conforming(case, h)
        pb = build(case, split(mesh, fpts, ftris))
        res = pb.solve(**solver_options(pb))
        t1 = time.perf_counter()
        est = estimate_error(pb, res.u)
        record(study, CONF, k, pb, res.u, est, t1 - t0, t1 - t0, mesh_min_dihedral(mesh),
               time.perf_counter() - t1)


def run_conforming_adaptive(study: CrackStudy, max_levels: int) -> None:
    """The coarsest TetGen mesh, refined by the estimator (bisection of the unsplit mesh, split
    again along the crack facets at every level)."""
    case = study.case
    t0 = time.perf_counter()
    mesh, fpts, ftris = conforming(case, case.tetgen_sizes[0])
    start = time.perf_counter() - t0
    solve_adaptive(mesh, [], lambda emb: build(case, emb), max_levels=max_levels,
                   max_dofs=MAX_DOFS, fraction=0.5, bisections=3, solve=solver_options,
                   on_level=level_recorder(study, CONF_EST, start),
                   embed=lambda m: split(m, fpts, ftris))


def run_study(case: CrackCase, quick: bool = False, routes: tuple = ROUTES,
              log: Callable | None = None) -> CrackStudy:
    """Every route of one case (quick: the uniform and the estimator route, few levels);
    ``log(line)`` sees every level as it is done."""
    study = CrackStudy(case, log=log)
    if quick:
        routes = tuple(r for r in routes if r in (UNIFORM, EST))
    runners = {
        UNIFORM: lambda: run_uniform(study, quick),
        EST: lambda: run_adaptive(study, EST, 3 if quick else 14),
        EST_BOUNDED: lambda: run_adaptive(study, EST_BOUNDED, 9),
        FRONTS: lambda: run_adaptive(study, FRONTS, 9),
        IN_PLANE: lambda: run_adaptive(study, IN_PLANE, 9),
        EST3D: lambda: run_adaptive(study, EST3D, 4),
        CONF: lambda: run_conforming(study),
        CONF_EST: lambda: run_conforming_adaptive(study, 4),
    }
    for r in routes:
        try:
            runners[r]()
        except Exception as exc:                         # a failure is a result, never dropped
            study.notes.append(f"{r}: FAILED: {type(exc).__name__}: {exc}")
    return study


# ---------------------------------------------------------------------------- analysis
def time_to(steps: list[Step], target: float) -> Step | None:
    """The first level whose |error| is at most ``target`` (its elapsed time is the route's
    time to that accuracy)."""
    return next((s for s in steps if abs(s.error) <= target), None)


def rate_in_dofs(steps: list[Step], floor: float = 2e-4) -> float | None:
    """Least-squares slope of ``-log|error|`` against ``log DOFs`` over the last three levels
    above ``floor``."""
    pts = [(s.dofs, abs(s.error)) for s in steps if abs(s.error) > floor]
    pts = pts[-3:]
    if len(pts) < 2:
        return None
    return float(-np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)[0])


def summary_rows(study: CrackStudy) -> list[list[str]]:
    """Per route: time to 1 % and 0.5 %, DOFs there, rate, speed-up against uniform."""
    uni = {t: time_to(study.route(UNIFORM), t) for t in TARGETS}
    rows = []
    for r in ROUTES:
        st = study.route(r)
        if not st:
            continue
        row = [r]
        for t in TARGETS:
            hit = time_to(st, t)
            if hit is None:
                best = min(st, key=lambda s: abs(s.error))
                row += [f"not reached (best {100 * abs(best.error):.2f} % at "
                        f"{best.elapsed:.1f} s)", "-", "-"]
                continue
            ref = uni[t]
            speed = "-" if ref is None else f"{ref.elapsed / hit.elapsed:.1f}"
            row += [f"{hit.elapsed:.2f} s", str(hit.dofs), speed]
        rate = rate_in_dofs(st)
        effs = [s.effectivity for s in st if s.effectivity is not None]
        row += ["-" if rate is None else f"{rate:.2f}",
                f"{min(s.min_dihedral for s in st):.2f}",
                "-" if not effs else f"{min(effs):.2f} - {max(effs):.2f}"]
        rows.append(row)
    return rows


SUMMARY_HEAD = ["route", "time to 1 %", "DOFs at 1 %", "speed-up at 1 %", "time to 0.5 %",
                "DOFs at 0.5 %", "speed-up at 0.5 %", "rate in DOFs", "min dihedral (deg)",
                "effectivity"]
LEVEL_HEAD = ["route", "level", "DOFs", "elements", "min dihedral (deg)", "value",
              "rel. error", "eta", "exact energy error", "effectivity", "level time [s]",
              "elapsed [s]", "estimate [s]"]


def level_rows(study: CrackStudy) -> list[list[str]]:
    rows = []
    for s in study.steps:
        rows.append([s.route, str(s.level), str(s.dofs), str(s.elements),
                     f"{s.min_dihedral:.2f}", f"{s.value:.7g}", f"{s.error:.3e}",
                     f"{s.eta:.4g}", "-" if s.energy_error is None else f"{s.energy_error:.4g}",
                     "-" if s.effectivity is None else f"{s.effectivity:.3f}",
                     f"{s.seconds:.2f}", f"{s.elapsed:.2f}", f"{s.estimate_seconds:.2f}"])
    for n in study.notes:
        rows.append([n] + [""] * (len(LEVEL_HEAD) - 1))
    return rows


# ---------------------------------------------------------------------------- plots
STYLE = {UNIFORM: ("#d62728", "s", "-"), EST: ("#2ca02c", "o", "-"),
         EST_BOUNDED: ("#1f77b4", "*", "--"),
         FRONTS: ("#17becf", "^", "--"), IN_PLANE: ("#bcbd22", "x", ":"),
         EST3D: ("#9467bd", "D", "-"),
         CONF: ("#7f7f7f", "v", "-"), CONF_EST: ("#8c564b", "P", "--")}


def plots(study: CrackStudy, out: Path) -> dict:
    """Accuracy against time (all routes, 1 % and 0.5 % lines) and against DOFs."""
    plt = pyplot()
    files = {}
    for key, x_of, xlabel in (("time", lambda s: s.elapsed, "wall time from the geometry [s]"),
                              ("dofs", lambda s: s.dofs, "DOFs")):
        fig, ax = plt.subplots(figsize=(8.4, 4.2))
        for r in ROUTES:
            st = [s for s in study.route(r) if s.error != 0]
            if st:
                col, mk, ls = STYLE[r]
                ax.loglog([x_of(s) for s in st], [abs(s.error) for s in st], marker=mk,
                          color=col, ls=ls, label=r)
        for t in TARGETS:
            ax.axhline(t, color="grey", ls=":", lw=0.8)
        files[key] = finish_plot(plt, fig, ax, out / f"adaptive_{study.case.name}_{key}.png",
                                 xlabel, f"{study.case.name}: accuracy against {key}",
                                 ylabel="|relative error|", legend_outside=True)
    return files


def adaptive_section(out: str | Path, quick: bool) -> tuple[str, str]:
    """(html, markdown) of the section; plots in ``out/adaptive/``."""
    import html as H

    out = Path(out) / "adaptive"
    out.mkdir(parents=True, exist_ok=True)
    hs = [f"<p>{H.escape(_INTRO)}</p>"]
    ms = [_INTRO, ""]
    for case in cases():
        study = run_study(case, quick)
        files = plots(study, out)
        title = f"{case.module.TITLE} ({case.name})"
        hs += [f"<h3>{H.escape(title)}</h3>", "<div class='row'>"]
        hs += [f"<img src='data:image/png;base64,{png_base64(f)}' alt='{k}'>"
               for k, f in files.items()]
        hs += ["</div>", html_table(SUMMARY_HEAD, summary_rows(study)),
               html_table(LEVEL_HEAD, level_rows(study))]
        ms += [f"### {title}", ""]
        ms += [f"![{k}](adaptive/{Path(f).name})" for k, f in files.items()]
        ms += ["", md_table(SUMMARY_HEAD, summary_rows(study)), "",
               md_table(LEVEL_HEAD, level_rows(study)), ""]
    return "\n".join(hs), "\n".join(ms)


_INTRO = ("Routes from the cut geometry to the answer for the crack cases, timed in one run: "
          "the uniform P2 sequence of the case, adaptive refinement of the embedding mesh "
          "(estimator or fronts; in-plane refinement of a layered mesh with its z-steps halved "
          "in the columns where a tetrahedron's smallest dihedral angle would drop below the "
          "case's bound, which is no lower than the finest uniform mesh's; the same with whole "
          "layers halved (bounded layers; the fronts route too); the same with the layers kept, "
          "which makes needles; or isotropic 3D bisection) re-cut exactly at every level, "
          "and conforming TetGen meshes with the "
          "crack as internal facets (uniform, or refined by the estimator). An adaptive "
          "route's time at a level is the sum over its levels. Speed-up: the uniform "
          "sequence's time to the same accuracy over the route's. Rate: slope of "
          "-log|error| against log DOFs over the last three levels. Effectivity: the "
          "Zienkiewicz-Zhu estimate over the exact energy-norm error (from the work of the "
          "load on the exact solution; '-' where that error is below ten times the "
          "reference's accuracy). See validation/adaptive.py.")
