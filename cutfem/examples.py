"""Small built-in example geometries (the paper's demonstrations at small size)."""

from __future__ import annotations

import numpy as np
import skfem

from .box_meshes import box_mesh
from .cutting.soup import merge_surfaces
from .errors import CutfemError


def plane_square(point, normal, half: float):
    """Two triangles of a square of half-size ``half`` centred at ``point``, normal ``normal``."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    a = np.eye(3)[np.argmin(np.abs(n))]
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    c = np.asarray(point, float)
    pts = np.array([c + half * (su * u + sv * v) for su, sv in ((-1, -1), (1, -1), (1, 1),
                                                                (-1, 1))])
    return pts, np.array([[0, 1, 2], [0, 2, 3]])


def fig4_sticks() -> tuple[skfem.MeshTet, tuple[np.ndarray, np.ndarray]]:
    """Paper Fig. 4: a 320-element cube and 32 planes that slice it into 289 sticks."""
    mesh = box_mesh((1, 1, 1), (4, 4, 4), "5tet")
    xs = (np.arange(16) + 0.5) / 16 + 0.013
    parts = [plane_square([x, 0.5, 0.5], [1, 0, 0], 2.0) for x in xs]
    parts += [plane_square([0.5, y, 0.5], [0, 1, 0], 2.0) for y in xs - 0.027]
    return mesh, merge_surfaces(*parts)


EXAMPLES = {"fig4": fig4_sticks}


def example(name: str):
    """(mesh, surface) of a named example."""
    if name not in EXAMPLES:
        raise CutfemError(f"unknown example {name!r}; choose one of {sorted(EXAMPLES)}")
    return EXAMPLES[name]()
