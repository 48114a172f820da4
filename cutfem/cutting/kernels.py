"""Which cutting kernel runs (``CUTFEM_KERNEL``), and the comparison of the two in check mode.

* ``auto`` (the default): the compiled kernel when it is built (the C extension
  :mod:`cutfem.geometry.ckernel`, built at install), else the reference path, with one warning
  (:func:`cutfem.cutting.compiled.available`);
* ``compiled``: the compiled kernel (an error when it is not built);
* ``reference``: the pure-Python exact path the compiled one is tested against;
* ``check``: both, raising :class:`KernelMismatch` where their results differ (for tests): the
  states of every refined tetrahedron (pieces with vertices, supporting planes, facets in
  order, rings, rounded vertices, exact volumes; cells, origins, material, volumes rounded to
  nearest). The compiled states are the ones kept, so glue and surface downstream are made
  from them (``tests/test_kernel.py`` compares those with the reference path's separately).
"""

from __future__ import annotations

import os

from ..errors import CutfemError

KERNELS = ("auto", "compiled", "reference", "check")


class KernelMismatch(AssertionError):
    """The compiled kernel and the reference path gave different results."""


def kernel_name() -> str:
    """The kernel in use (see the module doc)."""
    name = os.environ.get("CUTFEM_KERNEL", "auto")
    if name not in KERNELS:
        raise CutfemError(f"CUTFEM_KERNEL must be one of {', '.join(KERNELS)}; got {name!r}")
    if name == "reference":
        return name
    from .compiled import available

    if name == "auto":
        return "compiled" if available() else "reference"
    if not available():
        raise CutfemError(f"CUTFEM_KERNEL={name} needs the compiled kernel, which is not built "
                          "(reinstall cutfem with a C compiler)")
    return name


def piece_difference(a, b) -> str:
    """What differs between two :class:`~cutfem.geometry.polyhedron.ConvexPiece` objects (''
    when nothing)."""
    if a.verts != b.verts:
        return "vertices"
    if a.vplanes != b.vplanes:
        return "supporting planes"
    if list(a.facets.items()) != list(b.facets.items()):
        return "facets"
    if a.fverts != b.fverts or a.bbox() != b.bbox():
        return "float vertices"
    if any(a.facet_polygon(k) != b.facet_polygon(k) for k in a.facets):
        return "facet rings"
    if a.volume() != b.volume():
        return "exact volumes"
    return ""


def state_difference(fast, ref) -> str:
    """What differs between two states of one tetrahedron ('' when nothing; None for an
    untouched tetrahedron)."""
    if (fast is None) != (ref is None):
        return f"touched: compiled {fast is not None}, reference {ref is not None}"
    if fast is None:
        return ""
    if fast.n_pieces != ref.n_pieces:
        return f"{fast.n_pieces} pieces against {ref.n_pieces}"
    for n, (a, b) in enumerate(zip(fast.pieces, ref.pieces, strict=True)):
        what = piece_difference(a, b)
        if what:
            return f"piece {n}: {what}"
    for name in ("piece_cell", "cell_material", "cell_origin"):
        if getattr(fast, name) != getattr(ref, name):
            return name
    if fast.cell_volumes != ref.cell_volumes:
        return "exact cell volumes"
    if fast.volume_floats != tuple(float(v) for v in ref.cell_volumes):
        return "cell volumes rounded to nearest"
    return ""


def check_states(fast: dict, ref: dict, tets) -> None:
    """Raise :class:`KernelMismatch` unless the two refinements agree tetrahedron for
    tetrahedron."""
    for t in tets:
        what = state_difference(fast.get(t), ref.get(t))
        if what:
            raise KernelMismatch(f"tetrahedron {t}: {what} differ")


__all__ = ["KERNELS", "KernelMismatch", "check_states", "kernel_name", "piece_difference",
           "state_difference"]
