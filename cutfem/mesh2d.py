"""Triangle meshes (``skfem.MeshTri``): validation, reading with meshio, and box generators.

The 2D counterparts of the tetrahedral mesh checks and generators. A 2D mesh has points of shape
(n, 2) and counter-clockwise (positively oriented) triangles; a mesh file whose points have a
third coordinate is accepted when that coordinate is zero everywhere (a planar mesh written by a
3D tool).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import skfem

from .errors import MeshError
from .geometry.polygon import orient2d

#: Patterns of :func:`box_mesh_2d`.
PATTERNS_2D = ("2tri", "2tri-alt", "4tri")


def check_tri_mesh(points, tris, where: str = "mesh", orient: bool = False):
    """Validate a triangle mesh and return ``(points (n, 2) float, triangles (m, 3) int)``.

    Checks, in order, each raising :class:`~cutfem.errors.MeshError` that names the first
    offending node or element: array shapes and types, finite coordinates, indices in range,
    repeated vertices, unreferenced nodes, and the exact sign of every triangle's area (flat
    triangles are errors; clockwise ones are errors unless ``orient`` is true, in which case two
    vertices are swapped).
    """
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MeshError(f"{where}: points are not numeric ({exc})") from None
    if p.ndim != 2 or p.shape[1] != 2:
        raise MeshError(f"{where}: points must have shape (n, 2), got {p.shape}")
    t = np.asarray(tris)
    if t.ndim != 2 or t.shape[1] != 3:
        raise MeshError(f"{where}: triangles must have shape (m, 3), got {t.shape}")
    if t.size and not np.issubdtype(t.dtype, np.integer):
        if not np.all(np.equal(np.mod(t, 1), 0)):
            raise MeshError(f"{where}: triangle indices must be integers, got dtype {t.dtype}")
    t = t.astype(np.int64)
    if len(t) == 0:
        raise MeshError(f"{where}: the mesh has no triangles")
    bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
    if len(bad):
        raise MeshError(f"{where}: node {bad[0]} has a non-finite coordinate {p[bad[0]].tolist()}")
    out = np.flatnonzero(np.any((t < 0) | (t >= len(p)), axis=1))
    if len(out):
        raise MeshError(f"{where}: triangle {out[0]} has node index out of range "
                        f"{t[out[0]].tolist()} (there are {len(p)} nodes)")
    srt = np.sort(t, axis=1)
    rep = np.flatnonzero(np.any(srt[:, 1:] == srt[:, :-1], axis=1))
    if len(rep):
        raise MeshError(f"{where}: triangle {rep[0]} repeats a node {t[rep[0]].tolist()}")
    used = np.zeros(len(p), dtype=bool)
    used[t.ravel()] = True
    if not used.all():
        raise MeshError(f"{where}: node {np.flatnonzero(~used)[0]} is not used by any triangle")
    sign = orient2d(p[t[:, 0]], p[t[:, 1]], p[t[:, 2]])
    flat = np.flatnonzero(sign == 0)
    if len(flat):
        raise MeshError(f"{where}: triangle {flat[0]} is flat (zero area), nodes "
                        f"{t[flat[0]].tolist()}")
    inv = np.flatnonzero(sign < 0)
    if len(inv):
        if not orient:
            raise MeshError(f"{where}: triangle {inv[0]} is clockwise (negative area), nodes "
                            f"{t[inv[0]].tolist()}; reorder its nodes or pass orient=True")
        t = t.copy()
        t[inv, 1], t[inv, 2] = t[inv, 2].copy(), t[inv, 1].copy()
    return p, t


def make_tri_mesh(points, tris, orient: bool = False, where: str = "mesh") -> skfem.MeshTri:
    """A validated ``skfem.MeshTri`` from node coordinates (n, 2) and triangles (m, 3)."""
    p, t = check_tri_mesh(points, tris, where=where, orient=orient)
    return skfem.MeshTri(np.array(p.T, order="C"), np.array(t.T, order="C"),
                         sort_t=False, validate=False)


def as_tri_mesh(mesh, orient: bool = False) -> skfem.MeshTri:
    """Accept a ``skfem.MeshTri``, a ``meshio.Mesh`` or a ``(points, triangles)`` pair."""
    if isinstance(mesh, skfem.MeshTri):
        return make_tri_mesh(mesh.p.T, mesh.t.T, orient=orient)
    if hasattr(mesh, "points") and hasattr(mesh, "cells"):
        return tri_mesh_from_meshio(mesh, "meshio.Mesh", orient)
    if isinstance(mesh, (tuple, list)) and len(mesh) == 2:
        return make_tri_mesh(mesh[0], mesh[1], orient=orient)
    raise MeshError(f"cannot use {type(mesh).__name__} as a triangle mesh; give a "
                    "skfem.MeshTri, a meshio.Mesh or a (points, triangles) pair")


def planar_points(p: np.ndarray, where: str) -> np.ndarray:
    """The (n, 2) coordinates of a point array with two, or three with z = 0, columns."""
    p = np.asarray(p, dtype=float)
    if p.ndim == 2 and p.shape[1] == 3:
        off = np.flatnonzero(p[:, 2] != 0)
        if len(off):
            raise MeshError(f"{where}: a 2D mesh needs points in the plane z = 0; node {off[0]} "
                            f"has z = {p[off[0], 2]}")
        return p[:, :2]
    return p


def is_triangle_mesh(m) -> bool:
    """Does a meshio mesh hold triangles and no volume cells?"""
    types = {block.type for block in m.cells}
    return "triangle" in types and not types & {"tetra", "hexahedron", "wedge", "pyramid",
                                                 "tetra10"}


def tri_mesh_from_meshio(m, where: str, orient: bool = False) -> skfem.MeshTri:
    """The triangles of a meshio mesh (line and vertex cells are ignored)."""
    tris = [np.asarray(b.data) for b in m.cells if b.type == "triangle"]
    other = [b.type for b in m.cells if b.type not in ("triangle", "line", "vertex")]
    if other:
        raise MeshError(f"{where}: cell block of type {other[0]!r} is not a linear triangle "
                        "(a 2D mesh takes 'triangle' cells, lines and vertices are ignored)")
    if not tris:
        raise MeshError(f"{where}: contains no triangles")
    t = np.vstack(tris).astype(np.int64)
    p = planar_points(m.points, where)
    used = np.unique(t)
    if len(used) < len(p):                   # nodes of ignored lines and vertices are dropped
        remap = -np.ones(len(p), dtype=np.int64)
        remap[used] = np.arange(len(used))
        p, t = p[used], remap[t]
    return make_tri_mesh(p, t, orient=orient, where=where)


def read_tri_mesh(path: str | os.PathLike, orient: bool = False) -> skfem.MeshTri:
    """Read a triangle mesh from any file format meshio reads (see :func:`tri_mesh_from_meshio`)."""
    from .mesh import read_meshio

    path = Path(path)
    return tri_mesh_from_meshio(read_meshio(path, "mesh"), str(path), orient)


def _grid2(size, cells, origin):
    xs = np.linspace(origin[0], origin[0] + size[0], cells[0] + 1)
    ys = np.linspace(origin[1], origin[1] + size[1], cells[1] + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel()])


def _square_triangles(cells, pattern, n_grid):
    nx, ny = cells
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    i, j = i.ravel(), j.ravel()
    a = i * (ny + 1) + j                   # corner (i, j)
    b = a + (ny + 1)                       # (i + 1, j)
    c = b + 1                              # (i + 1, j + 1)
    d = a + 1                              # (i, j + 1)
    if pattern == "4tri":
        m = n_grid + np.arange(nx * ny)    # centre of each square
        return np.vstack([np.column_stack(x) for x in ((a, b, m), (b, c, m), (c, d, m),
                                                       (d, a, m))])
    up = np.column_stack([a, b, c, a, c, d]).reshape(-1, 3)             # diagonal a-c
    if pattern == "2tri":
        return up
    down = np.column_stack([a, b, d, b, c, d]).reshape(-1, 3)           # diagonal b-d
    flip = np.repeat((i + j) % 2 == 1, 2)
    return np.where(flip[:, None], down, up)


def box_mesh_2d(size: Sequence[float] = (1.0, 1.0), cells: Sequence[int] = (1, 1),
                pattern: str = "2tri", origin: Sequence[float] = (0.0, 0.0),
                perturb: float = 0.0, seed: int | None = None) -> skfem.MeshTri:
    """Triangle mesh of the rectangle ``origin + [0, size]``.

    Parameters
    ----------
    size, cells, origin
        Rectangle extent, number of squares along each axis, lower corner.
    pattern
        ``"2tri"`` (every square split along the same diagonal), ``"2tri-alt"`` (diagonals
        alternating, the "union jack" pattern) or ``"4tri"`` (four triangles around a node at
        each square's centre).
    perturb
        Move interior nodes randomly by up to this fraction of the smallest square edge (the
        triangles stay positively oriented for ``perturb < 0.2``); boundary nodes stay put.
    seed
        Seed of the perturbation.
    """
    if pattern not in PATTERNS_2D:
        raise MeshError(f"unknown 2D box_mesh pattern {pattern!r}; choose one of {PATTERNS_2D}")
    cells = tuple(int(n) for n in cells)
    if len(cells) != 2 or min(cells) < 1:
        raise MeshError(f"box_mesh cells must be two positive integers in 2D, got {cells}")
    size = tuple(float(s) for s in size)
    if len(size) != 2 or not all(np.isfinite(size)) or min(size) <= 0:
        raise MeshError(f"box_mesh size must be two positive finite numbers, got {size}")
    origin = tuple(float(o) for o in origin)
    pts = _grid2(size, cells, origin)
    tris = _square_triangles(cells, pattern, len(pts))
    if pattern == "4tri":
        h = np.asarray(size) / np.asarray(cells)
        i, j = np.meshgrid(np.arange(cells[0]), np.arange(cells[1]), indexing="ij")
        centres = np.asarray(origin) + h * (np.column_stack([i.ravel(), j.ravel()]) + 0.5)
        pts = np.vstack([pts, centres])
    if perturb:
        rng = np.random.default_rng(seed)
        h = min(s / n for s, n in zip(size, cells, strict=True))
        lo, hi = np.asarray(origin), np.asarray(origin) + size
        on_boundary = np.isclose(pts, lo) | np.isclose(pts, hi)
        shift = rng.uniform(-perturb * h, perturb * h, size=pts.shape)
        shift[on_boundary] = 0.0
        pts = pts + shift
    return make_tri_mesh(pts, tris, orient=True)
