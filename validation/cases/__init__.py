"""Validation cases: one module per case (see :mod:`validation.runner` for the protocol)."""
