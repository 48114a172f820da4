"""The memory estimate of a whole scene run, checked before its mesh is generated.

A scene's box mesh, embedded mesh, problem and solve are each estimated by the layer that builds
them (:mod:`cutfem.box_meshes`, :mod:`cutfem.cutting.footprint`, :mod:`cutfem.fem.footprint`);
here they are chained in the order the run builds them, keeping what each keeps, so that a run
that cannot fit is refused in milliseconds, before any of it is allocated, with the estimate
and the available memory (:class:`~cutfem.errors.ResourceError`). Cuts are estimated when they
are applied (their size depends on what they cross).
"""

from __future__ import annotations

import math

from ..box_meshes import box_mesh_counts, box_mesh_footprint
from ..cutting.footprint import uncut_footprint
from ..fem import make_material
from ..fem.footprint import dof_count, problem_footprint
from ..mesh_input import validation_footprint
from ..resources import Footprint, format_count, require
from .specs import SceneSpec

#: Writing the first frame: importing pyvista (measured 62.7 MiB of resident memory) and the
#: per-element arrays of the VTU and VTP files (stress, fields, connectivity copies).
OUTPUT_BYTES = 64 * 2**20
OUTPUT_BYTES_PER_ELEMENT = 200
#: Vectors of n_dofs floats a dynamic run keeps besides a static one's (mass, velocity,
#: acceleration, predictor, previous state, their transfers across cuts).
DYNAMIC_VECTORS = 12


def scene_footprint(spec: SceneSpec, n_nodes: int, n_elements: int, dim: int = 3
                    ) -> list[tuple[str, Footprint]]:
    """The estimated memory of each stage of a run of ``spec`` on a mesh of ``n_nodes`` and
    ``n_elements`` (before cuts), in the order the run builds them."""
    box = spec.mesh.box
    mesh = (box_mesh_footprint(box.cells, box.pattern, box.perturb) if box is not None else
            validation_footprint(n_nodes, n_elements, dim))
    stages = [("mesh generation" if box is not None else "mesh validation", mesh),
              ("embedded mesh", uncut_footprint(n_elements, dim))]
    if dim == 3:
        d, mat = spec.discretization, spec.material
        nonlinear = spec.dynamic or not make_material(mat.model, lam=mat.lam, mu=mat.mu).linear
        solve = problem_footprint(n_nodes, n_elements, d.order, spec.solver.linear, nonlinear)
        if spec.dynamic:
            vectors = 8 * DYNAMIC_VECTORS * dof_count(n_nodes, n_elements, d.order)
            solve = solve + Footprint(vectors, vectors)
        stages.append(("solve", solve))
    stages.append(("output", Footprint(OUTPUT_BYTES + OUTPUT_BYTES_PER_ELEMENT * n_elements, 0)))
    return stages


def peak_stage(stages: list[tuple[str, Footprint]]) -> tuple[int, str]:
    """The peak of the chained stages and the stage at which it is reached."""
    kept, peak, where = 0, 0, ""
    for name, fp in stages:
        if kept + fp.peak > peak:
            peak, where = kept + fp.peak, name
        kept += fp.retained
    return peak, where


def require_scene(spec: SceneSpec, n_nodes: int, n_elements: int, dim: int = 3) -> None:
    """Refuse a run of ``spec`` whose estimate exceeds the available memory.

    Raises
    ------
    ResourceError
        Naming the scene, the mesh size, the stage where the peak falls and the estimate.
    """
    peak, where = peak_stage(scene_footprint(spec, n_nodes, n_elements, dim))
    kind = "tetrahedra" if dim == 3 else "triangles"
    box = spec.mesh.box
    about = [f"box mesh of {format_count(math.prod(box.cells))} cells"] if box else []
    if dim == 3:
        d = spec.discretization
        about += [f"P{d.order}", f"about {format_count(dof_count(n_nodes, n_elements, d.order))}"
                  f" DOFs", f"{spec.solver.linear} solver"]
    require(peak, f"{spec.source}: the run on {format_count(n_elements)} {kind} "
                  f"({', '.join(about)}; peak in the {where})")


def require_box_scene(spec: SceneSpec) -> None:
    """:func:`require_scene` for the box mesh of ``spec``, from its cell counts alone."""
    box = spec.mesh.box
    nodes, elements = box_mesh_counts(box.cells, box.pattern)
    require_scene(spec, nodes, elements, len(box.cells))
