"""Shared helpers for the cutting tests."""

from __future__ import annotations

import numpy as np

from cutfem import merge_surfaces as merge  # noqa: F401  (re-exported for the tests)
from cutfem.examples import plane_square


def square(axis: int, x: float, lo: float = -1.0, hi: float = 3.0):
    """Two triangles spanning the plane ``coord[axis] = x`` over [lo, hi]^2 (exact corners for
    dyadic inputs)."""
    centre = np.full(3, 0.5 * (lo + hi))
    centre[axis] = x
    return plane_square(centre, np.eye(3)[axis], 0.5 * (hi - lo))


def octahedron(c, r):
    """Closed, outward oriented octahedron of centre c and radius r."""
    c = np.asarray(c, float)
    p = np.array([[r, 0, 0], [-r, 0, 0], [0, r, 0], [0, -r, 0], [0, 0, r], [0, 0, -r]]) + c
    t = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
                  [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    return p, t


def mesh_from_args(args):
    """Box mesh of the unit cube from a (pattern, cells per edge, perturb, seed) tuple."""
    import cutfem

    pattern, n, perturb, seed = args
    return cutfem.box_mesh((1, 1, 1), (n, n, n), pattern, perturb=perturb, seed=seed)


def soup_of(tris):
    """(points, triangles) of a list of triangles given by their three vertices."""
    pts = np.array([p for t in tris for p in t], float)
    return pts, np.arange(len(pts)).reshape(-1, 3)


def triangle_areas(tri) -> np.ndarray:
    """Areas of the triangles of a ``skfem.MeshTri``."""
    X = tri.p[:, tri.t]
    u, v = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    return 0.5 * np.abs(u[0] * v[1] - u[1] * v[0])


def dcb_problem(emb):
    """The double cantilever beam of the validation report on a cut mesh (P2, fragment
    integration, aluminium E = 70000 MPa, nu = 0, clamped at x-, opening load)."""
    from cutfem.fem import LinearElastic
    from cutfem.validation.cases import _common, dcb

    pb = _common.problem(emb, LinearElastic.from_E_nu(70000.0, 0.0), 2, "fragment")
    pb.add_dirichlet("x-")
    dcb.load(pb)
    return pb


def dcb_energy_error(pb, u, energy_norm: float) -> float:
    """The exact energy-norm error of a DCB solution ``u`` from the work of the load on the
    exact solution: ``|u* - u|^2 = W* - 2 f.u + |u|^2`` (Galerkin)."""
    from cutfem.validation.cases import dcb

    return float(np.sqrt(dcb.WORK_REFERENCE - 2 * pb.load_vector() @ u + energy_norm**2))
