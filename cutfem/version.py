"""The version of cutfem (one place: the package, its metadata and the outputs read it here)."""

__version__ = "0.1.0"
