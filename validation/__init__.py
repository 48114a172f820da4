"""Validation suite of cutfem: reference cases, refinement studies and the HTML report.

``python -m cutfem.validation.report --out DIR [--quick]`` builds the report; see
docs/validation.md.
"""
