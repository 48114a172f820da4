"""The exact planes of a mesh's cuts, each once, with the rows the compiled kernel reads.

Every plane a cut meets (tetrahedron faces, cutting polygons' planes, their splitting edge planes
and prism planes) gets one id in the table of the mesh's :class:`~cutfem.cutting.rest_topology.
RestTopology`, shared by every cut version of the mesh; ids never change (the table only grows).
Flat states (:mod:`cutfem.cutting.flat`) name planes by these ids. Per plane the table holds the
exact integer key and, for the kernel, the key scaled by a power of two as a float64 row (the
filters of :mod:`cutfem.geometry.filters`), as a double-double row (the certified volumes: each
entry within ``2^-106`` of the scaled integer) and the sign of the normal component its 2D
projection drops (:func:`cutfem.geometry.planar.projection`).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from . import filters
from .exact import canonical
from .planar import projection


def dd_row(row: tuple) -> tuple[list[float], list[float]]:
    """The row divided by ``2^m`` (``m`` the bit length of its largest entry) as double-doubles:
    ``hi`` correctly rounded, ``lo`` the correctly rounded remainder."""
    m = max(abs(int(v)).bit_length() for v in row)
    den = 1 << m
    hi, lo = [], []
    for v in row:
        h = int(v) / den
        num, hden = h.as_integer_ratio()               # h = num / hden exactly, hden = 2^k
        # v / den - num / hden = (v * hden - num * den) / (den * hden), rounded once
        hi.append(h)
        lo.append((int(v) * hden - num * den) / (den * hden))
    return hi, lo


def _rows_of(key: tuple) -> tuple[list[float], bool, list[float]]:
    """``(float row, filterable, low parts)`` of an integer key in one pass: the values of
    :func:`cutfem.geometry.filters.float_row` and :func:`dd_row` (whose high parts are the
    float row: the same quotients by the same power of two)."""
    m = max(abs(v).bit_length() for v in key)
    den = 1 << m
    hi = [v / den for v in key]
    ok = m > 0 and all(v == 0 or abs(f) >= filters.TINY_ENTRY for v, f in zip(key, hi,
                                                                           strict=True))
    lo = []
    for v, h in zip(key, hi, strict=True):
        num, hden = h.as_integer_ratio()
        lo.append((v * hden - num * den) / (den * hden))
    return hi, ok, lo


class PlaneTable:
    """Exact integer planes, each with one id (append only)."""

    def __init__(self):
        self.keys: list[tuple] = []
        self.index: dict[tuple, int] = {}
        self._rows = np.zeros((64, 4))
        self._ok = np.zeros(64, dtype=np.uint8)
        self._ps = np.zeros(64, dtype=np.int64)
        self._dd = np.zeros((64, 8))
        self._points: dict[tuple, tuple] = {}     # sorted triple of ids -> point, made once
        self._pending: list[tuple] = []

    def __len__(self) -> int:
        return len(self.keys)

    def id(self, key: tuple) -> int:
        """The id of a plane key (an orientation-free canonical plane), added when new."""
        i = self.index.get(key)
        if i is None:
            i = self.index[key] = len(self.keys)
            self.keys.append(key)
            # the rows are written into the arrays in one go when they are next asked for
            self._pending.append(key)
        return i

    def _flush(self) -> None:
        """Write the rows of the planes added since the last call."""
        keys, n0 = self._pending, len(self.keys) - len(self._pending)
        if not keys:
            return
        while len(self.keys) > len(self._ok):
            self._grow()
        n = len(self.keys)
        rows = [_rows_of(k) for k in keys]
        self._rows[n0:n] = [r[0] for r in rows]
        self._ok[n0:n] = [r[1] for r in rows]
        self._ps[n0:n] = [projection(k)[2] for k in keys]
        self._dd[n0:n, :4] = [r[0] for r in rows]
        self._dd[n0:n, 4:] = [r[2] for r in rows]
        self._pending = []

    def _grow(self) -> None:
        n = 2 * len(self._ok)
        for name in ("_rows", "_ok", "_ps", "_dd"):
            old = getattr(self, name)
            new = np.zeros((n,) + old.shape[1:], dtype=old.dtype)
            new[:len(old)] = old
            setattr(self, name, new)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(rows, filterable, dropped sign, double-double rows)`` of the planes so far."""
        self._flush()
        n = len(self.keys)
        return self._rows[:n], self._ok[:n], self._ps[:n], self._dd[:n]

    def point(self, d: tuple[int, int, int]) -> tuple[int, int, int, int]:
        """The canonical homogeneous point (W > 0) where three planes (ids) meet."""
        t = tuple(sorted(d))
        h = self._points.get(t)
        if h is None:
            h = filters.meet(self.keys[t[0]], self.keys[t[1]], self.keys[t[2]])
            if h[3] < 0:
                h = tuple(-x for x in h)
            h = self._points[t] = canonical(h)
        return h

    def exact_sign(self, kind: int, args: tuple, points: list) -> int:
        """A sign the kernel's filter left open, exactly (kinds 3-5 of
        :func:`cutfem.geometry.filters.exact_sign`, with plane ids; kind 6: the side of plane
        ``args[0]``, times ``args[1]``, at the centroid of the points where the triples of
        planes ``args[2:]`` meet)."""
        if kind != 6:
            return filters.exact_sign(kind, tuple(args) + (-1,) * (4 - len(args)), self.keys,
                                      points)
        filters.count_exact()
        s, orient = self.keys[args[0]], args[1]
        total = Fraction(0)
        for j in range(2, len(args), 3):
            h = self.point(args[j:j + 3])
            total += Fraction(s[0] * h[0] + s[1] * h[1] + s[2] * h[2] + s[3] * h[3], h[3])
        return orient * ((total > 0) - (total < 0))


__all__ = ["PlaneTable", "dd_row"]
