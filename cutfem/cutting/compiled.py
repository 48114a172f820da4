"""The refinement of one tetrahedron's pieces through the compiled plane-based kernel.

:func:`refine_pieces` lays a state and its insertions out as the flat arrays of
:func:`cutfem.geometry.kernel.refine` (one table of planes, vertices as triples of plane
indices, bit sets of supporting planes), runs it, and turns its result back into
:class:`~cutfem.geometry.polyhedron.ConvexPiece` objects: the exact vertex of a new vertex is
computed once, from its three defining planes, with Python integers. The pieces are identical to
those of the pure-Python reference path (``CUTFEM_KERNEL=reference``), in the same order.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import os
import subprocess
import sys
from fractions import Fraction
from functools import lru_cache
from itertools import combinations
from pathlib import Path

import numpy as np

from ..geometry import filters
from ..geometry.exact import canonical, plane_key
from ..geometry.planar import lower_yx, projection, to2d
from ..geometry.polyhedron import ConvexPiece, Facet

_READY = {"ready": False, "spawned": False}


def _markers() -> list[Path]:
    """Where a compile of this kernel source leaves its mark (beside numba's cache, or in the
    user's cache folder when the package folder is read-only)."""
    src = Path(importlib.util.find_spec("cutfem.geometry.kernel").origin)
    st = src.stat()
    key = hashlib.sha1(f"{st.st_mtime_ns}:{st.st_size}:{importlib.metadata.version('numba')}:"
                       f"{os.environ.get('NUMBA_CACHE_DIR', '')}".encode()).hexdigest()[:16]
    name = f"cutfem-kernel-{key}.ready"
    return [src.parent / "__pycache__" / name, Path.home() / ".cache" / "cutfem" / name]


def mark_compiled() -> None:
    """Record that the kernel is compiled and cached on this machine."""
    _READY["ready"] = True
    for path in _markers():
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text("numba cache of cutfem.geometry.kernel is written\n")
            return
        except OSError:
            continue


def ready() -> bool:
    """Can the compiled kernel run without compiling in this process?

    Compiling takes tens of seconds once per machine (numba caches the result). The first time
    it is not ready, one detached process (``python -m cutfem.cutting.compiled``) compiles it
    in the background, and the caller uses the reference path meanwhile: first use is never
    slower than the reference, later runs load the cache.
    """
    if _READY["ready"]:
        return True
    if any(m.exists() for m in _markers()):
        _READY["ready"] = True
        return True
    if not _READY["spawned"]:
        _READY["spawned"] = True
        try:
            subprocess.Popen([sys.executable, "-m", "cutfem.cutting.compiled"],
                             stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL, start_new_session=True)
        except OSError:
            pass
    return False


def compile_kernel() -> None:
    """Compile (or load from numba's cache) the kernel with one small refinement."""
    from types import SimpleNamespace

    from ..geometry.exact import homogeneous_from_floats, plane_key, plane_through
    from ..geometry.polyhedron import evaluate, tetrahedron
    from .triangle import make_cut_triangle

    verts = [homogeneous_from_floats(p) for p in ((0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1))]
    planes = []
    for i in range(4):
        p = plane_key(plane_through(*[verts[j] for j in range(4) if j != i]))
        planes.append(p if evaluate(p, verts[i]) > 0 else tuple(-x for x in p))
    tri = make_cut_triangle([homogeneous_from_floats(p) for p in ((-1, -1, 0.3), (3, -1, 0.3),
                                                                    (-1, 3, 0.3))], 0)
    state = SimpleNamespace(pieces=(tetrahedron(verts, planes),), piece_cell=(0,),
                            cell_material=(True,))
    refine_pieces(state, [(tri, 0)])
    mark_compiled()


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
        self.PS = np.array([_dropped_sign(k) for k in self.keys], dtype=i64)
        self.KN = np.zeros((8, 6), dtype=i64)
        self.QY = np.zeros(8, dtype=i64)
        grow = 8 + 4 * len(insertions)
        self.VT = _pool(np.array(vdef, i64).reshape(-1, 4), grow)
        self.SV = _pool(np.array(sv, i64), grow)
        self.SB = _pool(np.array(rows, np.uint64).reshape(-1, nw), grow)
        self.FA = _pool(np.array(fa, i64).reshape(-1, 5), grow)
        self.RG = _pool(np.array(rg, i64), grow)
        self.PR = _pool(np.array(pr, i64).reshape(-1, 6), grow)
        n = len(pr)
        self.CNT = np.array([len(vdef), len(sv), len(fa), n, n, 0, len(rg)], dtype=i64)
        self.ORD = _pool(np.arange(n, dtype=i64), grow)
        self.OCELL = _pool(np.array(state.piece_cell, i64), grow)
        self.ORD2, self.OCELL2 = np.empty_like(self.ORD), np.empty_like(self.OCELL)
        self.material = np.array(state.cell_material, dtype=np.bool_)
        e_lists, r_lists, t_lists = ([x[j] for x in ins] for j in (3, 4, 5))
        self.ins = (np.array([x[0] for x in ins], i64), np.array([x[1] for x in ins], i64),
                    np.array([x[2] for x in ins], i64),
                    _ptr(e_lists), np.array([e for es in e_lists for e, _ in es], i64),
                    np.array([o for es in e_lists for _, o in es], i64),
                    _ptr(r_lists), np.array([e for es in r_lists for e, _ in es], i64),
                    np.array([o for es in r_lists for _, o in es], i64),
                    _ptr(t_lists), np.array([k for ks in t_lists for k in ks], i64))

    def run(self) -> None:
        """Run the kernel to the end, computing the signs it asks for exactly and enlarging
        the pools it fills."""
        from ..geometry import kernel as K
        from ..geometry import kernel as Q

        m, n = 0, len(self.ins[0])
        while True:
            m = K.refine(m, self.P, self.F, _BOUNDS, self.Q, self.G, self.PS, self.KN, self.QY,
                         self.VT, self.SV, self.SB, self.FA, self.RG, self.PR, self.CNT,
                         self.ORD, self.OCELL, self.ORD2, self.OCELL2, self.material, *self.ins)
            flag = self.QY[Q.FLAG]
            if flag == Q.OK:
                break
            if flag == Q.NEED_SIGN:
                q = self.QY[Q.QUERY:Q.QUERY + 5].tolist()
                k = int(self.QY[Q.N_KNOWN])
                if k == len(self.KN):
                    self.KN = np.concatenate([self.KN, np.zeros_like(self.KN)])
                self.KN[k, :5] = q
                self.KN[k, 5] = filters.exact_sign(q[0], q[1:], self.keys, self.points)
                self.QY[Q.N_KNOWN] = k + 1
            else:
                for name in ("VT", "SV", "SB", "FA", "RG", "PR", "ORD", "OCELL"):
                    arr = getattr(self, name)
                    setattr(self, name, np.concatenate([arr, np.zeros_like(arr)]))
                self.ORD2, self.OCELL2 = np.empty_like(self.ORD), np.empty_like(self.OCELL)
            self.QY[Q.FLAG] = Q.OK
        assert m == n
        filters.add_filtered(int(self.QY[Q.N_FILTERED]))


@lru_cache(maxsize=1 << 16)
def _dropped_sign(key: tuple) -> int:
    """Sign of the normal component that the plane's 2D projection drops."""
    return projection(key)[2]


def _pool(arr: np.ndarray, factor: int) -> np.ndarray:
    """An array with room for ``factor`` times its rows (at least 64)."""
    out = np.zeros((max(64, factor * len(arr)),) + arr.shape[1:], dtype=arr.dtype)
    out[:len(arr)] = arr
    return out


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
    from ..geometry.kernel import C_LIVE, C_TOUCHED

    run = _Run(state, insertions)
    run.run()
    if not _READY["ready"]:
        mark_compiled()
    if not run.CNT[C_TOUCHED]:
        return None
    live = run.ORD[:run.CNT[C_LIVE]]
    pieces = _Pieces(run, state.pieces).convert(live)
    return pieces, run.OCELL[:run.CNT[C_LIVE]].tolist()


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


if __name__ == "__main__":
    compile_kernel()
