"""Validation suite of cutfem: reference cases, refinement studies and the HTML report.

``python -m validation.report --out DIR [--quick]`` builds the report; see docs/validation.md.
"""
