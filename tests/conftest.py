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

