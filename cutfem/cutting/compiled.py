"""The refinement of a batch of tetrahedra through the compiled plane-based kernel.

The kernel is the C extension :mod:`cutfem.geometry.ckernel` (sources in ``src/ckernel/``),
built at install (``pip install``; the build is optional: without a C compiler the install goes
on, :func:`available` is False, one warning says so at the first cut, and the pure-Python exact
path does the work). :func:`refine_batch` registers the batch's polygons in the mesh's plane
table, hands every tetrahedron's flat state (or, uncut, its face planes) and insertions to the
kernel, and gets back new flat states with their cells, origins and volumes: everything
:func:`cutfem.cutting.cells.refine_cells` computes, identically.
"""

from __future__ import annotations

import warnings
from functools import lru_cache

import numpy as np

from ..geometry import filters
from ..geometry.exact import plane_key
from .cells import TetCells
from .flat import FlatState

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
#: The same bound for the glue across faces (:func:`face_pairs`), apart so that a test can
#: break one without the other.
_FACE_BOUNDS = np.array([filters.REL_BOUND, filters.ABS_BOUND])


#: Added to the radii of the certified float boxes that let the refinement skip a piece a
#: polygon cannot touch and the components skip two facets that cannot overlap (refinement,
#: facets); 0: the certified boxes. Tests make them negative to see a box too small caught.
_BOX_MARGINS = np.array([0.0, 0.0])

#: The determinants of four planes that float64 leaves open are tried again in double-double
#: arithmetic from the table's rows, with a certified running bound (``src/ckernel/volume.c``),
#: before the exact callback: 1 the bound as computed, 0 off; tests make it negative (every
#: computed sign trusted) to see a bound too small caught.
_DD_BOUND = 1.0

#: Decide the signs that the planes' construction makes 0 (a determinant of four planes built
#: through one soup vertex, a plane at a vertex it was built through) without the exact
#: callback. False: every such sign goes to the callback (tests compare the two).
_BY_CONSTRUCTION = True


@lru_cache(maxsize=1 << 16)
def _oriented(plane: tuple) -> tuple[tuple, int]:
    """(key, orientation): the plane is ``orientation * key``."""
    key = plane_key(plane)
    return key, (1 if key == plane else -1)


class _Polygons:
    """The batch's polygons in the kernel's CSR layout, numbered in order of first use."""

    def __init__(self, table):
        self.table = table
        self.index: dict = {}
        self.points: list = []
        self.point_index: dict = {}
        self.plane, self.orient, self.loose = [], [], []
        self.edges, self.prism, self.pts = [], [], []
        self._arrays = None

    def __call__(self, tri) -> int:
        i = self.index.get(id(tri))
        if i is not None:
            return i
        i = self.index[id(tri)] = len(self.plane)
        pid = self.table.id
        self.plane.append(pid(tri.key))
        self.orient.append(1 if tri.plane == tri.key else -1)
        self.loose.append(any(e is None for e in tri.edge_planes))
        self.edges.append([(-1, 0) if e is None else (pid(e[1]), 1 if e[0] == e[1] else -1)
                           for e in tri.edge_planes])
        self.prism.append([(pid(k), o) for k, o in map(_oriented, tri.prism)])
        pts = []
        for h in tri.verts:
            k = self.point_index.get(h)
            if k is None:
                k = self.point_index[h] = len(self.points)
                self.points.append(h)
            pts.append(k)
        self.pts.append(pts)
        return i

    def _pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """``(plane ids, points)``: every plane of the batch's polygons with each point it was
        built through: a polygon's plane through every vertex, its edge and prism planes
        through their edge's two ends (:func:`cutfem.cutting.triangle.make_cut_polygon`)."""
        plane, _, _, _, e_idx, _, _, r_idx, _, t_ptr, t_pts = self.arrays()
        counts = np.diff(t_ptr)
        start = np.repeat(t_ptr[:-1], counts)
        ends = t_pts[start + (np.arange(len(t_pts)) - start + 1) % np.repeat(counts, counts)]
        planes, points = [np.repeat(plane, counts)], [t_pts]
        for ids in (e_idx, r_idx):               # one edge (and prism) plane per vertex
            on = ids >= 0
            planes += [ids[on], ids[on]]
            points += [t_pts[on], ends[on]]
        return np.concatenate(planes), np.concatenate(points)

    @property
    def on(self) -> list[tuple[int, int]]:
        """The pairs of :meth:`_pairs`, as ``(plane id, point)`` tuples."""
        planes, points = self._pairs()
        return list(zip(planes.tolist(), points.tolist(), strict=True))

    def incidences(self) -> tuple[np.ndarray, np.ndarray]:
        """``(inc_ptr, inc_pts)``: CSR over plane ids of the sorted points each plane was
        built through (the kernel decides signs these make 0 without arithmetic)."""
        planes, points = self._pairs()
        if len(points) == 0:
            return np.zeros(1, np.int64), np.zeros(0, np.int64)
        width = int(points.max()) + 1               # (plane, point) as one sortable int
        code = np.unique(planes * width + points)
        plane, point = np.divmod(code, width)
        ptr = np.zeros(int(plane[-1]) + 2, dtype=np.int64)
        np.add.at(ptr, plane + 1, 1)
        return np.cumsum(ptr), point

    def arrays(self) -> tuple:
        """The CSR arrays the kernel reads (made once, after the last polygon)."""
        if self._arrays is None:
            self._arrays = self._make_arrays()
        return self._arrays

    def _make_arrays(self) -> tuple:
        i64 = np.int64
        out = [np.array(self.plane, i64), np.array(self.orient, i64),
               np.array(self.loose, np.uint8)]
        for lists in (self.edges, self.prism):
            out += [_ptr(lists), np.array([e for es in lists for e, _ in es], i64),
                    np.array([o for es in lists for _, o in es], i64)]
        out += [_ptr(self.pts), np.array([k for ks in self.pts for k in ks], i64)]
        return tuple(out)


