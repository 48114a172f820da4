"""The solver battery (validation/solver_battery.py): every case converges by its rules.

The default run takes every material and regime with P1 on four corners of the rest: uncut at
strain 1e-9 in SI (round-off regime), notched through elements at 1e-5 in mm-MPa-t (service
loads), and at 0.3 (large deformation) notched along faces in SI and through elements in
mm-MPa-t; the whole battery (P2, six strains, every cut and unit) runs with ``pytest -m slow``.
"""

import pytest

from cutfem.validation.solver_battery import Case, cases, check, run

CORNERS = {("uncut", 1e-9, "m-Pa-kg"), ("through", 1e-5, "mm-MPa-t"),
           ("faces", 0.3, "m-Pa-kg"), ("through", 0.3, "mm-MPa-t")}
QUICK = [c for c in cases(quick=True) if (c.cut, c.strain, c.units) in CORNERS]


def _id(case: Case) -> str:
    return f"{case.material}-{case.regime}-P{case.order}-{case.cut}-{case.strain:g}-{case.units}"


@pytest.mark.parametrize("case", QUICK, ids=_id)
def test_battery_quick(case):
    out = run(case)
    assert check(out) == [], (out.iterations, out.residual, out.order)


@pytest.mark.slow
@pytest.mark.parametrize("case", [c for c in cases() if c not in QUICK], ids=_id)
def test_battery_full(case):
    out = run(case)
    assert check(out) == [], (out.iterations, out.residual, out.order)


def test_the_rules_catch_a_linear_material_taking_two_iterations():
    from cutfem.validation.solver_battery import Outcome

    case = Case("linear", "static", 1, "uncut", 1e-5, "m-Pa-kg")
    assert check(Outcome(case, [2], 1e-12, float("nan"), False, 0.0))
    assert check(Outcome(case, [1], 1e-12, float("nan"), False, 0.0)) == []
    slow = Case("neo-hookean", "newmark", 1, "uncut", 0.3, "m-Pa-kg")
    linear = Outcome(slow, [9], 1e-12, 1.1, False, 0.0, contraction=0.9)
    assert check(linear)                                           # linear convergence


def _deep_step(case: Case, tangent_at_start: bool = False, iterations: int = 40):
    """One Newton solve of ``case``'s first step run on to the round-off floor; with
    ``tangent_at_start`` the tangent of the first iterate is kept (modified Newton, which
    converges linearly)."""
    import numpy as np

    from cutfem.fem import Dynamics
    from cutfem.validation.solver_battery import _time_step, build

    prob = build(case)
    if tangent_at_start:
        first = {}
        original = prob.tangent

        def frozen(u, s=1.0):
            if "K" not in first:
                first["K"] = original(u, s)
            return first["K"]

        prob.tangent = frozen
    dyn = Dynamics(prob, scheme=case.regime, rtol=1e-30, max_iterations=iterations)
    dyn.opts.linear_rtol = 1e-15
    dyn.step(_time_step(case))
    st = dyn.log.stats[0]
    assert st.converged and np.all(np.isfinite(st.decrements))
    return st


@pytest.mark.parametrize("case", [Case("neo-hookean", "newmark", 1, "uncut", 0.03, "mm-MPa-t"),
                                  Case("stvk", "backward-euler", 1, "through", 0.03, "m-Pa-kg"),
                                  Case("neo-hookean", "newmark", 1, "faces", 0.3, "m-Pa-kg")],
                         ids=_id)
def test_newton_is_quadratic_when_run_to_the_floor(case):
    """Run on to the round-off floor, the affine-invariant Lipschitz estimate
    ``2 d_k+1 / d_k^2`` of the last two iterations settles (within 5x: a linearly converging
    Newton has it grow like ``1 / d_k``, by orders of magnitude per iteration here). The
    decrements are taken down to the floor (iterates stall at a fifth of it)."""
    from cutfem.validation.solver_battery import _resolved_decrements

    dec = _resolved_decrements(_deep_step(case), margin=1.0)
    w = [2 * b / a**2 for a, b in zip(dec[:-1], dec[1:], strict=True)]
    assert len(w) >= 2 and 1 / 5 <= w[-1] / w[-2] <= 5, (dec, w)


def test_the_rules_catch_a_linearly_converging_newton():
    """Modified Newton (the first tangent kept) converges linearly: the contraction rule
    flags it, and passes Newton itself (at strain 0.03, where Newton takes enough iterations
    inside its region of contraction for a rate to show; at 1e-3 it takes two)."""
    from cutfem.validation.solver_battery import _contraction

    case = Case("neo-hookean", "newmark", 1, "uncut", 1e-3, "mm-MPa-t")
    assert _contraction(_deep_step(case, tangent_at_start=True, iterations=100)) > 0.5
    case = Case("neo-hookean", "newmark", 1, "uncut", 0.03, "mm-MPa-t")
    assert _contraction(_deep_step(case)) < 0.5


def test_the_rate_is_judged_inside_the_region_of_contraction():
    """The bending overshoot (a first decrement barely contracted) is left out of the rate:
    decrements 56, 38, 0.12, 2e-4, 4e-10 are quadratic (2e-4 / 0.12^2 ~ 4e-10 / 2e-4^2), and
    the contraction ratio across the overshoot (0.51) would call them linear."""
    from cutfem.validation.solver_battery import _contracting

    dec = [56.4, 38.2, 0.122, 1.98e-4, 4.4e-10]
    assert _contracting(dec) == dec[2:]
    assert _contracting([1.0, 0.9, 0.8]) == []
