"""Validation cases: one module per case (see :mod:`cutfem.validation.runner` for the protocol)."""
