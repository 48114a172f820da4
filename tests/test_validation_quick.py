"""Every validation case in quick mode: the measured values are within the case's tolerance.

One test per case (``cutfem.validation.runner.CASES``); the full refinement study is
``python -m cutfem.validation.report --out DIR``.
"""

import pytest

from cutfem.validation.runner import CASES, run_case


@pytest.mark.parametrize("name", CASES)
def test_case_quick(name):
    rep = run_case(name, quick=True)
    bad = [(v.label, v.final_error, v.tol) for v in rep.variants
           if v.required and not v.within_tol]
    notes = [n for r in rep.results for n in r.notes]
    assert not notes, notes
    assert not bad, f"{name}: beyond tolerance {bad}"
    assert rep.passed
