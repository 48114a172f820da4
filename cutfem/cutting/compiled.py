"""The refinement of one tetrahedron's pieces through the compiled plane-based kernel.

The kernel is the C extension :mod:`cutfem.geometry.ckernel`, built at install (``pip install``;
the build is optional: without a C compiler the install goes on, :func:`available` is False, one
warning says so at the first cut, and the pure-Python exact path does the work).
:func:`refine_pieces` lays a state and its insertions out as the flat arrays of the kernel's
``refine`` (one table of planes, vertices as triples of plane
indices, bit sets of supporting planes), runs it, and turns its result back into
:class:`~cutfem.geometry.polyhedron.ConvexPiece` objects: the exact vertex of a new vertex is
computed once, from its three defining planes, with Python integers. The pieces are identical to
those of the pure-Python reference path (``CUTFEM_KERNEL=reference``), in the same order.
"""

from __future__ import annotations

import warnings
from fractions import Fraction
from functools import lru_cache
from itertools import combinations

import numpy as np

from ..geometry import filters
from ..geometry.exact import canonical, plane_key
from ..geometry.planar import lower_yx, projection, to2d
from ..geometry.polyhedron import ConvexPiece, Facet

_MODULE: dict = {}


def ckernel():
    """The compiled extension module (imported once; ImportError when it is not built)."""
    mod = _MODULE.get("mod")
    if mod is None:
        from ..geometry import ckernel as mod

        _MODULE["mod"] = mod
    return mod


def available() -> bool:
    """Is the compiled kernel built? The first time it is not, one warning says so (cutting
    then uses the pure-Python exact path, which gives the same answers, more slowly)."""
    if "ok" not in _MODULE:
        try:
            ckernel()
            _MODULE["ok"] = True
        except ImportError as exc:
            _MODULE["ok"] = False
            warnings.warn(f"cutfem: the compiled cutting kernel is not built ({exc}); cutting "
                          "uses the slower pure-Python exact path (same answers)",
                          RuntimeWarning, stacklevel=4)
    return _MODULE["ok"]


#: The filter's error bound (relative to the permanent, absolute); tests may replace it.
_BOUNDS = np.array([filters.REL_BOUND, filters.ABS_BOUND])


class _Planes:
    """Plane keys -> indices into the kernel's table."""

    def __init__(self):
        self.index: dict = {}
        self.keys: list = []

    def __call__(self, key) -> int:
        i = self.index.get(key)
        if i is None:
            i = self.index[key] = len(self.keys)
            self.keys.append(key)
        return i


@lru_cache(maxsize=1 << 16)
def _oriented(plane: tuple) -> tuple[tuple, int]:
    """(key, orientation): the plane is ``orientation * key``."""
    key = plane_key(plane)
    return key, (1 if key == plane else -1)


def _defining(vplanes: list[int], keys: list) -> tuple[int, int, int]:
    """Three independent planes among a vertex's supporting planes."""
    if len(vplanes) == 3:
        return tuple(vplanes)
    for a, b, c in combinations(vplanes, 3):
        if filters.det3(keys[a], keys[b], keys[c]) != 0:
            return a, b, c
    raise AssertionError("a vertex of a convex piece lies on three independent planes")


def _bits(idx: list[int], nw: int) -> np.ndarray:
    row = np.zeros(nw, dtype=np.uint64)
    for i in idx:
        row[i >> 6] |= np.uint64(1) << np.uint64(i & 63)
    return row


