"""The ``[adapt]`` section: the embedding mesh to refine, the solve options, the level records.

The runner (:mod:`cutfem.scene.runner`) hands these to :func:`cutfem.fem.solve_adaptive`, which
solves, estimates, marks, refines and cuts the refined mesh again with the scene's cuts from
scratch at every level; the last level's solution is the run's result.
"""

from __future__ import annotations

from ..fem import solve_adaptive
from ..local_layers import LocalLayeredMesh
from ..refine import LayeredMesh
from .build import cut_surface
from .specs import SceneSpec

#: the refinements that keep ``min_dihedral``
BOUNDED = ("local-layers", "bounded-layers")


def run_levels(spec: SceneSpec, mesh, bounds, embed, build) -> tuple[list, list[dict]]:
    """Every level of the ``[adapt]`` run: ``(levels, records)`` (:func:`level_record`)."""
    a = spec.adapt
    surfaces = [cut_surface(spec, i, bounds) for i, c in enumerate(spec.cut) if not c.carve]
    records: list[dict] = []
    levels = solve_adaptive(
        adaptive_background(spec, mesh), surfaces, build, embed=embed, strategy=a.strategy,
        fraction=a.fraction, max_levels=a.max_levels, target_error=a.target_error,
        front_distance=a.front_distance, bisections=a.bisections,
        min_dihedral=a.min_dihedral if a.refinement in BOUNDED else None,
        solve=solve_options(spec),
        on_level=lambda lev: records.append(level_record(lev)))
    return levels, records


def adaptive_background(spec: SceneSpec, mesh):
    """The first embedding mesh: the ``[mesh]`` itself (``refinement = "bisect"``), or for
    the layered refinements the box's cells as a layered mesh (squares cut by a diagonal, one
    layer per cell in z), refined in the x-y plane: ``"layers"`` keeps the layers,
    ``"bounded-layers"`` halves whole layers wherever a tetrahedron's smallest dihedral angle
    would drop below ``min_dihedral``, ``"local-layers"`` (a
    :class:`~cutfem.local_layers.LocalLayeredMesh`) halves the z-steps only in those columns."""
    r = spec.adapt.refinement
    if r in ("layers", "bounded-layers", "local-layers"):
        b = spec.mesh.box
        return (LocalLayeredMesh if r == "local-layers" else LayeredMesh).box(
            b.size, b.cells, b.origin)
    return mesh


def solve_options(spec: SceneSpec) -> dict:
    """The keyword arguments of :meth:`cutfem.fem.Problem.solve` from ``[solver]``."""
    sv = spec.solver
    return {"load_steps": sv.load_steps, "solver": sv.linear, "free_pieces": sv.free_pieces,
            "rtol": sv.newton_tol, "max_iterations": sv.max_newton, "linear_rtol": sv.rtol}


def level_record(lev) -> dict:
    """One level for ``summary.json``'s ``adapt.levels``."""
    return {"level": int(lev.level), "dofs": int(lev.n_dofs),
            "elements": int(lev.n_elements),
            "background_tetrahedra": int(lev.background.t.shape[1])
            if lev.background is not None else None,
            "min_dihedral": float(lev.min_dihedral), **lev.estimate.summary(),
            "marked": None if lev.marked is None else int(len(lev.marked)),
            "seconds": {k: float(v) for k, v in lev.times.items()}}


__all__ = ["BOUNDED", "adaptive_background", "level_record", "run_levels", "solve_options"]
