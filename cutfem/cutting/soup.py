"""Input triangle soups: normalisation, validation and reading of cutting and carving surfaces."""

from __future__ import annotations

import os
from collections import Counter

import numpy as np

from ..errors import SurfaceError
from ..geometry.exact import homogeneous_from_floats, plane_key, plane_through
from ..geometry.planar import orient2d, projection, to2d
from ..mesh_input import read_meshio

#: Row letters of the points and cells of a soup in its messages, by the points' dimension.
_ROWS = {2: ("n", "m"), 3: ("k", "t")}


def checked_soup(points, cells, where: str, d: int, noun: str, empty: str):
    """``(points float (n, d), cells int64 (m, d))`` of a cutting soup of segments (``d = 2``)
    or triangles (``d = 3``), named ``noun``; raises :class:`SurfaceError` (``empty`` when
    there are no cells) on wrong shapes or dtypes, non-finite coordinates and indices out of
    range."""
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise SurfaceError(f"{where}: points are not numeric") from None
    rows, cols = _ROWS[d]
    if p.ndim != 2 or p.shape[1] != d:
        raise SurfaceError(f"{where}: points must have shape ({rows}, {d}), got {p.shape}")
    t = np.asarray(cells)
    if t.size == 0:
        raise SurfaceError(f"{where}: {empty}")
    if t.ndim != 2 or t.shape[1] != d:
        raise SurfaceError(f"{where}: {noun}s must have shape ({cols}, {d}), got {t.shape}")
    if not np.issubdtype(t.dtype, np.integer):
        if not (np.issubdtype(t.dtype, np.floating) and np.all(np.mod(t, 1) == 0)):
            raise SurfaceError(f"{where}: {noun} indices must be integers, got {t.dtype}")
    t = t.astype(np.int64)
    bad = np.flatnonzero(~np.all(np.isfinite(p), axis=1))
    if len(bad):
        raise SurfaceError(f"{where}: point {bad[0]} has a non-finite coordinate "
                           f"{p[bad[0]].tolist()}")
    out = np.flatnonzero(np.any((t < 0) | (t >= len(p)), axis=1))
    if len(out):
        raise SurfaceError(f"{where}: {noun} {out[0]} has an index out of range "
                           f"{t[out[0]].tolist()} (there are {len(p)} points)")
    return p, t


def as_triangle_soup(surface, where: str = "surface") -> tuple[np.ndarray, np.ndarray]:
    """Points (k, 3) float and triangles (t, 3) int of a surface, validated.

    Accepts a ``(points, triangles)`` pair, a ``meshio.Mesh`` (its triangle cells) or a
    ``pyvista.PolyData`` (triangulated). Raises :class:`SurfaceError` naming the first bad
    entity for wrong shapes or dtypes, non-finite coordinates, indices out of range, triangles
    with a repeated vertex, zero-area triangles and triangles listed twice.
    """
    points, tris = _unpack(surface, where)
    p, t = checked_soup(points, tris, where, 3, "triangle", "the surface has no triangles")
    srt = np.sort(t, axis=1)
    rep = np.flatnonzero((srt[:, 0] == srt[:, 1]) | (srt[:, 1] == srt[:, 2]))
    if len(rep):
        raise SurfaceError(f"{where}: triangle {rep[0]} repeats a vertex {t[rep[0]].tolist()}")
    _, first, counts = np.unique(srt, axis=0, return_index=True, return_counts=True)
    if np.any(counts > 1):
        dup = np.flatnonzero(np.all(srt == srt[first[np.argmax(counts > 1)]], axis=1))
        raise SurfaceError(f"{where}: triangles {dup[0]} and {dup[1]} have the same vertices")
    hp = [homogeneous_from_floats(x) for x in p]
    for i, (a, b, c) in enumerate(t):
        if plane_through(hp[a], hp[b], hp[c]) is None:
            raise SurfaceError(f"{where}: triangle {i} has zero area (vertices {a}, {b}, {c} are "
                               "collinear)")
    return p, t


