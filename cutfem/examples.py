"""Small built-in example geometries (the paper's demonstrations at small size)."""

from __future__ import annotations

import numpy as np
import skfem

from .box_meshes import box_mesh
from .cutting.segments import polyline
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


def fig1_spiral(turns: int = 17, points_per_turn: int = 60):
    """Paper Fig. 1: a 128-triangle square sheet (1 m, 8 x 8 squares) and a spiral polyline.

    The Archimedean spiral runs from radius 0.02 m to 0.47 m around the sheet's centre in
    ``turns`` turns, so it stays inside the sheet: the cut frees a long ribbon that holds the
    centre to the rest of the sheet. Returns ``(mesh, (points (n, 2), segments (n - 1, 2)))``.
    """
    mesh = box_mesh((1.0, 1.0), (8, 8), "2tri")
    t = np.linspace(0.0, 2 * np.pi * turns, points_per_turn * turns + 1)
    r = 0.02 + 0.45 * t / t[-1]
    return mesh, polyline(np.column_stack([0.5 + r * np.cos(t), 0.5 + r * np.sin(t)]))


EXAMPLES = {"fig1": fig1_spiral, "fig4": fig4_sticks}


def example(name: str):
    """(mesh, surface) of a named example ((mesh, polyline) for the 2D ones)."""
    if name not in EXAMPLES:
        raise CutfemError(f"unknown example {name!r}; choose one of {sorted(EXAMPLES)}")
    return EXAMPLES[name]()
