"""Geometric regions (data, never code): boxes, planes, sides of the bounding box.

This module is the one region grammar of cutfem. A region selects points; :func:`as_region`
accepts a region object or its dictionary form, which is the scene file's ``region`` table:
exactly one of :data:`REGION_KINDS` as key,

* ``{"side": "x-"}`` (one of :data:`SIDES`),
* ``{"box": {"min": [...], "max": [...]}}``,
* ``{"plane": {"point": [...], "normal": [...]}}``,

optionally with ``"tol"`` (distance tolerance relative to the largest extent of the mesh; the
scene file's ``tolerance`` is converted to it), plus the Python-only forms ``{"all": True}``,
``{"any": [region, ...]}``, a side name as a string and a list of regions (their union).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import RegionError

#: The sides of the bounding box a ``{"side": ...}`` region names.
SIDES = ("x-", "x+", "y-", "y+", "z-", "z+")
#: The region kinds of the dictionary form shared with the scene file.
REGION_KINDS = ("side", "box", "plane")
#: Region kinds available from Python only.
PYTHON_REGION_KINDS = ("all", "any")


class Region:
    """Base class: ``contains(points (n, d), bounds) -> bool (n,)`` (d = 3, or 2 on a 2D
    mesh)."""

    def contains(self, points: np.ndarray, bounds: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        raise NotImplementedError  # pragma: no cover


@dataclass(frozen=True)
class Box(Region):
    """Axis-aligned box ``[min - tol, max + tol]`` (closed)."""

    min: Sequence[float]
    max: Sequence[float]
    tol: float = 1e-9

    def contains(self, points, bounds):
        lo, hi = np.asarray(self.min, float), np.asarray(self.max, float)
        scale = max(float(np.max(bounds[1] - bounds[0])), 1e-300)
        t = self.tol * scale
        return np.all((points >= lo - t) & (points <= hi + t), axis=1)


@dataclass(frozen=True)
class Plane(Region):
    """Points within ``tol`` (relative to the model size) of a plane."""

    point: Sequence[float]
    normal: Sequence[float]
    tol: float = 1e-9

    def contains(self, points, bounds):
        n = np.asarray(self.normal, float)
        nn = np.linalg.norm(n)
        if not nn > 0:
            raise RegionError("plane region: normal must be non-zero")
        scale = max(float(np.max(bounds[1] - bounds[0])), 1e-300)
        dist = (points - np.asarray(self.point, float)) @ (n / nn)
        return np.abs(dist) <= self.tol * scale


@dataclass(frozen=True)
class Side(Region):
    """A side of the bounding box of the rest mesh: ``"x-"``, ``"x+"``, ``"y-"``, ... ."""

    side: str
    tol: float = 1e-9

    def contains(self, points, bounds):
        if self.side not in SIDES:
            raise RegionError(f"side must be one of {', '.join(SIDES)}; got {self.side!r}")
        axis = "xyz".index(self.side[0])
        if axis >= points.shape[1]:
            raise RegionError(f"side {self.side!r} of a {points.shape[1]}D mesh")
        value = bounds[1][axis] if self.side[1] == "+" else bounds[0][axis]
        scale = max(float(np.max(bounds[1] - bounds[0])), 1e-300)
        return np.abs(points[:, axis] - value) <= self.tol * scale


@dataclass(frozen=True)
class Everywhere(Region):
    """All points."""

    def contains(self, points, bounds):
        return np.ones(len(points), dtype=bool)


@dataclass(frozen=True)
class Union(Region):
    """Points in any of the regions."""

    regions: tuple

    def contains(self, points, bounds):
        out = np.zeros(len(points), dtype=bool)
        for r in self.regions:
            out |= as_region(r).contains(points, bounds)
        return out


def as_region(spec) -> Region:
    """A :class:`Region` from a region or its dictionary / string form (``"x-"`` is a side).

    Raises
    ------
    RegionError
        For a malformed region (unknown kind, several kinds, bad keys).
    """
    if isinstance(spec, Region):
        return spec
    if isinstance(spec, str):
        return Side(spec)
    if isinstance(spec, Mapping):
        return _from_mapping(spec)
    if isinstance(spec, (list, tuple)):
        return Union(tuple(as_region(v) for v in spec))
    raise RegionError(f"cannot make a region of {spec!r}")


def _from_mapping(spec: Mapping) -> Region:
    kinds = REGION_KINDS + PYTHON_REGION_KINDS
    named = [k for k in spec if k != "tol"]
    if len(named) != 1:
        raise RegionError(f"a region has exactly one of the keys {', '.join(kinds)} (and "
                          f"optionally tol), got {sorted(spec)}")
    kind = named[0]
    val = spec[kind]
    tol = {"tol": float(spec["tol"])} if "tol" in spec else {}
    try:
        if kind == "box":
            return Box(**{**val, **tol})
        if kind == "plane":
            return Plane(**{**val, **tol})
        if kind == "side":
            return Side(val, **tol) if isinstance(val, str) else Side(**{**val, **tol})
        if kind == "all":
            return Everywhere()
        if kind == "any":
            return Union(tuple(as_region(v) for v in val))
    except TypeError as exc:
        raise RegionError(f"region {kind}: {exc}") from None
    raise RegionError(f"unknown region kind {kind!r} ({', '.join(kinds)})")


def mesh_bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box ``(lo, hi)`` of points (n, d)."""
    return points.min(axis=0), points.max(axis=0)


