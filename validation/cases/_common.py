"""Shared pieces of the validation cases: Beam B, cutting squares, timed solves.

Beam B (REFERENCES section 0): L = 200, h = 20, b = 10 mm, E = 70 000 MPa, nu = 0 (the nu = 0
trick makes the 3D solution exactly the 2D one, so one cell across the width is enough and the
clamped-edge singularity of nu != 0 is absent).
"""

from __future__ import annotations

import time

import numpy as np

import cutfem
from cutfem import merge_surfaces as merge  # noqa: F401  (used by the cases)
from cutfem.fem import Problem, make_material  # noqa: F401

from ..runner import CaseResult, LevelResult, Stopwatch, record_solve, rel_error  # noqa: F401

L, H, B, E = 200.0, 20.0, 10.0, 70000.0
I = B * H**3 / 12
A = B * H
K_SHEAR = 5.0 / 6.0                 # Cowper, nu = 0
G0 = E / 2.0                        # nu = 0
P_TIP = 100.0
M_END = 2.0e4


def rect(axis: int, value: float, lo, hi):
    """Two triangles of the axis-aligned rectangle ``x[axis] = value``, ``lo <= x <= hi`` in the
    two other coordinates (in increasing axis order)."""
    lo, hi = list(lo), list(hi)
    q = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]], float)
    return np.insert(q, axis, value, axis=1), np.array([[0, 1, 2], [0, 2, 3]])


def plane(point, normal, half: float):
    """A large square in a plane (``cutfem.examples.plane_square``)."""
    from cutfem.examples import plane_square

    return plane_square(point, normal, half)


_CACHE: dict = {}


def build(size, cells, surface=None, sw: Stopwatch | None = None, pattern: str = "6tet",
          perturb: float = 0.0, seed=None):
    """Box mesh, optionally cut; times the ``mesh`` and ``cut`` stages.

    The cut mesh is computed once per geometry and reused by the other variants (P1 / P2,
    element / fragment) of the same level; its measured mesh and cut times are charged to
    every variant, so the accuracy-versus-time comparison stays fair.
    """
    sw = sw or Stopwatch()
    key = (tuple(size), tuple(cells), pattern, perturb, seed,
           None if surface is None else (np.asarray(surface[0]).tobytes(),
                                         np.asarray(surface[1]).tobytes()))
    if key not in _CACHE:
        if len(_CACHE) > 64:
            _CACHE.clear()
        t0 = time.perf_counter()
        mesh = cutfem.box_mesh(size=size, cells=cells, pattern=pattern, perturb=perturb,
                               seed=seed)
        emb = cutfem.EmbeddedMesh(mesh)
        t1 = time.perf_counter()
        if surface is not None:
            emb = emb.cut(surface)
        _CACHE[key] = (emb, t1 - t0, time.perf_counter() - t1)
    emb, t_mesh, t_cut = _CACHE[key]
    sw.add("mesh", t_mesh)
    if surface is not None:
        sw.add("cut", t_cut)
    return emb


def clear_cache() -> None:
    """Forget the cached cut meshes."""
    _CACHE.clear()


def linear_material(nu: float = 0.0, E_: float = E, density: float = 0.0):
    return make_material("linear", E=E_, nu=nu, density=density)


def end_moment_traction(m: float = M_END, h: float = H, inertia: float = I):
    """``t_x = M (h/2 - y) / I`` as (value, gradient) for :meth:`Problem.add_traction`."""
    return (m * h / 2 / inertia, 0.0, 0.0), [[0.0, -m / inertia, 0.0], [0, 0, 0], [0, 0, 0]]


def solve(pb: Problem, sw: Stopwatch, **kw):
    """Solve, record the timings, return ``(result, newton, krylov)``."""
    kw.setdefault("solver", "direct" if pb.n_dofs < 80000 else "amg")
    with sw("solve_total"):
        res = pb.solve(**kw)
    nn, kk = record_solve(sw, res)
    return res, nn, kk


def problem(emb, material, order, integration, min_fraction: float | None = None):
    """:class:`Problem` with the library's default ``min_fraction`` unless given."""
    kw = {} if min_fraction is None else {"min_fraction": min_fraction}
    return Problem(emb, material, order=order, integration=integration, **kw)


def energy_norm_error(emb, material, order, u, exact) -> float:
    """Relative energy-norm error over the material only (fragment rule, no floor)."""
    meas = Problem(emb, material, order=order, integration="fragment", min_fraction=0.0)
    e = meas.elastic.energy(u - exact)
    return float(np.sqrt(max(e, 0.0) / meas.elastic.energy(exact)))


def level(i, cells, h, pb, value, error, sw, nn, kk, **extra) -> LevelResult:
    return LevelResult(level=i, cells=tuple(cells), h=float(h), dofs=int(pb.n_dofs),
                       value=float(value), error=float(error), times=sw.finish(), newton=nn,
                       krylov=kk, extra=extra)


def result(name, order, integration, levels, pb=None, u=None, notes=None) -> CaseResult:
    art = None
    if pb is not None and u is not None:
        art = (pb.emb, pb.disc.node_displacements(u).copy())
    return CaseResult(name=name, order=order, integration=integration, levels=levels,
                      artifact=art, notes=list(notes or []))


def tip_deflection(pb: Problem, u, side: str = "x+") -> float:
    """Work-conjugate mean ``-u_y`` over an end face."""
    return -pb.surface_average(u, side, component=1)


def clamped_beam_study(name, reference, level_sizes, order, integration, *, cells, load,
                       measure, cut=None, size=(L, H, B), material=None,
                       min_fraction: float | None = None):
    """The refinement loop the clamped-beam cases share.

    For every level ``ny`` (cells through the depth): mesh ``cells(ny)`` and cut it with ``cut``
    (cached per level), clamp ``x-``, apply ``load(problem)``, solve, and record
    ``measure(problem, u)`` (a value, or ``(value, extra columns)``) against ``reference``.
    """
    return clamped_study(
        name, reference, level_sizes, order, integration, cells=cells, load=load,
        measure=measure, cut=cut, size=size, build=build,
        make_problem=lambda emb: problem(emb, material or linear_material(), order, integration,
                                         min_fraction=min_fraction))


def clamped_study(name, reference, level_sizes, order, integration, *, cells, load, measure,
                  cut, size, build, make_problem):
    """The refinement loop of the clamped cases in 3D and 2D: for every level ``ny``
    ``build(size, cells(ny), cut, sw=...)``, ``make_problem(emb)``, clamp ``x-``, apply
    ``load(problem)``, solve, and record ``measure(problem, u)`` (a value, or ``(value, extra
    columns)``) against ``reference``."""
    out, pb, res = [], None, None
    for i, ny in enumerate(level_sizes):
        sw = Stopwatch()
        cel = cells(ny)
        emb = build(size, cel, cut, sw=sw)
        with sw("setup_problem"):
            pb = make_problem(emb)
            pb.add_dirichlet("x-")
            load(pb)
        res, nn, kk = solve(pb, sw)
        value, more = measure(pb, res.u), {}
        if isinstance(value, tuple):
            value, more = value
        if cut is not None:
            more["pieces"] = emb.n_pieces
        out.append(level(i, cel, size[1] / ny, pb, value, rel_error(value, reference), sw, nn,
                         kk, **more))
    return result(name, order, integration, out, pb, res.u)
