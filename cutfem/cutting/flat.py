"""Flat states: one tetrahedron's pieces as the compiled kernel holds them.

A :class:`FlatState` is one immutable byte string in the layout of ``src/ckernel/state.c`` (the
tetrahedron's planes as ids of its mesh's :class:`~cutfem.geometry.plane_table.PlaneTable`,
vertices as triples of planes, per vertex slot the bit set of its supporting planes, facets
with their side, coverage and ring, and the cell of every piece), with the table its ids refer
to. Nothing exact is stored: a vertex is where its three planes meet. :meth:`FlatState.pieces`
makes :class:`~cutfem.geometry.polyhedron.ConvexPiece` views (exact vertices from the planes,
supporting planes, facets, rings, rounded vertices and boxes) for what asks for them (the
reference path, the checks, fragments, state files); :func:`layout` does the converse.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from ..geometry import filters
from ..geometry.planar import lower_yx, projection, to2d
from ..geometry.plane_table import PlaneTable
from ..geometry.polyhedron import ConvexPiece, Facet

MAGIC = 0x4B464343
VERSION = 1
HEADER = 16


class Arrays:
    """The sections of a flat state as read-only numpy arrays (see ``src/ckernel/state.c``)."""

    __slots__ = ("SB", "PL", "VT", "PC", "SV", "FA", "RG", "npc", "ns", "nf", "nr")

    def __init__(self, blob: bytes):
        h = np.frombuffer(blob, np.int32, HEADER)
        if int(h[0]) != MAGIC or int(h[1]) != VERSION:
            raise ValueError("not a flat cutfem state")
        npl, nv, npc, ns, nf, nr, nw = (int(x) for x in h[2:9])
        self.npc, self.ns, self.nf, self.nr = npc, ns, nf, nr
        self.SB = np.frombuffer(blob, np.uint64, ns * nw, 4 * HEADER).reshape(ns, nw)
        rest = np.frombuffer(blob, np.int32, offset=4 * HEADER + 8 * ns * nw)
        sizes = (npl, 4 * nv, 3 * npc, ns, 4 * nf, nr)
        if sum(sizes) != len(rest):
            raise ValueError("a flat cutfem state of the wrong size")
        parts, k = [], 0
        for n in sizes:
            parts.append(rest[k:k + n])
            k += n
        self.PL, self.VT, self.PC = parts[0], parts[1].reshape(nv, 4), parts[2].reshape(npc, 3)
        self.SV, self.FA, self.RG = parts[3], parts[4].reshape(nf, 4), parts[5]


class FlatState:
    """One tetrahedron's pieces in flat form (``blob``), naming planes of ``table``."""

    __slots__ = ("blob", "table", "_arrays", "_by_plane")

    def __init__(self, blob: bytes, table: PlaneTable):
        self.blob, self.table, self._arrays, self._by_plane = blob, table, None, None

    def arrays(self) -> Arrays:
        if self._arrays is None:
            self._arrays = Arrays(self.blob)
        return self._arrays

    @property
    def n_pieces(self) -> int:
        return int(np.frombuffer(self.blob, np.int32, 1, 16)[0])

    def piece_cell(self) -> tuple[int, ...]:
        """The cell of every piece."""
        return tuple(self.arrays().PC[:, 2].tolist())

    def _faces(self) -> tuple[dict, list, list, list]:
        """An index of the facets by plane id, ``{plane: [(piece, facet), ...]}``, with the
        rows the face queries read as lists (made once per state, in one pass)."""
        if self._by_plane is None:
            a = self.arrays()
            pl, pc, fa = a.PL.tolist(), a.PC.tolist(), a.FA.tolist()
            starts = [r[1] for r in pc] + [a.nf]
            by_plane: dict = {}
            for p in range(a.npc):
                for f in range(starts[p], starts[p + 1]):
                    by_plane.setdefault(pl[fa[f][0]], []).append((p, f))
            vt = [(pl[x], pl[y], pl[z]) for x, y, z, _ in a.VT.tolist()]
            self._by_plane = (by_plane, pc, fa, vt)
        return self._by_plane

    def facets_on(self, key) -> list[tuple[int, bool]]:
        """``(cell, covered)`` of every piece with a facet on the plane ``key``, in piece
        order, read from the arrays (no piece is made)."""
        gid = self.table.index.get(key)
        if gid is None:
            return []
        by_plane, pc, fa, _ = self._faces()
        return [(pc[p][2], bool(fa[f][2])) for p, f in by_plane.get(gid, ())]

    def face_facets(self, key) -> list[tuple[int, int, bool, frozenset]]:
        """``(piece, cell, covered, exact vertices)`` of every facet on the plane ``key``, in
        piece order; only these facets' vertices are made exact (no piece is made)."""
        gid = self.table.index.get(key)
        if gid is None:
            return []
        by_plane, pc, fa, vt = self._faces()
        a, point, out = self.arrays(), self.table.point, []
        for p, f in by_plane.get(gid, ()):
            r0, r1 = fa[f][3], fa[f + 1][3] if f + 1 < len(fa) else a.nr
            slots = (a.SV[pc[p][0] + a.RG[r0:r1]]).tolist()
            out.append((p, pc[p][2], bool(fa[f][2]), frozenset(point(vt[v]) for v in slots)))
        return out

    def pieces(self) -> tuple[ConvexPiece, ...]:
        """:class:`ConvexPiece` views of the pieces, identical to the reference path's."""
        return _Views(self).pieces()

    def __reduce__(self):
        return FlatState, (self.blob, self.table)


