"""Shared pieces of the 2D validation cases: Beam B as a plane-stress plate, cut by polylines.

Beam B (REFERENCES section 0) in its plane: L = 200, h = 20 mm, thickness b = 10 mm,
E = 70 000 MPa, nu = 0. With nu = 0 the 3D solution is the 2D one (sigma_zz = eps_zz = 0), so
the references of the 3D cases hold unchanged, and plane stress equals plane strain.
"""

from __future__ import annotations

import time

import numpy as np

import cutfem
from cutfem.fem import Problem, make_material
from cutfem.fem.planar import planar

from ..runner import Stopwatch
from . import _common as c
from ._common import B, E, H, L

_CACHE: dict = {}

#: What a 2D case takes from its 3D twin, where the twin has it (the runner's protocol): the
#: reference, its section and label, tolerances, required variants, rates and the refinement
#: sequence.
FROM_TWIN: tuple[str, ...] = (
    "SECTION", "QUANTITY", "REFERENCE", "REFERENCE_LABEL", "TOL", "QUICK_TOL", "REQUIRED",
    "ERROR_FLOOR", "EXPECTED_RATE", "RATE_CHECKED", "RATE_NOTE", "levels")


def from_twin(module: str, twin):
    """A module ``__getattr__`` (PEP 562) for the 2D case ``module``: the names of
    :data:`FROM_TWIN` that the 3D case ``twin`` defines are the twin's."""

    def __getattr__(name: str):
        if name in FROM_TWIN and hasattr(twin, name):
            return getattr(twin, name)
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__


def segment(p, q) -> tuple[np.ndarray, np.ndarray]:
    """One cutting segment from ``p`` to ``q``."""
    return np.array([p, q], dtype=float), np.array([[0, 1]])


def build2d(size, cells, cut=None, sw: Stopwatch | None = None, pattern: str = "2tri-alt",
            carve=None):
    """Rectangle mesh, optionally cut (and carved); times the ``mesh`` and ``cut`` stages.

    Cached per geometry as :func:`_common.build` does, the mesh and cut times charged to every
    variant of a level."""
    sw = sw or Stopwatch()
    geom = [None if g is None else (np.asarray(g[0]).tobytes(), np.asarray(g[1]).tobytes())
            for g in (cut, carve)]
    key = (tuple(size), tuple(cells), pattern, *geom)
    if key not in _CACHE:
        if len(_CACHE) > 64:
            _CACHE.clear()
        t0 = time.perf_counter()
        emb = cutfem.EmbeddedMesh(cutfem.box_mesh(size=size, cells=cells, pattern=pattern))
        t1 = time.perf_counter()
        if carve is not None:
            emb = emb.carve(carve)
        if cut is not None:
            emb = emb.cut(cut)
        _CACHE[key] = (emb, t1 - t0, time.perf_counter() - t1)
    emb, t_mesh, t_cut = _CACHE[key]
    sw.add("mesh", t_mesh)
    if cut is not None or carve is not None:
        sw.add("cut", t_cut)
    return emb


def plate_problem(emb, order, integration, material=None, thickness: float = B,
                  model: str = "plane-stress") -> Problem:
    """A plane-stress (by default) :class:`Problem` of the plate."""
    mat = material or make_material("linear", E=E, nu=0.0)
    return Problem(emb, planar(mat, model), order=order, integration=integration,
                   thickness=thickness)


def end_moment_traction_2d(m: float = c.M_END, h: float = H, inertia: float = c.I):
    """``t_x = M (h/2 - y) / I`` as (value, gradient) on a 2D plate."""
    return (m * h / 2 / inertia, 0.0), [[0.0, -m / inertia], [0.0, 0.0]]


def clamped_plate_study(name, reference, level_sizes, order, integration, *, cells, load,
                        measure, cut=None, size=(L, H), material=None):
    """The 2D twin of :func:`_common.clamped_beam_study`: for every level ``ny`` mesh
    ``cells(ny)``, cut it, clamp ``x-``, apply ``load(problem)``, solve and record
    ``measure(problem, u)`` against ``reference``."""
    return c.clamped_study(
        name, reference, level_sizes, order, integration, cells=cells, load=load,
        measure=measure, cut=cut, size=size, build=build2d,
        make_problem=lambda emb: plate_problem(emb, order, integration, material))


def stress_at(pb: Problem, u: np.ndarray, point) -> np.ndarray:
    """The small-strain stress (2 x 2) of the discrete field at a material point."""
    el, bary = pb.emb.locate([point])
    from cutfem.fem.quadrature import shape_functions

    X = np.asarray(bary)[:, 1:]
    _, dref = shape_functions(pb.order, X)                               # (1, nloc, 2)
    dN = dref[0] @ pb.disc.Jinv[el[0]]                                   # (nloc, 2)
    U = np.asarray(u).reshape(-1, 2)[pb.disc.element_dofs[el[0]]]       # (nloc, 2)
    H_ = U.T @ dN
    return pb.material.stress(pb.material.kinematics(H_[None]))[0]


def stress_average(pb: Problem, u: np.ndarray, centre, radius: float, field=None,
                   degree: int = 6) -> tuple[float, float | None]:
    """Mean of the discrete ``sigma_xx`` over the material within ``radius`` of ``centre``
    (a fragment rule of ``degree``), and the mean of ``field(x) -> sigma_xx`` over the same
    points when given (the same region, so a reference field is compared like for like)."""
    from cutfem.fem.quadrature import element_geometry, fragment_quadrature

    q = fragment_quadrature(pb.emb, degree)
    x0, J, _ = element_geometry(pb.emb.mesh)
    x = x0[q.element] + np.einsum("qij,qj->qi", J[q.element], q.X)
    near = np.linalg.norm(x - np.asarray(centre, float), axis=1) <= radius
    sub = type(q)(q.element[near], q.X[near], q.w[near], q.n_elements)
    dN = pb.disc.physical_gradients(sub)                              # (m, nloc, 2)
    U = np.asarray(u).reshape(-1, 2)[pb.disc.element_dofs[sub.element]]
    H_ = np.matmul(U.transpose(0, 2, 1), dN)
    sxx = pb.material.stress(pb.material.kinematics(H_))[:, 0, 0]
    w = sub.w
    ref = None if field is None else float(np.dot(w, field(x[near])) / w.sum())
    return float(np.dot(w, sxx) / w.sum()), ref
