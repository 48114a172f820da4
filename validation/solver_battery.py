"""The solver battery: Newton on every material, regime, element, cut and unit system.

A cantilever (length ``L``, square section ``h = L / 10``, clamped at ``x = 0``, a dead
traction on ``x = L`` sized to give a bending strain ``strain`` at the root) is solved with
{linear, St. Venant-Kirchhoff, Neo-Hookean} x {static, backward Euler, Newmark} x {P1, P2} x
{uncut, notched through elements, notched along element faces} x strains 1e-9 to 0.3 x units
(mm-MPa-t: aluminium, L = 200 mm; m-Pa-kg: steel, L = 1 m). Every case records its Newton
iterations, the final residual relative to the step's reference and the observed order of the
last iterations (``log(d_k / d_k-1) / log(d_k-1 / d_k-2)`` of the Newton decrements ``d``).

Newton is asked for 1e-13 (so that the last iterations show the method's order) and every
case must reach 1e-10 or its round-off floor. Pass rules (``check``): every step converges
that way; a linear material takes one iteration per step;
Neo-Hookean at strain 1e-7 at most two; in every step the last Newton iteration contracts the
decrement at least twice as strongly as the one before (``_contraction``: about 1 for linear
convergence, the previous contraction itself for quadratic convergence). The observed order of
the last three decrements of the longest step is printed beside it: a step of four or five
iterations reaches the tolerance while entering the asymptotic regime, where an order fitted to
three decrements is 1.2 to 2; run on to the round-off floor, the affine-invariant Lipschitz
estimate ``2 d_k+1 / d_k^2`` settles to a constant (tests/test_solver_battery.py).

Run ``python validation/solver_battery.py [--quick]`` for the table.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time
from dataclasses import dataclass

import numpy as np

import cutfem
from cutfem.fem import Dynamics, LinearElastic, NeoHookean, Problem, StVenantKirchhoff

UNITS = {
    # L, E, nu, density
    "mm-MPa-t": (200.0, 70000.0, 0.33, 2.7e-9),
    "m-Pa-kg": (1.0, 2.1e11, 0.3, 7850.0),
}
MATERIALS = {"linear": LinearElastic, "stvk": StVenantKirchhoff, "neo-hookean": NeoHookean}
REGIMES = ("static", "backward-euler", "newmark")
CUTS = ("uncut", "through", "faces")
STRAINS = (1e-9, 1e-7, 1e-5, 1e-3, 3e-2, 0.3)
# asked of Newton: tighter than what is required, so that the last iterations are seen
RTOL = 1e-13
#: what every case must reach (or its round-off floor)
REQUIRED = 1e-10
#: largest ratio of the last two contractions of a step's Newton decrements (_contraction)
CONTRACTION = 0.5
TIME_STEPS = 3


@dataclass
class Case:
    """One battery entry."""

    material: str
    regime: str
    order: int
    cut: str
    strain: float
    units: str


@dataclass
class Outcome:
    """What one case did: Newton iterations per step, the worst final relative residual,
    the observed order of the last iterations of the longest step, floor use, time."""

    case: Case
    iterations: list
    residual: float
    order: float
    at_floor: bool
    seconds: float
    error: str = ""
    contraction: float = float("nan")


def cases(quick: bool = False) -> list[Case]:
    """Every case of the battery (``quick``: P1, three strains, both units)."""
    strains = (1e-9, 1e-5, 0.3) if quick else STRAINS
    orders = (1,) if quick else (1, 2)
    return [Case(*c) for c in itertools.product(MATERIALS, REGIMES, orders, CUTS, strains,
                                                UNITS)]


def _notch(L: float, h: float, where: str):
    """A notch from the top surface down to 0.4 h (through elements) or to 0.5 h on the
    element faces x = L / 2, y = h / 2 (cells 8 x 2 x 2)."""
    x0, y0 = (0.53 * L, 0.4 * h) if where == "through" else (0.5 * L, 0.5 * h)
    pts = np.array([[x0, y0, -0.1 * h], [x0, 1.1 * h, -0.1 * h], [x0, 1.1 * h, 1.1 * h],
                    [x0, y0, 1.1 * h]])
    return pts, np.array([[0, 1, 2], [0, 2, 3]])


def build(case: Case) -> Problem:
    """The problem of a case."""
    L, E, nu, rho = UNITS[case.units]
    h = L / 10
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((L, h, h), (8, 2, 2), "6tet"))
    integration = "element"
    if case.cut != "uncut":
        emb = emb.cut(_notch(L, h, case.cut))
        integration = "fragment"
    mat = MATERIALS[case.material].from_E_nu(E, nu, density=rho)
    prob = Problem(emb, mat, order=case.order, integration=integration)
    prob.add_dirichlet("x-")
    # root bending stress of a tip load P = t h^2: sigma = 6 P L / h^3 = 6 t L / h
    prob.add_traction("x+", traction=(0.0, 0.0, -case.strain * E * h / (6 * L)))
    return prob


def _time_step(case: Case) -> float:
    """A tenth of the first bending period (Euler-Bernoulli)."""
    L, E, _, rho = UNITS[case.units]
    h = L / 10
    omega = 1.875**2 * math.sqrt(E * h**2 / (12 * rho * L**4))
    return 0.1 * 2 * math.pi / omega


def _resolved_decrements(stats, margin: float = 10.0) -> list:
    """The Newton decrements of a step taken at iterates whose residual is above ``margin``
    times the round-off floor (the relative error of a decrement is about floor / residual:
    iterates stall at a fifth of the floor)."""
    return [d for d, r, f in zip(stats.decrements, stats.residuals, stats.floors, strict=False)
            if r > margin * f]


def _order(stats) -> float:
    """Observed order of convergence of a step from its last three resolved Newton
    decrements (the energy norm of the steps; residual norms mix in the tangent's conditioning
    before the asymptotic regime). NaN when fewer than three remain."""
    dec = _resolved_decrements(stats)
    if len(dec) < 3 or min(dec[-3:]) <= 0 or dec[-2] == dec[-3]:
        return float("nan")
    return math.log(dec[-1] / dec[-2]) / math.log(dec[-2] / dec[-3])


def _contracting(dec: list) -> list:
    """The decrements from the first one a contraction below one half reached: the iterations
    inside Newton's region of contraction. A load step that bends a beam starts outside it (its
    first full step stretches the beam and the next decrement is still 0.7 of the first), and a
    ratio of contractions taken across that entry says nothing about the rate."""
    for k in range(1, len(dec)):
        if dec[k] < 0.5 * dec[k - 1]:
            return dec[k:]
    return []


def _contraction(stats) -> float:
    """Contraction of the step's last Newton decrement over the one before, as a fraction of
    the contraction before that: ``(d_k / d_k-1) / (d_k-1 / d_k-2)``, over the decrements
    inside the region of contraction (:func:`_contracting`) of iterates above the floor.
    Linear convergence keeps it near 1; superlinear convergence drives it down (quadratic: it
    equals ``d_k-1 / d_k-2``). The last decrement may carry a relative error near one (its
    iterate is close to the floor), which moves a quadratic ratio of 1e-3 by a factor two, not
    across the 0.5 of the rule. NaN with fewer than three such decrements: the step converged
    before its rate could be seen (the deep tests of tests/test_solver_battery.py run such
    steps on to the floor)."""
    dec = _contracting(_resolved_decrements(stats, margin=1.0))
    if len(dec) < 3 or min(dec[-3:]) <= 0:
        return float("nan")
    return (dec[-1] / dec[-2]) / (dec[-2] / dec[-3])


def run(case: Case) -> Outcome:
    """Solve one case and summarise its Newton history."""
    t0 = time.perf_counter()
    try:
        prob = build(case)
        if case.regime == "static":
            steps = 1 if case.strain < 0.01 else 8
            res = prob.solve(load_steps=steps, rtol=RTOL, linear_rtol=RTOL, max_iterations=30)
            stats = res.steps
        else:
            dyn = Dynamics(prob, scheme=case.regime, rtol=RTOL, max_iterations=30)
            dyn.opts.linear_rtol = RTOL
            for _ in range(TIME_STEPS):
                dyn.step(_time_step(case))
            stats = dyn.log.stats
    except cutfem.CutfemError as err:
        return Outcome(case, [], float("nan"), float("nan"), False,
                       time.perf_counter() - t0, f"{type(err).__name__}: {err}")
    iterations = [len(st.residuals) - 1 for st in stats]
    worst = max(stats, key=lambda st: len(st.residuals))
    residual = max(st.residuals[-1] / st.reference for st in stats)
    ratios = [q for q in map(_contraction, stats) if not math.isnan(q)]
    return Outcome(case, iterations, residual, _order(worst),
                   any(getattr(st, "at_floor", False) for st in stats),
                   time.perf_counter() - t0, contraction=max(ratios, default=float("nan")))


def check(out: Outcome) -> list[str]:
    """The pass rules a case breaks (empty when it passes)."""
    c = out.case
    if out.error:
        return [out.error]
    problems = []
    if not (out.residual <= REQUIRED or out.at_floor):
        problems.append(f"final relative residual {out.residual:.1e}")
    if c.material == "linear" and max(out.iterations) != 1:
        problems.append(f"linear material took {max(out.iterations)} iterations")
    if c.material == "neo-hookean" and c.strain == 1e-7 and max(out.iterations) > 2:
        problems.append(f"Neo-Hookean at strain 1e-7 took {max(out.iterations)} iterations")
    if out.contraction > CONTRACTION:
        problems.append(f"last Newton iteration contracts {out.contraction:.2f} of the one "
                        f"before (order {out.order:.2f}): not superlinear")
    return problems


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="P1 and three strains only")
    args = ap.parse_args()
    print("| material | regime | P | cut | strain | units | Newton its per step | "
          "final rel. residual | order | contraction ratio | floor | s | problems |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    failures = 0
    for case in cases(args.quick):
        out = run(case)
        bad = check(out)
        failures += bool(bad)
        its = ",".join(map(str, out.iterations))
        print(f"| {case.material} | {case.regime} | {case.order} | {case.cut} | "
              f"{case.strain:g} | {case.units} | {its} | {out.residual:.1e} | "
              f"{out.order:.2f} | {out.contraction:.2g} | {'yes' if out.at_floor else ''} | "
              f"{out.seconds:.2f} | "
              f"{'; '.join(bad)} |", flush=True)
    print(f"\n{failures} failing case(s)")


if __name__ == "__main__":
    main()