class _Views:
    """The pieces of one flat state as ConvexPiece objects."""

    def __init__(self, flat: FlatState):
        self.a, self.keys, self.table = flat.arrays(), flat.table.keys, flat.table
        self.gid = self.a.PL.tolist()
        self.exact: dict = {}
        self.rounded: dict = {}
        self.plane_sets: dict = {}

    def point(self, v: int) -> tuple:
        h = self.exact.get(v)
        if h is None:
            gid = self.gid
            d = self.a.VT[v, :3].tolist()
            h = self.exact[v] = self.table.point((gid[d[0]], gid[d[1]], gid[d[2]]))
        return h

    def fpoint(self, h: tuple) -> tuple:
        f = self.rounded.get(h)
        if f is None:
            f = self.rounded[h] = (h[0] / h[3], h[1] / h[3], h[2] / h[3])
        return f

    def plane_set(self, raw: bytes) -> frozenset:
        """The plane keys of a bit set (its bytes, little-endian words)."""
        ps = self.plane_sets.get(raw)
        if ps is None:
            bits, out, i = int.from_bytes(raw, "little"), [], 0
            while bits:
                if bits & 1:
                    out.append(self.keys[self.gid[i]])
                bits >>= 1
                i += 1
            ps = self.plane_sets[raw] = frozenset(out)
        return ps

    def pieces(self) -> tuple[ConvexPiece, ...]:
        a = self.a
        starts = a.PC[:, 0].tolist() + [a.ns]
        fstarts = a.PC[:, 1].tolist() + [a.nf]
        ring_at = a.FA[:, 3].tolist() + [a.nr]
        SV, FA, RG, keys, gid = a.SV.tolist(), a.FA.tolist(), a.RG.tolist(), self.keys, self.gid
        raw = a.SB.tobytes()
        width = a.SB.shape[1] * 8
        parts = []
        for p in range(a.npc):
            s0, s1 = starts[p], starts[p + 1]
            verts = tuple(self.point(v) for v in SV[s0:s1])
            fverts = tuple(self.fpoint(h) for h in verts)
            vplanes = tuple(self.plane_set(raw[x * width:(x + 1) * width]) for x in range(s0, s1))
            facets, rings = {}, {}
            for f in range(fstarts[p], fstarts[p + 1]):
                plane, side, cov, r0 = FA[f]
                key = keys[gid[plane]]
                facets[key] = Facet(side, bool(cov))
                rings[key] = canonical_ring(RG[r0:ring_at[f + 1]], verts, fverts, key)
            parts.append((verts, vplanes, facets, fverts, rings))
        out = []
        for (verts, vplanes, facets, fverts, rings), (lo, hi) in zip(
                parts, boxes([p[3] for p in parts]), strict=True):
            out.append(ConvexPiece.assemble(verts, vplanes, facets, fverts, lo, hi, rings))
        return tuple(out)