def select_points(region, points: np.ndarray, bounds=None, what: str = "points") -> np.ndarray:
    """Indices of ``points`` in ``region``; raises RegionError if there are none."""
    reg = as_region(region)
    points = np.asarray(points, dtype=float)
    bounds = mesh_bounds(points) if bounds is None else bounds
    idx = np.flatnonzero(reg.contains(points, bounds))
    if len(idx) == 0:
        raise RegionError(f"region {reg} selects no {what}")
    return idx


def _select(centres, normals, region, normal, normal_tol, bounds, pts, what) -> np.ndarray:
    """Items whose centre lies in ``region`` and, if ``normal`` is given, whose outward unit
    normal is within ``normal_tol`` of it; RegionError if none."""
    b = mesh_bounds(pts) if bounds is None else bounds
    mask = as_region(region).contains(centres, b)
    if normal is not None:
        d = np.asarray(normal, float)
        mask &= normals() @ (d / np.linalg.norm(d)) >= 1 - normal_tol
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        raise RegionError(f"region {region} selects no {what}")
    return idx


def select_segments(boundary, region, normal: Sequence[float] | None = None,
                    normal_tol: float = 1e-6, bounds=None) -> np.ndarray:
    """Segments of a 2D material boundary whose midpoint lies in ``region`` (and whose outward
    unit normal ``n`` satisfies ``n . normal / |normal| >= 1 - normal_tol``, if ``normal`` is
    given). Raises RegionError if none is selected."""
    pts = np.asarray(boundary.points, float)
    mid = pts[np.asarray(boundary.segments)].mean(axis=1)
    return _select(mid, boundary.normals, region, normal, normal_tol, bounds, pts,
                   "boundary segments")


def select_triangles(surface, region, normal: Sequence[float] | None = None,
                     normal_tol: float = 1e-6, bounds=None) -> np.ndarray:
    """Triangles of a material surface whose centroid lies in ``region``.

    If ``normal`` is given, keep only triangles whose outward unit normal ``n`` satisfies
    ``n . normal / |normal| >= 1 - normal_tol``. Raises RegionError if none is selected.
    """
    pts = np.asarray(surface.points, float)
    tri = np.asarray(surface.triangles)

    def normals():
        nrm = np.cross(pts[tri[:, 1]] - pts[tri[:, 0]], pts[tri[:, 2]] - pts[tri[:, 0]])
        return nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)

    return _select(pts[tri].mean(axis=1), normals, region, normal, normal_tol, bounds, pts,
                   "surface triangles")
