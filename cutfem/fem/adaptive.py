"""Adaptive refinement of the embedding mesh: solve, estimate, mark, refine, cut again.

Every level cuts the (refined) background mesh with the same surfaces from scratch, exactly as
the first level does, so the cut geometry never depends on the refinement history. Marking:

* ``"estimator"``: Doerfler marking of the background tetrahedra by the Zienkiewicz-Zhu
  estimate (:func:`~cutfem.fem.estimate.estimate_error`, the copies of a tetrahedron summed in
  square): the fewest tetrahedra that hold ``fraction`` of the estimated squared error;
* ``"fronts"``: the tetrahedra within ``front_distance`` times their own size of a cut front
  (the boundary edges of the cut surfaces inside the mesh, :func:`cutfem.refine.front_segments`):
  repeated, this grades the mesh geometrically towards the fronts.

Refinement: :func:`cutfem.refine.bisect` for a tetrahedral background (marked tetrahedra
bisected ``bisections`` times, 3 = one halving), :meth:`cutfem.refine.LayeredMesh.refined` for
a layered one (one red refinement of the triangles under the marked tetrahedra = one halving in
the plane), followed with ``min_dihedral`` by its ``bounded`` (:class:`cutfem.refine.LayeredMesh`:
layers halved through the whole mesh where the in-plane refinement made needles below that
angle; :class:`cutfem.local_layers.LocalLayeredMesh`: z-steps halved only in the needles' columns).

Example
-------
>>> import cutfem
>>> from cutfem.fem import LinearElastic, Problem, solve_adaptive
>>> def build(emb):
...     pb = Problem(emb, LinearElastic.from_E_nu(70000, 0.0), order=2, integration="fragment")
...     pb.add_dirichlet("x-")
...     pb.add_traction("x+", (0, -1, 0))
...     return pb
>>> levels = solve_adaptive(cutfem.box_mesh((10, 2, 1), (5, 1, 1)), [], build,
...                         max_levels=1)                                   # doctest: +SKIP
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import skfem

from ..cutting.embedded import EmbeddedMesh
from ..errors import CutfemError
from ..local_layers import LocalLayeredMesh
from ..refine import (
    LayeredMesh,
    bisect,
    front_segments,
    mesh_min_dihedral,
    tet_front_distance,
    tet_size,
)
from .estimate import ErrorEstimate, estimate_error

STRATEGIES = ("estimator", "fronts")


@dataclass
class AdaptiveLevel:
    """One level of :func:`solve_adaptive`.

    Attributes
    ----------
    level : int
    background : skfem.MeshTet
        The embedding mesh of this level (before cutting).
    emb : EmbeddedMesh
        It, cut with the surfaces.
    problem : Problem
    result : StaticResult
    estimate : ErrorEstimate
    min_dihedral : float
        Smallest dihedral angle of ``background`` (degrees).
    n_dofs, n_elements : int
        DOFs of the problem and elements (copies) of ``emb``.
    marked : ndarray or None
        Background tetrahedra marked for refinement (None on the last level).
    times : dict
        Wall seconds: ``refine`` (making this background from the previous one), ``cut``,
        ``solve`` (problem set-up and solve), ``estimate``, ``total``.
    """

    level: int
    background: skfem.MeshTet
    emb: object
    problem: object
    result: object
    estimate: ErrorEstimate
    min_dihedral: float
    n_dofs: int = 0
    n_elements: int = 0
    marked: np.ndarray | None = None
    times: dict = field(default_factory=dict)


def doerfler(eta2: np.ndarray, fraction: float) -> np.ndarray:
    """The fewest indices whose ``eta2`` sum to at least ``fraction`` of the total (largest
    first; ties broken by index)."""
    eta2 = np.asarray(eta2, dtype=float)
    total = float(eta2.sum())
    if total <= 0:
        return np.zeros(0, dtype=np.int64)
    order = np.lexsort((np.arange(len(eta2)), -eta2))
    k = int(np.searchsorted(np.cumsum(eta2[order]), fraction * total * (1 - 1e-12))) + 1
    return np.sort(order[:min(k, len(eta2))])


def _check(strategy, fraction, max_levels, target_error, front_distance, bisections,
           max_dofs=None):
    if strategy not in STRATEGIES:
        raise CutfemError(f"adapt: strategy must be one of {STRATEGIES}, got {strategy!r}")
    if not (0 < fraction <= 1):
        raise CutfemError(f"adapt: fraction must lie in (0, 1], got {fraction}")
    if int(max_levels) != max_levels or max_levels < 0:
        raise CutfemError(f"adapt: max_levels must be an integer >= 0, got {max_levels}")
    if target_error is not None and not target_error > 0:
        raise CutfemError(f"adapt: target_error must be > 0, got {target_error}")
    if max_dofs is not None and not max_dofs >= 1:
        raise CutfemError(f"adapt: max_dofs must be >= 1, got {max_dofs}")
    if not front_distance > 0:
        raise CutfemError(f"adapt: front_distance must be > 0, got {front_distance}")
    if int(bisections) != bisections or bisections < 1:
        raise CutfemError(f"adapt: bisections must be an integer >= 1, got {bisections}")


def _cut(mesh, surfaces, carve):
    emb = EmbeddedMesh(mesh)
    for s in surfaces:
        emb = emb.cut(s)
    if carve is not None:
        emb = emb.carve(carve)
    return emb


def mark(strategy: str, level: AdaptiveLevel, fraction: float, front_distance: float,
         segments: np.ndarray) -> np.ndarray:
    """Background tetrahedra to refine after ``level``."""
    if strategy == "estimator":
        return doerfler(level.estimate.per_parent(level.emb) ** 2, fraction)
    bg = level.background
    near = tet_front_distance(bg, segments) <= front_distance * tet_size(bg)
    return np.flatnonzero(near)


def solve_adaptive(background: skfem.MeshTet | LayeredMesh, surfaces: Sequence,
                   build: Callable, *, carve=None, strategy: str = "estimator",
                   fraction: float = 0.5, max_levels: int = 6,
                   target_error: float | None = None, max_dofs: int | None = None,
                   front_distance: float = 1.0,
                   bisections: int = 3, min_dihedral: float | None = None,
                   solve: dict | Callable | None = None,
                   embed: Callable | None = None,
                   on_level: Callable[[AdaptiveLevel], bool | None] | None = None,
                   keep: bool = False) -> list[AdaptiveLevel]:
    """Solve on a sequence of refined embedding meshes.

    Parameters
    ----------
    background : skfem.MeshTet, LayeredMesh or LocalLayeredMesh
        The first embedding mesh.
    surfaces : sequence of (points, triangles)
        Cut, in this order, into every level's background (``EmbeddedMesh.cut``).
    build : callable
        ``build(emb) -> Problem`` with its constraints and loads.
    carve : closed surface, optional
        Carved after the cuts (``EmbeddedMesh.carve``).
    strategy : ``"estimator"`` or ``"fronts"``
    fraction : float
        Doerfler fraction of the estimated squared error (``"estimator"``).
    max_levels : int
        Refinements at most (``max_levels + 1`` solves).
    target_error : float, optional
        Stop once the estimated relative energy error (:attr:`ErrorEstimate.relative`) is at
        most this.
    max_dofs : int, optional
        Stop once a level has at least this many DOFs.
    front_distance : float
        ``"fronts"``: refine tetrahedra within this many of their own sizes of a front.
    bisections : int
        Bisections of a marked tetrahedron per level (tetrahedral background; 3 halve it).
    min_dihedral : float, optional
        Layered background: keep every tetrahedron's smallest dihedral angle at least this
        many degrees, the first mesh included (:meth:`cutfem.refine.LayeredMesh.bounded`:
        layers halved under needles, through the whole cross-section;
        :meth:`cutfem.local_layers.LocalLayeredMesh.bounded`: the z-steps halved only in the columns
        of the needles, with a 2:1 transition; both refine flat prisms in the plane). None:
        in-plane refinement only, the layers are kept (needles form as the triangles shrink).
    solve : dict or callable, optional
        Keyword arguments of :meth:`Problem.solve`, or ``solve(problem) -> dict`` of them.
    embed : callable, optional
        ``embed(background) -> EmbeddedMesh``, how a background mesh becomes the simulation
        mesh (default: cut with ``surfaces``, then ``carve``); e.g. a conforming mesh split
        along internal facets.
    on_level : callable, optional
        Called with each level as it is done; a true return value stops the loop there.
    keep : bool
        Keep every level's meshes, problem and result (default: only the last level's, the
        others keep their numbers: estimate, DOFs, times, the result's timings).

    Returns
    -------
    list of AdaptiveLevel
    """
    _check(strategy, fraction, max_levels, target_error, front_distance, bisections, max_dofs)
    if min_dihedral is not None and not 0 < min_dihedral < 45:
        raise CutfemError(f"adapt: min_dihedral must lie in (0, 45) degrees, got {min_dihedral}")
    layered = (background if isinstance(background, (LayeredMesh, LocalLayeredMesh))
               else None)
    if layered is not None and min_dihedral is not None:
        layered = layered.bounded(min_dihedral)
    mesh = layered.mesh if layered is not None else background
    surfaces = list(surfaces)
    segments = front_segments(surfaces, (mesh.p.min(axis=1), mesh.p.max(axis=1)))
    if strategy == "fronts" and len(segments) == 0:
        raise CutfemError("adapt: strategy 'fronts' needs cut surfaces with fronts inside the "
                          "mesh (boundary edges of an open cut surface)")
    levels: list[AdaptiveLevel] = []
    t_refine = 0.0
    for k in range(int(max_levels) + 1):
        t0 = time.perf_counter()
        emb = embed(mesh) if embed is not None else _cut(mesh, surfaces, carve)
        t1 = time.perf_counter()
        pb = build(emb)
        res = pb.solve(**(solve(pb) if callable(solve) else solve or {}))
        t2 = time.perf_counter()
        est = estimate_error(pb, res.u)
        t3 = time.perf_counter()
        lev = AdaptiveLevel(level=k, background=mesh, emb=emb, problem=pb, result=res,
                            estimate=est, min_dihedral=mesh_min_dihedral(mesh),
                            n_dofs=int(pb.n_dofs), n_elements=int(emb.n_elements),
                            times={"refine": t_refine, "cut": t1 - t0, "solve": t2 - t1,
                                   "estimate": t3 - t2})
        lev.times["total"] = sum(lev.times.values())
        done = (k == max_levels or (target_error is not None and est.relative <= target_error)
                or (max_dofs is not None and pb.n_dofs >= max_dofs))
        if not done:
            lev.marked = mark(strategy, lev, fraction, front_distance, segments)
            done = len(lev.marked) == 0
        if levels and not keep:
            prev = levels[-1]
            prev.background = prev.emb = prev.problem = None
        levels.append(lev)
        if on_level is not None and on_level(lev):
            lev.marked, done = None, True
        if done:
            break
        t0 = time.perf_counter()
        if layered is not None:
            layered, _ = layered.refined(lev.marked)
            if min_dihedral is not None:
                layered = layered.bounded(min_dihedral)
            mesh = layered.mesh
        else:
            mesh, _ = bisect(mesh, lev.marked, bisections)
        t_refine = time.perf_counter() - t0
    return levels


__all__ = ["AdaptiveLevel", "STRATEGIES", "doerfler", "mark", "solve_adaptive"]
