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
    assert check(Outcome(slow, [9], 1e-12, 1.1, False, 0.0))       # linear convergence