def boxes(fverts: list) -> list:
    """Widened float boxes of pieces from their rounded vertices (as :class:`ConvexPiece`
    computes them: two ulps outward of the extreme rounded coordinates)."""
    if not fverts:
        return []
    pts = np.array([p for fv in fverts for p in fv])
    starts = np.r_[0, np.cumsum([len(fv) for fv in fverts])[:-1]]
    lo = np.nextafter(np.nextafter(np.minimum.reduceat(pts, starts), -np.inf), -np.inf)
    hi = np.nextafter(np.nextafter(np.maximum.reduceat(pts, starts), np.inf), np.inf)
    return [(tuple(a), tuple(b)) for a, b in zip(lo.tolist(), hi.tolist(), strict=True)]


def canonical_ring(ring: list, verts: tuple, fverts: tuple, key) -> list:
    """A ring rotated to start, as :func:`planar.sort_ccw` starts it, at its lowest vertex in
    (y, x) of the plane's projection. Rounding to float is monotone, so rounded y values that
    differ order the exact ones the same way; equal rounded y values are compared exactly."""
    i, j, _ = projection(key)
    proj = (i, j, 0)
    best = 0
    for k in range(1, len(ring)):
        a, b = fverts[ring[k]][j], fverts[ring[best]][j]
        if a < b or a == b and lower_yx(to2d(verts[ring[k]], proj), to2d(verts[ring[best]], proj)):
            best = k
    return ring[best:] + ring[:best]


def _defining(vplanes: list[int], keys: list) -> tuple[int, int, int]:
    """Three independent planes among a vertex's supporting planes (local ids, ascending)."""
    if len(vplanes) == 3:
        return tuple(vplanes)
    for a, b, c in combinations(vplanes, 3):
        if filters.det3(keys[a], keys[b], keys[c]) != 0:
            return a, b, c
    raise AssertionError("a vertex of a convex piece lies on three independent planes")


def layout(pieces, piece_cell, table: PlaneTable) -> FlatState:
    """The flat state of pieces given as :class:`ConvexPiece` objects (with their cells)."""
    local: dict = {}
    keys: list = []

    def lid(key) -> int:
        i = local.get(key)
        if i is None:
            i = local[key] = len(keys)
            keys.append(key)
        return i

    for pc in pieces:
        for ps in pc.vplanes:
            for k in sorted(ps):
                lid(k)
        for k in pc.facets:
            lid(k)
    nw = max(1, (len(keys) + 63) // 64)
    vid, vt, sb, sv, fa, rg, pcs = {}, [], [], [], [], [], []
    for pc, cell in zip(pieces, piece_cell, strict=True):
        pcs.append((len(sv), len(fa), int(cell)))
        for h, ps in zip(pc.verts, pc.vplanes, strict=True):
            idx = sorted(local[k] for k in ps)
            v = vid.get(h)
            if v is None:
                v = vid[h] = len(vt)
                d = _defining(idx, keys)
                vt.append((*d, filters.sign(filters.det3(keys[d[0]], keys[d[1]], keys[d[2]]))))
            sv.append(v)
            row = 0
            for i in idx:
                row |= 1 << i
            sb.append(row.to_bytes(8 * nw, "little"))
        for k, f in pc.facets.items():
            fa.append((local[k], f.side, int(f.covered), len(rg)))
            rg.extend(pc.facet_polygon(k))
    head = np.zeros(HEADER, np.int32)
    head[:9] = (MAGIC, VERSION, len(keys), len(vt), len(pcs), len(sv), len(fa), len(rg), nw)
    i32 = np.int32
    body = [np.array([table.id(k) for k in keys], i32), np.array(vt, i32).reshape(-1),
            np.array(pcs, i32).reshape(-1), np.array(sv, i32), np.array(fa, i32).reshape(-1),
            np.array(rg, i32)]
    blob = head.tobytes() + b"".join(sb) + b"".join(x.tobytes() for x in body)
    return FlatState(blob, table)


__all__ = ["Arrays", "FlatState", "boxes", "canonical_ring", "layout"]