def _ptr(lists: list) -> np.ndarray:
    ptr = np.zeros(len(lists) + 1, dtype=np.int64)
    ptr[1:] = np.cumsum([len(x) for x in lists])
    return ptr


def initial_states(top, tets: list[int], material: bool = True) -> dict[int, TetCells]:
    """The cells of the uncut tetrahedra ``tets`` as flat states made by the kernel (one cell
    each, its volume rounded to nearest): what :func:`cutfem.cutting.cells.initial_cells`
    holds as pieces (with ``material=False``: re-flagged as carved away)."""
    got = refine_batch(top, {}, tets, dict.fromkeys(tets, ()), initial=True)
    if material:
        return got
    return {t: TetCells.from_flat(st.flat, (False,), (0,), st.volume_floats)
            for t, st in got.items()}


def refine_batch(top, states, tets: list[int], insertions: dict,
                 initial: bool = False, threads: int = 1) -> dict[int, TetCells]:
    """New states of the tetrahedra whose subdivision the insertions change.

    Parameters
    ----------
    top : RestTopology
        The mesh's rest topology (its plane table, face planes and orientations).
    states : mapping
        The current states of the cut tetrahedra (the others are uncut).
    tets : list of int
        Tetrahedra to refine.
    insertions : dict
        Tetrahedron -> list of ``(CutTriangle, cell)``.
    initial : bool
        Give the state of an uncut tetrahedron with no insertions (see
        :func:`initial_states`; otherwise it is untouched).
    threads : int
        Threads to run the batch's tasks on (they are independent: the states are the same
        whatever the number).
    """
    table = top.planes
    polys = _Polygons(table)
    n = len(tets)
    blobs, faces, sides = [], np.zeros((n, 4), np.int64), np.zeros((n, 4), np.int64)
    sigma = np.zeros(n, np.int64)
    ins_ptr, ins_poly, ins_cell = np.zeros(n + 1, np.int64), [], []
    mat_ptr, mat, old = np.zeros(n + 1, np.int64), [], []
    uncut = [i for i, t in enumerate(tets) if states.get(t) is None]
    if uncut:
        faces[uncut], sides[uncut], sigma[uncut] = top.face_ids_many([tets[i] for i in uncut])
    for i, t in enumerate(tets):
        st = states.get(t)
        if st is None:
            blobs.append(None)
            material = (True,)
        else:
            blobs.append(st.flat_state(table).blob)
            material = st.cell_material
        old.append(material)
        mat.extend(material)
        mat_ptr[i + 1] = len(mat)
        for tri, cell in insertions[t]:
            ins_poly.append(polys(tri))
            ins_cell.append(cell)
        ins_ptr[i + 1] = len(ins_poly)
    P, F, PS, D = table.arrays()
    Q, G = filters.float_rows(polys.points)
    points = polys.points

    def exact(kind, args):
        return table.exact_sign(kind, args, points)

    bounds = np.concatenate([_BOUNDS, _BOX_MARGINS, [_DD_BOUND]])
    inc_ptr, inc_pts = polys.incidences() if _BY_CONSTRUCTION else (np.zeros(1, np.int64),) * 2
    results, n_filtered, _, n_zero = ckernel().refine_batch(
        P, F, PS, D, Q, G.view(np.uint8), bounds, exact, *polys.arrays(), blobs, faces,
        sides, sigma, ins_ptr, np.array(ins_poly, np.int64), np.array(ins_cell, np.int64),
        mat_ptr, np.array(mat, np.uint8), inc_ptr, inc_pts, threads)
    filters.add_filtered(n_filtered)
    filters.add_by_construction(n_zero)
    out = {}
    for t, got, material in zip(tets, results, old, strict=True):
        if got is None or not (insertions[t] or initial):
            continue                # untouched (or an uncut one's initial state, not asked)
        blob, origin, volumes = got
        origin = np.frombuffer(origin, np.int64).tolist()
        out[t] = TetCells.from_flat(FlatState(blob, table), [material[o] for o in origin],
                                    origin, np.frombuffer(volumes, np.float64).tolist())
    return out


def face_pairs(flats_a: list, flats_b: list, gids: np.ndarray, materials_a: list,
               materials_b: list, traces: np.ndarray) -> list[set]:
    """Material contiguity across faces, decided by the kernel on flat states (None for an
    uncut side; all of one plane table): per face with plane id ``gids[k]``, with both
    states, the pairs ``(cell a, cell b)`` whose uncovered facets on the face overlap with
    positive area; with one, its material cells with an uncovered facet there (what
    :mod:`cutfem.cutting.glue` computes from exact vertices, identically). ``traces``
    (n, 3, 2): pairs of plane ids with the same trace on each face (they spare exact signs;
    -1 where unknown)."""
    table = next(f for f in [*flats_a, *flats_b] if f is not None).table
    P, F, PS, _ = table.arrays()

    def exact(kind, args):
        return table.exact_sign(kind, args, ())

    def blobs(flats):
        return [None if f is None else f.blob for f in flats]

    def flags(mats):
        return [bytes(m or ()) for m in mats]

    out, n_filtered, _ = ckernel().face_pairs(
        P, F, PS, _FACE_BOUNDS, exact, blobs(flats_a), blobs(flats_b),
        np.ascontiguousarray(gids, np.int64), flags(materials_a), flags(materials_b),
        np.ascontiguousarray(traces, np.int64))
    filters.add_filtered(n_filtered)
    return out


__all__ = ["available", "ckernel", "face_pairs", "initial_states", "refine_batch"]
