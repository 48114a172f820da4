"""A blade: a cutting edge that moves, and the surface it sweeps between two instants.

The paper's virtual-surgery case: "progressively add triangles to the cutting surface along the
blade's swept front". A :class:`Blade` is a segment or a polyline (its *edge*) with a motion,
either keyframes of all its points (linearly interpolated between keyframes, held before the
first and after the last) or a constant velocity over a time window. :meth:`Blade.sweep`
triangulates the surface the edge sweeps between two instants: one row of points per instant
(the two ends and every keyframe in between), two triangles per polyline segment between
consecutive rows. The rows of consecutive steps are computed by the same formula, so the strips
of two steps share their common row exactly and the swept surface has no gaps.

A quad whose four corners are not coplanar (a blade that twists during a step) is split along
one diagonal: the swept surface is then the piecewise-planar interpolant of the ruled surface,
exact wherever the blade moves within a plane. Zero-area triangles (a point of the edge that
does not move, a blade that slides along itself) are left out, decided exactly.

:func:`cut_sweep` applies one sweep to an embedded mesh as one incremental cut (only the
tetrahedra the sweep meets are recomputed), in the deformed configuration when node positions
are given.
"""

from __future__ import annotations

import time
import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import CutError
from ..geometry.exact import homogeneous_from_floats, plane_through
from .cells import holds_cut
from .material_points import current_positions, material_points


def _as_points(value, what: str) -> np.ndarray:
    try:
        p = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise CutError(f"blade: {what} must be numbers") from None
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
        raise CutError(f"blade: {what} must be a list of at least 2 points [x, y, z], got shape "
                       f"{p.shape}")
    if not np.all(np.isfinite(p)):
        raise CutError(f"blade: {what} has a non-finite coordinate")
    return p


