"""The broad phase keeps every element a cutting polygon's plane truly crosses (exact check).

:func:`cutfem.cutting.broadphase.candidates` decides in floats with a margin; it may keep too
many elements, never too few. Here each element has one vertex within rounding of a generic
plane (a point of the plane rounded to floats, so on either side by ~1e-17), the others
clearly on one side: the exact sides (:func:`cutfem.geometry.exact.orient3d`) say which
elements the plane crosses or touches, and every one of them must be a candidate, with the
nodes per element vertex and gathered per node.
"""

import numpy as np
import pytest

from cutfem.cutting.broadphase import candidates
from cutfem.geometry.exact import orient3d


def _near_plane_elements(seed: int, n: int = 300):
    rng = np.random.default_rng(seed)
    tri = rng.uniform(-1.0, 1.0, (3, 3)) * np.array([3.0, 2.0, 0.7]) + [0.3, -0.2, 0.5]
    normal = np.cross(tri[1] - tri[0], tri[2] - tri[0])
    normal /= np.linalg.norm(normal)
    # points of the plane, inside the triangle, rounded to floats: within rounding of it
    w = rng.dirichlet([2.0, 2.0, 2.0], n)
    on = w @ tri
    other = on[:, None, :] + 0.05 * normal + rng.uniform(-0.02, 0.02, (n, 3, 3))
    verts = np.concatenate([on[:, None, :], other], axis=1)          # (n, 4, 3)
    X = verts.reshape(-1, 3)
    T = np.arange(4 * n).reshape(n, 4)
    return tri, verts, X, T


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_crossed_element_is_a_candidate(seed):
    tri, verts, X, T = _near_plane_elements(seed)
    flat = verts.reshape(-1, 3)
    sides = orient3d(*(np.broadcast_to(p, flat.shape) for p in tri), flat).reshape(-1, 4)
    meets = np.flatnonzero(np.any(sides <= 0, axis=1) & np.any(sides >= 0, axis=1))
    assert len(meets) > 50                        # about half: the vertex below or on it
    lo, hi = verts.min(axis=1), verts.max(axis=1)
    for nodes in (None, (X, T)):
        got = candidates(lo, hi, verts, tri, nodes=nodes)
        assert set(meets.tolist()) <= set(got.tolist())