def read_surface(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle surface (any format meshio reads) as ``(points, triangles)``."""
    return as_triangle_soup(read_meshio(path, "surface"), where=str(path))


def _unpack(surface, where):
    if isinstance(surface, (tuple, list)) and len(surface) == 2:
        return surface
    if hasattr(surface, "cells_dict") and hasattr(surface, "points"):
        tri = surface.cells_dict.get("triangle")
        if tri is None:
            raise SurfaceError(f"{where}: the meshio mesh has no triangle cells")
        return surface.points, tri
    if hasattr(surface, "faces") and hasattr(surface, "points") and hasattr(surface, "n_cells"):
        poly = surface.triangulate() if hasattr(surface, "triangulate") else surface
        faces = np.asarray(poly.faces).reshape(-1, 4)
        return np.asarray(poly.points), faces[:, 1:]
    raise SurfaceError(f"{where}: cannot use {type(surface).__name__} as a triangle surface; give "
                       "(points, triangles), a meshio.Mesh or a pyvista.PolyData")


def merge_surfaces(*surfaces) -> tuple[np.ndarray, np.ndarray]:
    """One triangle soup ``(points, triangles)`` from several, indices shifted."""
    pts, tris, n = [], [], 0
    for p, t in surfaces:
        pts.append(np.asarray(p, float).reshape(-1, 3))
        tris.append(np.asarray(t, dtype=np.int64).reshape(-1, 3) + n)
        n += len(pts[-1])
    return np.vstack(pts), np.vstack(tris)


def merged_vertices(points: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Triangles re-indexed so that exactly equal points share one index."""
    _, inv = np.unique(points, axis=0, return_inverse=True)
    return inv.reshape(-1)[tris]


def check_closed(points: np.ndarray, tris: np.ndarray, where: str = "surface") -> None:
    """Raise unless every directed edge is matched by exactly one opposite edge."""
    t = merged_vertices(points, tris)
    directed = Counter()
    for a, b, c in t:
        for u, v in ((a, b), (b, c), (c, a)):
            directed[u, v] += 1
    for (u, v), n in directed.items():
        if directed.get((v, u), 0) != n:
            raise SurfaceError(f"{where}: the surface is not closed and consistently oriented "
                               f"(edge between points {u} and {v} is used {n} time(s) in one "
                               f"direction and {directed.get((v, u), 0)} in the other)")


def edge_partners(hp: list, tris: np.ndarray, keys: list | None = None) -> list[tuple]:
    """For each triangle edge, how to bound the triangle's coverage across it.

    Returns per triangle a triple with, per edge ``k`` (from vertex ``k`` to ``k + 1``):

    * ``"skip"`` when a coplanar triangle of the batch lies on the other side of the edge (the
      two cover both sides, so the edge bounds nothing and need not split the material);
    * the index of a vertex ``w`` of a non-coplanar neighbour sharing the edge: the plane through
      the edge and ``w`` is the neighbour's own plane, which splits the material anyway, so
      bounding the coverage by it creates no extra pieces;
    * None for a free edge (a transversal plane through the edge is used).

    ``keys``: the triangles' plane keys (:func:`triangle_keys`), when already made.
    """
    keys = triangle_keys(hp, tris) if keys is None else keys
    point = {}                           # an id per distinct exact point: edges as id pairs
    vid = [point.setdefault(h, len(point)) for h in hp]
    around = {}
    for i, (a, b, c) in enumerate(np.asarray(tris).tolist()):
        for k, (u, v, w) in enumerate(((a, b, c), (b, c, a), (c, a, b))):
            e = (vid[u], vid[v]) if vid[u] < vid[v] else (vid[v], vid[u])
            around.setdefault(e, []).append((i, k, u, v, w))
    out = [[None, None, None] for _ in range(len(tris))]
    for entries in around.values():
        if len(entries) < 2:
            continue
        for i, k, u, v, w in entries:
            partner, own = None, None
            for j, _, _, _, w2 in entries:
                if j == i:
                    continue
                if keys[j] == keys[i]:
                    if own is None:          # only a coplanar neighbour needs the sides
                        proj = projection(keys[i])
                        lo, hi = (u, v) if hp[u] <= hp[v] else (v, u)
                        lo2, hi2 = to2d(hp[lo], proj), to2d(hp[hi], proj)
                        own = orient2d(lo2, hi2, to2d(hp[w], proj))
                    if orient2d(lo2, hi2, to2d(hp[w2], proj)) == -own:
                        partner = "skip"
                        break
                elif partner is None:
                    partner = int(w2)
            out[i][k] = partner
    return [tuple(x) for x in out]


def triangle_keys(hp: list, tris) -> list[tuple]:
    """The plane key of every triangle of a soup (its points ``hp`` exact)."""
    return [plane_key(plane_through(hp[a], hp[b], hp[c])) for a, b, c in tris]