class Blade:
    """A cutting edge with a motion.

    Give either ``path`` (keyframes) or ``edge`` with ``velocity``.

    Parameters
    ----------
    edge : (k, 3) array_like, optional
        The edge at time ``start``: two points (a straight blade) or a polyline (a curved one).
    velocity : (3,) array_like, optional
        Constant velocity of the whole edge, applied from ``start`` to ``stop``.
    path : sequence of (t, points)
        Keyframes: times strictly increasing, each with the edge's ``k`` points at that time.
    start, stop : float
        Time window of a constant-velocity motion (``stop=None``: no end).
    stitch : float, optional
        Stitch width on a moving body relative to the element size, in (0, 1] (see
        :class:`BladeTrack`; None: :data:`STITCH`).
    name : str
        Used in messages.

    Examples
    --------
    >>> b = Blade(edge=[[0, 0.5, 0.2], [0, 0.5, 0.8]], velocity=[1, 0, 0])
    >>> pts, tris = b.sweep(0.0, 0.25)
    >>> len(tris), pts[:, 0].max()
    (2, 0.25)
    """

    def __init__(self, edge=None, velocity=None, path=None, start: float = 0.0,
                 stop: float | None = None, stitch: float | None = None, name: str = "blade"):
        self.name = name
        self.stitch = _checked_stitch(stitch, name)
        if (path is None) == (edge is None):
            raise CutError(f"{name}: give either path (keyframes) or edge with velocity")
        if path is not None:
            if velocity is not None:
                raise CutError(f"{name}: velocity is given with path; use one of them")
            self._init_path(path)
        else:
            if velocity is None:
                raise CutError(f"{name}: edge needs a velocity (or give a path)")
            self._init_velocity(edge, velocity, start, stop)

    def _init_path(self, path) -> None:
        if len(path) < 1:
            raise CutError(f"{self.name}: path has no keyframes")
        times, frames = [], []
        for i, key in enumerate(path):
            try:
                t, pts = key
                t = float(t)
            except (TypeError, ValueError):
                raise CutError(f"{self.name}: path[{i}] must be [t, points]") from None
            if not np.isfinite(t):
                raise CutError(f"{self.name}: path[{i}] time is not finite")
            frames.append(_as_points(pts, f"path[{i}] points"))
            times.append(t)
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise CutError(f"{self.name}: path times must increase strictly, got {times}")
        if len({f.shape for f in frames}) != 1:
            raise CutError(f"{self.name}: every keyframe needs the same number of points")
        self.times = np.array(times)
        self.frames = np.array(frames)

    def _init_velocity(self, edge, velocity, start, stop) -> None:
        e = _as_points(edge, "edge")
        v = np.asarray(velocity, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise CutError(f"{self.name}: velocity must be 3 finite numbers")
        start = float(start)
        if stop is not None and not float(stop) > start:
            raise CutError(f"{self.name}: stop ({stop}) must be after start ({start})")
        self.velocity, self.edge, self.start = v, e, start
        self.stop = None if stop is None else float(stop)
        self.times = np.array([start] if stop is None else [start, float(stop)])
        self.frames = None

    @property
    def n_points(self) -> int:
        """Number of points of the edge."""
        return (self.edge if self.frames is None else self.frames[0]).shape[0]

    def position(self, t: float) -> np.ndarray:
        """The edge's points (k, 3) at time ``t``."""
        t = float(t)
        if self.frames is None:
            lo = self.start
            hi = t if self.stop is None else min(t, self.stop)
            return self.edge + max(hi - lo, 0.0) * self.velocity
        times, frames = self.times, self.frames
        if t <= times[0]:
            return frames[0].copy()
        if t >= times[-1]:
            return frames[-1].copy()
        k = int(np.searchsorted(times, t, side="right")) - 1
        if t == times[k]:
            return frames[k].copy()
        lam = (t - times[k]) / (times[k + 1] - times[k])
        return frames[k] + lam * (frames[k + 1] - frames[k])

    def breakpoints(self, t0: float, t1: float) -> list[float]:
        """``t0``, the keyframe (or start / stop) times strictly between, and ``t1``."""
        inner = [float(t) for t in self.times if t0 < t < t1]
        return [float(t0), *inner, float(t1)]

    def sweep(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """The surface the edge sweeps from ``t0`` to ``t1``, as ``(points, triangles)``.

        Triangles of zero area are left out, so a blade at rest sweeps nothing (zero triangles).
        """
        if not t1 >= t0:
            raise CutError(f"{self.name}: sweep from {t0} to {t1} goes back in time")
        rows = [self.position(t) for t in self.breakpoints(t0, t1)]
        return strip_triangles(rows)


def _checked_stitch(stitch, name: str) -> float:
    """The stitch of a blade: a number in (0, 1], :data:`STITCH` when None."""
    if stitch is None:
        return STITCH
    w = float(stitch) if isinstance(stitch, int | float | np.floating) else np.nan
    if not (np.isfinite(w) and 0.0 < w <= 1.0):
        raise CutError(f"{name}: stitch must be a number in (0, 1], got {stitch!r}")
    return w


def strip_triangles(rows: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Triangulate the strips between consecutive rows of a polyline.

    Each quad ``(a_i, a_{i+1}, b_{i+1}, b_i)`` between rows ``a`` and ``b`` becomes the triangles
    ``(a_i, a_{i+1}, b_{i+1})`` and ``(a_i, b_{i+1}, b_i)``. Exactly equal points are merged and
    triangles of zero area (exactly collinear corners) are dropped.
    """
    k = len(rows[0])
    pts = np.vstack(rows)
    tris = []
    for r in range(len(rows) - 1):
        a, b = r * k, (r + 1) * k
        for i in range(k - 1):
            tris.append((a + i, a + i + 1, b + i + 1))
            tris.append((a + i, b + i + 1, b + i))
    return nondegenerate_triangles(pts, np.array(tris, dtype=np.int64).reshape(-1, 3))


def nondegenerate_triangles(points: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """``(points, triangles)`` with exactly equal points merged, triangles of zero area
    (exactly collinear corners, or a repeated point) and repeated triangles dropped, and unused
    points removed."""
    if len(tris) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    uniq, inv = np.unique(np.asarray(points, float), axis=0, return_inverse=True)
    t = inv.reshape(-1)[np.asarray(tris, dtype=np.int64)]
    hp = [homogeneous_from_floats(p) for p in uniq]
    keep = [i for i, (a, b, c) in enumerate(t.tolist())
            if a != b and b != c and a != c and plane_through(hp[a], hp[b], hp[c]) is not None]
    t = t[keep]
    if len(t):
        t = t[np.sort(np.unique(np.sort(t, axis=1), axis=0, return_index=True)[1])]
    used = np.unique(t)
    remap = np.full(len(uniq), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return uniq[used], remap[t]


@dataclass
class BladeStep:
    """What one blade step did.

    Attributes
    ----------
    t0, t1 : float
        The instants between which the edge swept.
    triangles : int
        Triangles of the swept surface (zero-area ones left out).
    changed : int
        Original tetrahedra whose subdivision the step changed (the work it did).
    elements, pieces : int
        Elements and pieces of the mesh after the step.
    seconds : float
        Wall-clock time of the cut.
    points, tris : ndarray
        The swept triangles (world coordinates), for output.
    """

    t0: float
    t1: float
    triangles: int
    changed: int
    elements: int
    seconds: float
    points: np.ndarray
    tris: np.ndarray


def changed_tetrahedra(old, new) -> int:
    """Cut tetrahedra of ``new`` whose state differs from ``old`` (looked up in ``new.changed``)."""
    before, after = old.states, new.states      # a changed tetrahedron always has a state
    return sum(1 for t in new.changed.tolist()
               if after[t] is not before.get(t) and holds_cut(after[t]))


def cut_sweep(emb, blade: Blade, t0: float, t1: float, positions: np.ndarray | None = None):
    """Cut the surface ``blade`` sweeps from ``t0`` to ``t1`` into ``emb``.

    Parameters
    ----------
    emb : EmbeddedMesh
    blade : Blade
    t0, t1 : float
    positions : ndarray (n_nodes, 3), optional
        Current (deformed) positions of the simulation nodes: the sweep is placed against them
        (world coordinates). None: the rest configuration.

    Returns
    -------
    (EmbeddedMesh, BladeStep)
        The new mesh (``emb`` itself when the blade swept nothing or met no element) and the
        record of the step. Fields on ``emb`` are carried to the new mesh with
        ``new.transfer``.
    """
    t_start = time.perf_counter()
    pts, tris = blade.sweep(t0, t1)
    new = emb
    if len(tris) and _may_meet(emb, pts, positions):
        new = emb.cut((pts, tris), positions=positions)
    changed = 0 if new is emb else changed_tetrahedra(emb, new)
    if new is not emb and changed == 0:
        new = emb                        # nothing touched: keep the same mesh and its fields
    return new, BladeStep(t0=float(t0), t1=float(t1), triangles=int(len(tris)), changed=changed,
                          elements=int(new.n_elements), seconds=time.perf_counter() - t_start,
                          points=pts, tris=tris)


def _may_meet(emb, pts: np.ndarray, positions) -> bool:
    """False when the sweep's bounding box is disjoint from the mesh's (comparisons of the
    float coordinates themselves, so exact: a surface outside the box meets no element). At
    rest, the box of the original nodes (those of the mesh, or more where some were carved
    away), which needs no pass over the simulation nodes."""
    if positions is None:
        top = emb.topology
        if top not in _REST_BOX:
            _REST_BOX[top] = _box(top.X)
        lo, hi = _REST_BOX[top]
    else:
        lo, hi = _box(np.asarray(positions, float))
    return bool(np.all(pts.max(axis=0) >= lo) and np.all(pts.min(axis=0) <= hi))


def _box(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lowest and highest coordinates of points ``x`` (n, 3), a column at a time (numpy's
    reduction over axis 0 of a narrow array is some twenty times slower)."""
    return (np.array([x[:, i].min() for i in range(x.shape[1])]),
            np.array([x[:, i].max() for i in range(x.shape[1])]))


#: The box of the original nodes of each rest topology (its nodes do not move).
_REST_BOX: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


#: Default width of the stitch that joins the strips of two steps on a moving body, relative to
#: the element size: enough for the mismatch of a deforming body (measured: a block sagging by
#: a quarter of an element per step needs about 1 %), small enough that the flaps it leaves
#: are not seen.
STITCH = 0.03


class BladeTrack:
    """A blade cutting a body that moves: successive sweeps joined in the material.

    Each step's strip is placed against the configuration at the end of the step. When the body
    moved since the previous strip, the previous strip's last row (the incision's front) is no
    longer where the edge left it in space: it moved with the material. The new strip therefore
    starts from that row *convected* with the material (its rest points, found when the previous
    strip was cut, at their current positions), so that the incision is the set of material
    points the edge passed through. Those positions are floats, within rounding of the previous
    strip's front, not on it; a gap of that size would leave the two strips joined by a
    ligament, so the new strip starts with a *stitch*: a narrow band, ``stitch`` times the element
    size wide, that begins behind the front on one side of the previous strip and crosses it
    to the other side, where the strip proper begins. The two strips cross each other instead
    of meeting edge to edge, which holds however the rounding fell.

    When the body has not moved (the same node positions as for the previous strip, or none
    given) the rows are shared exactly and nothing is convected or stitched: a blade run on a
    body at rest gives the same mesh as cutting its whole swept surface at once.

    Parameters
    ----------
    blade : Blade
    stitch : float, optional
        Width of the stitch (and the offset of its ends from the previous strip) relative to the
        element size, in (0, 1]; None: the blade's own (:attr:`Blade.stitch`).
    """

    def __init__(self, blade: Blade, stitch: float | None = None):
        self.blade = blade
        self.stitch = blade.stitch if stitch is None else _checked_stitch(stitch, blade.name)
        self._front: dict | None = None      # the last row cut, and where the nodes were
        self._counts: np.ndarray | None = None  # resampling of the edge, once the body moved
        self._h: float | None = None             # element size of the mesh

    def step(self, emb, t0: float, t1: float, positions: np.ndarray | None = None):
        """Cut the sweep from ``t0`` to ``t1``; returns ``(new_emb, BladeStep)`` as
        :func:`cut_sweep`."""
        front = self._front
        x = None if positions is None else np.asarray(positions, float)
        moved = front is not None and not _same_positions(front, emb, x)
        t_start = time.perf_counter()
        rows = [self.blade.position(t) for t in self.blade.breakpoints(t0, t1)]
        if moved and self._counts is None:
            self._h = _element_size(emb)
            self._counts = _subdivisions(self._extent(), self._h)
        if self._counts is not None:
            rows = [_resample(r, self._counts) for r in rows]
        if moved:
            rows = self._joined_rows(emb, x, front, rows)
        pts, tris = strip_triangles(rows)
        new = emb
        if len(tris) and _may_meet(emb, pts, x):
            new = emb.cut((pts, tris), positions=x)
        changed = 0 if new is emb else changed_tetrahedra(emb, new)
        if new is not emb and changed == 0:
            new = emb
        self._remember(new, emb, x, rows)
        return new, BladeStep(t0=float(t0), t1=float(t1), triangles=int(len(tris)),
                              changed=changed, elements=int(new.n_elements),
                              seconds=time.perf_counter() - t_start, points=pts, tris=tris)

    def _remember(self, new, old, x, rows) -> None:
        """Keep the last row, the one before it and the node positions it was cut against."""
        if x is not None:                    # a copy the caller cannot change afterwards
            x = x[new.node_origin] if new is not old else x.copy()
        self._front = {"world": rows[-1], "previous": rows[-2] if len(rows) > 1 else rows[-1],
                       "mesh": new, "positions": x}

    def _extent(self) -> list:
        """The edge at every keyframe (or its one shape, for a constant velocity)."""
        b = self.blade
        return [b.edge] if b.frames is None else list(b.frames)

    def _joined_rows(self, emb, x, front, rows) -> list:
        """The rows of a strip that starts from the convected front with a stitch.

        Once the body has moved, every row is resampled at about the element size along the
        edge (the same points for the rest of the run), so that the convected front follows the
        material between the edge's own points.
        """
        world = front["world"]
        if len(world) != len(rows[0]):                    # the front was cut unresampled
            world, prev = _resample(world, self._counts), _resample(front["previous"],
                                                                     self._counts)
        else:
            prev = front["previous"]
        rest = material_points(front["mesh"], world, front["positions"])
        inside = ~np.isnan(rest[:, 0])
        if not inside.any():
            return rows
        disp = np.zeros_like(world)
        here = emb.mesh.p.T if x is None else x
        disp[inside] = current_positions(emb, rest[inside], here) - world[inside]
        # outside the material the strip moves with the nearest material point of the row
        idx = np.flatnonzero(inside)
        nearest = idx[np.argmin(np.abs(np.arange(len(world))[:, None] - idx[None, :]), axis=1)]
        xc = world + disp[nearest]
        h = self.stitch * self._h
        s = world - prev
        n = np.cross(np.gradient(world, axis=0), s)
        ns = np.linalg.norm(s, axis=1, keepdims=True)
        nn = np.linalg.norm(n, axis=1, keepdims=True)
        ok = ((ns > 0) & (nn > 0)).ravel()
        s = np.where(ok[:, None], s / np.where(ns > 0, ns, 1.0), 0.0)
        n = np.where(ok[:, None], n / np.where(nn > 0, nn, 1.0), 0.0)
        behind = xc - h * s + h * n            # on one side of the previous strip, behind its front
        below = xc - h * n                     # on the other side, at its front
        return [behind, below, *rows[1:]]


def _element_size(emb) -> float:
    """A typical edge length of the original mesh (the cube root of the mean volume)."""
    return float((6.0 * np.abs(emb.topology.volume).mean()) ** (1.0 / 3.0))


def _subdivisions(rows, spacing: float) -> np.ndarray:
    """Pieces per segment of the edge so that none is longer than ``spacing`` in any row."""
    longest = np.max([np.linalg.norm(np.diff(r, axis=0), axis=1) for r in rows], axis=0)
    return np.maximum(1, np.ceil(longest / max(spacing, 1e-300)).astype(int))


def _resample(row: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The polyline with segment ``j`` divided into ``counts[j]`` equal parts."""
    out = [row[0]]
    for j, n in enumerate(counts.tolist()):
        a, b = row[j], row[j + 1]
        out.extend(a + (k / n) * (b - a) for k in range(1, n))
        out.append(b)
    return np.array(out)


def _same_positions(front: dict, emb, x) -> bool:
    """Whether the nodes are where they were when the previous row was cut."""
    if front["mesh"] is not emb:
        return False
    a, b = front["positions"], x
    if a is None and b is None:
        return True                                   # both at rest
    rest = emb.mesh.p.T
    a, b = (rest if a is None else a), (rest if b is None else b)
    return a.shape == b.shape and bool(np.array_equal(a, b))


__all__ = ["STITCH", "Blade", "BladeStep", "BladeTrack", "changed_tetrahedra", "current_positions",
           "cut_sweep", "material_points", "nondegenerate_triangles", "strip_triangles"]