class _Run:
    """The kernel's arrays for one tetrahedron: the plane table, the polygons' points, the
    pools (filled with the state's pieces) and the insertions."""

    def __init__(self, state, insertions):
        pid = _Planes()
        for pc in state.pieces:
            for ps in pc.vplanes:
                for k in ps:
                    pid(k)
            for k in pc.facets:
                pid(k)
        self.points, point_index = [], {}
        ins = []
        for tri, cell in insertions:
            t, tori = _oriented(tri.plane)
            edges = [(-1, 0) if e is None else (pid(e[1]), 1 if e[0] == e[1] else -1)
                     for e in tri.edge_planes]
            prism = [(pid(k), o) for k, o in map(_oriented, tri.prism)]
            pts = []
            for h in tri.verts:
                k = point_index.get(h)
                if k is None:
                    k = point_index[h] = len(self.points)
                    self.points.append(h)
                pts.append(k)
            ins.append((pid(t), tori, cell, edges, prism, pts))
        self.keys = pid.keys
        nw = max(1, (len(pid.keys) + 63) // 64)
        vid, vdef = {}, []
        sv, rows, fa, rg, pr = [], [], [], [], []
        for n, pc in enumerate(state.pieces):
            s0, f0 = len(sv), len(fa)
            for h, ps in zip(pc.verts, pc.vplanes, strict=True):
                idx = sorted(pid.index[k] for k in ps)
                v = vid.get(h)
                if v is None:
                    v = vid[h] = len(vdef)
                    vdef.append((*_defining(idx, pid.keys), 0))
                sv.append(v)
                rows.append(_bits(idx, nw))
            for k, f in pc.facets.items():
                ring = pc.facet_polygon(k)
                fa.append((pid.index[k], f.side, int(f.covered), len(rg), len(ring)))
                rg.extend(ring)
            pr.append((s0, len(sv), f0, len(fa), n, n))
        self.in_verts = list(vid)
        i64 = np.int64
        self.P, self.F = filters.float_rows(self.keys)
        self.Q, self.G = filters.float_rows(self.points)
        self.F, self.G = self.F.view(np.uint8), self.G.view(np.uint8)
        self.PS = np.array([_dropped_sign(k) for k in self.keys], dtype=i64)
        self.nw = nw
        self.pools = (np.array(vdef, i64).reshape(-1, 4), np.array(sv, i64),
                      np.array(rows, np.uint64).reshape(-1, nw), np.array(fa, i64).reshape(-1, 5),
                      np.array(rg, i64), np.array(pr, i64).reshape(-1, 6))
        self.cells = np.array(state.piece_cell, i64)
        self.material = np.array(state.cell_material, dtype=np.uint8)
        e_lists, r_lists, t_lists = ([x[j] for x in ins] for j in (3, 4, 5))
        self.ins = (np.array([x[0] for x in ins], i64), np.array([x[1] for x in ins], i64),
                    np.array([x[2] for x in ins], i64),
                    _ptr(e_lists), np.array([e for es in e_lists for e, _ in es], i64),
                    np.array([o for es in e_lists for _, o in es], i64),
                    _ptr(r_lists), np.array([e for es in r_lists for e, _ in es], i64),
                    np.array([o for es in r_lists for _, o in es], i64),
                    _ptr(t_lists), np.array([k for ks in t_lists for k in ks], i64))

    def run(self) -> None:
        """Run the kernel; the signs its filter cannot certify are computed exactly here."""
        keys, points = self.keys, self.points

        def exact_sign(kind, a, b, c, d):
            return filters.exact_sign(kind, (a, b, c, d), keys, points)

        (touched, VT, SV, SB, FA, RG, PR, ORD, OCELL, n_filtered, _) = ckernel().refine(
            self.P, self.F, self.PS, self.Q, self.G, _BOUNDS, exact_sign, self.nw, *self.pools,
            self.cells, self.material, *self.ins)
        i64 = np.int64
        self.touched = bool(touched)
        self.VT = np.frombuffer(VT, i64).reshape(-1, 4)
        self.SV = np.frombuffer(SV, i64)
        self.SB = np.frombuffer(SB, np.uint64).reshape(-1, self.nw)
        self.FA = np.frombuffer(FA, i64).reshape(-1, 5)
        self.RG = np.frombuffer(RG, i64)
        self.PR = np.frombuffer(PR, i64).reshape(-1, 6)
        self.ORD, self.OCELL = np.frombuffer(ORD, i64), np.frombuffer(OCELL, i64)
        filters.add_filtered(n_filtered)


@lru_cache(maxsize=1 << 16)
def _dropped_sign(key: tuple) -> int:
    """Sign of the normal component that the plane's 2D projection drops."""
    return projection(key)[2]


def _ptr(lists: list) -> np.ndarray:
    ptr = np.zeros(len(lists) + 1, dtype=np.int64)
    ptr[1:] = np.cumsum([len(x) for x in lists])
    return ptr


def _exact_vertex(keys: list, d) -> tuple:
    """Canonical homogeneous point of the three defining planes of a vertex."""
    h = filters.meet(keys[d[0]], keys[d[1]], keys[d[2]])
    if h[3] < 0:
        h = tuple(-x for x in h)
    return canonical(h)


def refine_pieces(state, insertions) -> tuple[list, list] | None:
    """The refined pieces and their old cells (None when no piece was touched)."""
    run = _Run(state, insertions)
    run.run()
    if not run.touched:
        return None
    pieces = _Pieces(run, state.pieces).convert(run.ORD)
    return pieces, run.OCELL.tolist()


class _Pieces:
    """The kernel's live pieces as :class:`ConvexPiece` objects."""

    def __init__(self, run: _Run, originals):
        self.run, self.originals = run, originals
        self.exact = dict(enumerate(run.in_verts))
        self.by_triple: dict = {}
        self.plane_sets: dict = {}
        self.rounded: dict = {}

    def point(self, v: int) -> tuple:
        """Exact homogeneous point of vertex v."""
        h = self.exact.get(v)
        if h is None:
            d3 = self.run.VT[v, :3].tolist()
            t3 = tuple(sorted(d3))
            h = self.by_triple.get(t3)
            if h is None:
                h = self.by_triple[t3] = _exact_vertex(self.run.keys, d3)
            self.exact[v] = h
        return h

    def fpoint(self, h: tuple) -> tuple:
        f = self.rounded.get(h)
        if f is None:
            f = self.rounded[h] = (h[0] / h[3], h[1] / h[3], h[2] / h[3])
        return f

    def convert(self, live: np.ndarray) -> list:
        run, keys = self.run, self.run.keys
        SV, SB, FA, RG = run.SV, run.SB, run.FA, run.RG
        out, parts, families = [], [], {}
        for s0, s1, f0, f1, orig, root in run.PR[live].tolist():
            fac = FA[f0:f1].tolist()
            if orig >= 0:
                pc = self.originals[orig]
                for key, (_, _, flag, _, _) in zip(pc.facets, fac, strict=True):
                    if bool(flag) != pc.facets[key].covered:
                        pc = pc.with_facet(key, Facet(pc.facets[key].side, bool(flag)))
                out.append(pc)
                continue
            verts = tuple(self.point(v) for v in SV[s0:s1].tolist())
            fverts = tuple(self.fpoint(h) for h in verts)
            raw = SB[s0:s1].tobytes()
            width = len(raw) // (s1 - s0)
            vplanes = tuple(self.plane_set(raw[x:x + width]) for x in range(0, len(raw), width))
            facets, rings = {}, {}
            for f, side, cov, r0, rl in fac:
                key = keys[f]
                facets[key] = Facet(side, bool(cov))
                rings[key] = _canonical_ring(RG[r0:r0 + rl].tolist(), verts, fverts, key)
            parts.append((len(out), root, verts, vplanes, facets, fverts, rings))
            out.append(None)
        for (n, root, verts, vplanes, facets, fverts, rings), (lo, hi) in zip(
                parts, _boxes([p[5] for p in parts]), strict=True):
            out[n] = ConvexPiece.assemble(verts, vplanes, facets, fverts, lo, hi, rings)
            families.setdefault(root, []).append(out[n])
        for root, kids in families.items():
            _derive_volumes(self.originals[root], kids)
        return out

    def plane_set(self, raw: bytes) -> frozenset:
        """The plane keys of a bit set (its bytes, little-endian words)."""
        ps = self.plane_sets.get(raw)
        if ps is None:
            bits, keys, out, i = int.from_bytes(raw, "little"), self.run.keys, [], 0
            while bits:
                if bits & 1:
                    out.append(keys[i])
                bits >>= 1
                i += 1
            ps = self.plane_sets[raw] = frozenset(out)
        return ps


def _boxes(fverts: list) -> list:
    """Widened float boxes of pieces from their rounded vertices (as :class:`ConvexPiece`
    computes them: two ulps outward of the extreme rounded coordinates)."""
    if not fverts:
        return []
    pts = np.array([p for fv in fverts for p in fv])
    starts = np.r_[0, np.cumsum([len(fv) for fv in fverts])[:-1]]
    lo = np.nextafter(np.nextafter(np.minimum.reduceat(pts, starts), -np.inf), -np.inf)
    hi = np.nextafter(np.nextafter(np.maximum.reduceat(pts, starts), np.inf), np.inf)
    return [(tuple(a), tuple(b)) for a, b in zip(lo.tolist(), hi.tolist(), strict=True)]


def _canonical_ring(ring: list, verts: tuple, fverts: tuple, key) -> list:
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


def _derive_volumes(root: ConvexPiece, kids: list) -> None:
    """Exact volumes of the new pieces made from one input piece: each exactly but the one with
    most vertices, which is the input piece's volume less the others'."""
    if len(kids) < 2:
        return
    big = max(range(len(kids)), key=lambda k: len(kids[k].verts))
    rest = sum((kids[k].volume() for k in range(len(kids)) if k != big), Fraction(0))
    kids[big]._volume = root.volume() - rest

