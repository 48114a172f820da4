"""Memory estimates of the embedded mesh: building it from a mesh, and a cut.

The figures are fitted to the peak resident memory measured with
``validation/bench/bench_memory.py`` (docs/performance.md) and checked by
``tests/test_resources.py``; :mod:`cutfem.resources` compares them with the available memory
before anything is allocated.
"""

from __future__ import annotations

from ..mesh_input import mesh_counts
from ..resources import Footprint, building, format_count
from .kernels import kernel_name

#: Peak bytes per original element of an uncut embedded mesh built from a mesh: its validated
#: copy, the rest topology (faces sorted and made unique, neighbours, bounding boxes, element
#: vertices), the node slots and the simulation mesh. Measured 857 B per tetrahedron (5tet,
#: 6tet and bcc meshes of 3-4e5 tetrahedra, 742 B kept) and 552-572 B per triangle (0.8-6.4e5
#: triangles, all kept).
PEAK_BYTES_PER_ELEMENT = {3: 880, 2: 580}
KEPT_BYTES_PER_ELEMENT = {3: 760, 2: 580}

#: Peak bytes of a cut per (tetrahedron, inserted polygon) pair: on the pure-Python reference
#: path the exact convex pieces of the subdivision (Python integers and fractions), kept in the
#: new mesh's states, measured 14-15 KB per pair on plane cuts of 3e3 and 1.3e4 pairs; with the
#: compiled kernel flat states (plane ids) and the glue decided on them, measured about 7 KB
#: per pair (copies included) on the 8x8x8 cut of tests/test_resources.py. Each cut mesh also
#: splices its per-copy arrays (about 52 B per copy).
BYTES_PER_CUT_PAIR = {"reference": 16_000, "compiled": 8_000}
BYTES_PER_COPY = 60


def uncut_footprint(n_elements: int, dim: int = 3) -> Footprint:
    """Estimated memory of ``EmbeddedMesh(mesh)`` for a mesh of these sizes: the validated
    copy of the input, the rest topology and the uncut simulation mesh (the nodes, a sixth of
    the tetrahedra or half the triangles of a typical mesh, are in the per-element figure)."""
    return Footprint(PEAK_BYTES_PER_ELEMENT[dim] * n_elements,
                     KEPT_BYTES_PER_ELEMENT[dim] * n_elements)


def cut_footprint(pairs: int, n_elements: int) -> Footprint:
    """Estimated memory of a cut that inserts ``pairs`` (element, polygon) pairs into a mesh of
    ``n_elements`` copies (the new mesh is kept)."""
    path = "reference" if kernel_name() == "reference" else "compiled"
    nbytes = BYTES_PER_CUT_PAIR[path] * pairs + BYTES_PER_COPY * n_elements
    return Footprint(nbytes, nbytes)


def building_embedded(mesh, dim: int):
    """The :func:`~cutfem.resources.building` context of ``EmbeddedMesh(mesh)``: the estimate
    checked first, a ``MemoryError`` reported as a resource error."""
    counts = mesh_counts(mesh)
    if counts is None:                  # not a mesh: the validation says what is wrong
        return building("an embedded mesh")
    elements = counts[1]
    kind = "tetrahedra" if dim == 3 else "triangles"
    return building(f"embedded mesh of {format_count(elements)} {kind}",
                    uncut_footprint(elements, dim).peak)


def building_cut(insertions: dict, n_elements: int):
    """The :func:`~cutfem.resources.building` context of a cut with ``insertions`` (element ->
    inserted pieces, from the soup distribution)."""
    pairs = sum(len(v) for v in insertions.values())
    return building(f"cut of {format_count(len(insertions))} elements "
                    f"({format_count(pairs)} inserted pieces)",
                    cut_footprint(pairs, n_elements).peak)
