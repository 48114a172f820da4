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

    def __len__(self) -> int:
        return len(self.keys)

    def id(self, key: tuple) -> int:
        """The id of a plane key (an orientation-free canonical plane), added when new."""
        i = self.index.get(key)
        if i is None:
            i = len(self.keys)
            if i == len(self._ok):
                self._grow()
            vals, ok = filters.float_row(key)
            hi, lo = dd_row(key)
            self._rows[i] = vals
            self._ok[i] = ok
            self._ps[i] = projection(key)[2]
            self._dd[i, :4], self._dd[i, 4:] = hi, lo
            self.keys.append(key)
            self.index[key] = i
        return i

    def _grow(self) -> None:
        n = 2 * len(self._ok)
        for name in ("_rows", "_ok", "_ps", "_dd"):
            old = getattr(self, name)
            new = np.zeros((n,) + old.shape[1:], dtype=old.dtype)
            new[:len(old)] = old
            setattr(self, name, new)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(rows, filterable, dropped sign, double-double rows)`` of the planes so far."""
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
