"""Face pairing and lazily built data of an original simplex mesh, in any dimension.

The base of the rest topologies of tetrahedral (:mod:`cutfem.cutting.rest_topology`) and
triangle meshes (:mod:`cutfem.cutting.topology2d`): an element's local *face* ``i`` is the
facet opposite vertex ``i`` (a triangle in 3D, an edge in 2D), interior faces are ordered pairs
of elements with the shared vertices' local indices in each, and the slot grouping, the spatial
index and the exact node coordinates are built on first use. The attribute names are those of
3D (``tet_face``, ``tet_pair``, ``n_tets``) so the cut bookkeeping serves both dimensions.
"""

from __future__ import annotations

import numpy as np

from ..geometry.exact import homogeneous_from_floats
from .broadphase import ElementIndex
from .glue import kernel_module
from .nodes import NodeCollapse


def _face_keys(faces: np.ndarray, n_nodes: int) -> np.ndarray | None:
    """One int64 key per face, increasing in the lexicographic order of the sorted vertex
    rows ``faces`` (k, d): the row's digits in base ``n_nodes``; None when they do not fit."""
    d = faces.shape[1]
    if n_nodes ** d >= 2 ** 63:
        return None
    keys = faces[:, 0].astype(np.int64)
    for j in range(1, d):
        keys = keys * np.int64(n_nodes) + faces[:, j]
    return keys


def _sorted_faces(T: np.ndarray, face_vertices: np.ndarray) -> np.ndarray:
    """The vertex ids of every local face of every element, ascending (m * k, k - 1): the
    rows of ``np.sort(T[:, face_vertices], axis=2)``, sorted column-wise by compare-exchange
    (one vectorised min and max per pair), which is many times faster than sorting 3-rows."""
    m, k = T.shape
    out = np.empty((m, k, k - 1), dtype=T.dtype)
    for i, verts in enumerate(face_vertices):
        col = [T[:, j] for j in verts]
        for x, y in ((0, 1), (1, 2), (0, 1))[:1 if k == 3 else 3]:
            col[x], col[y] = np.minimum(col[x], col[y]), np.maximum(col[x], col[y])
        for j, c in enumerate(col):
            out[:, i, j] = c
    return out.reshape(-1, k - 1)


def _positions_in(T: np.ndarray, t: np.ndarray, values: list) -> np.ndarray:
    """Position in element ``T[t[f]]`` of each of the vertex ids ``values[j][f]`` (d arrays of
    f), every value present there once: ``np.argmax(T[t][:, None, :] == values.T[:, :, None],
    axis=2)``, column by column from flat gathers (a 2D gather of rows is slower)."""
    k = T.shape[1]
    flat, base = T.ravel(), k * t
    cols = [flat[base + c] for c in range(1, k)]
    out = np.zeros((len(t), len(values)), dtype=np.int64)
    for j, v in enumerate(values):
        o = out[:, j]
        for c, col in enumerate(cols, start=1):
            o += c * (col == v)
    return out


def _face_ranks(faces: np.ndarray, n_nodes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rank of each face among the distinct sorted faces, how often each distinct one occurs,
    an order that sorts the faces by rank); ``faces`` (k, d) holds each face's sorted vertex
    ids. The ranks are those of ``np.unique(faces, axis=0)`` (lexicographic order); within
    one rank the order is arbitrary."""
    keys = _face_keys(faces, n_nodes)
    if keys is None:
        # too many nodes for one key per face: the (slower) row-wise unique
        _, inv, counts = np.unique(faces, axis=0, return_inverse=True, return_counts=True)
        inv = inv.reshape(-1)
        return inv, counts, np.argsort(inv, kind="stable")
    # a 1D sort is many times faster than np.unique(axis=0); ties need no stable order, but
    # the stable sort is the faster one here (the faces of neighbouring elements come close)
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    first = np.r_[True, sorted_keys[1:] != sorted_keys[:-1]]
    inv = np.empty(len(keys), dtype=np.int64)
    inv[order] = np.cumsum(first) - 1
    counts = np.diff(np.r_[np.flatnonzero(first), len(keys)])
    return inv, counts, order


def face_structure(T: np.ndarray, face_vertices: np.ndarray, n_nodes: int,
                   compiled: bool | None = None) -> tuple:
    """The faces of elements ``T`` (m, k), face ``i`` of an element opposite its vertex ``i``
    (local vertices ``face_vertices[i]``): ``(tet_face, boundary_face, pair_t1, pair_i1,
    pair_t2, pair_i2, local2, tet_pair, neighbor)`` as :class:`SimplexTopology` holds them (a
    face met twice is an interior pair, the lower slot first, pairs ordered by their first
    element and then by face rank; a face met more than twice is neither boundary nor pair).

    By the compiled kernel where it is built (``compiled`` None or True; one pass of buckets
    by least vertex), else (``compiled=False``, the reference) by sorting packed face keys:
    the same arrays.
    """
    m, k = T.shape
    mod = None if compiled is False else kernel_module()
    if mod is None and compiled:
        raise ImportError("face_structure: the compiled kernel is not built")
    if mod is not None:
        bound = m * k // 2
        tet_face, tet_pair, neighbor = (np.empty((m, k), np.int64) for _ in range(3))
        boundary = np.empty((m, k), dtype=bool)
        p_t1, p_i1, p_t2, p_i2 = (np.empty(bound, np.int64) for _ in range(4))
        local2 = np.empty((bound, k - 1), np.int64)
        _, n = mod.face_topology(np.ascontiguousarray(T),
                                 np.ascontiguousarray(face_vertices, np.int64), n_nodes,
                                 tet_face, boundary, p_t1, p_i1, p_t2, p_i2, local2, tet_pair,
                                 neighbor)
        return (tet_face, boundary, p_t1[:n], p_i1[:n], p_t2[:n], p_i2[:n], local2[:n],
                tet_pair, neighbor)
    inv, counts, order = _face_ranks(_sorted_faces(T, face_vertices), n_nodes)
    # the two sides of each interior face, the lower local slot first
    pairs = order[np.repeat(counts == 2, counts)].reshape(-1, 2)
    interior = np.column_stack([np.minimum(pairs[:, 0], pairs[:, 1]),
                                np.maximum(pairs[:, 0], pairs[:, 1])])
    # faces ordered by their first element: glued copy pairs then come nearly sorted
    interior = interior[np.argsort(interior[:, 0] // k, kind="stable")]
    pair_t1, pair_i1 = interior[:, 0] // k, interior[:, 0] % k
    pair_t2, pair_i2 = interior[:, 1] // k, interior[:, 1] % k
    flat, base = T.ravel(), k * pair_t1
    local1 = face_vertices[pair_i1]
    local2 = _positions_in(T, pair_t2, [flat[base + local1[:, j]] for j in range(k - 1)])
    tet_pair = -np.ones((m, k), dtype=np.int64)     # interior face of (t, i), or -1
    tet_pair[pair_t1, pair_i1] = np.arange(len(pair_t1))
    tet_pair[pair_t2, pair_i2] = np.arange(len(pair_t2))
    neighbor = -np.ones((m, k), dtype=np.int64)
    neighbor[pair_t1, pair_i1] = pair_t2
    neighbor[pair_t2, pair_i2] = pair_t1
    return (inv.reshape(m, k), (counts == 1)[inv].reshape(m, k), pair_t1, pair_i1, pair_t2,
            pair_i2, local2, tet_pair, neighbor)


class SimplexTopology:
    """Connectivity of an original simplex mesh and the data built from it on first use.

    Attributes
    ----------
    mesh : skfem.MeshTet | skfem.MeshTri
        The original mesh.
    X, T : ndarray (n, d), (m, d + 1)
        Its nodes and elements.
    XT, lo, hi : ndarray (m, d + 1, d), (m, d), (m, d)
        Vertices and bounding boxes of every element.
    tet_face, boundary_face : ndarray (m, d + 1)
        Face index of each local face, and whether it lies on the mesh boundary.
    pair_t1, pair_i1, pair_t2, pair_i2 : ndarray (f,)
        Interior faces: the two elements and the local face index in each.
    local1, local2 : ndarray (f, d)
        Local indices of the shared vertices, in matching order, in each element.
    tet_pair, neighbor : ndarray (m, d + 1)
        Interior face of each local face and the element across it (-1 on the boundary).
    glue_cache : dict
        Interior face -> (state a, state b, glued cell pairs), reused while both states stay.
    """

    def __init__(self, mesh, face_vertices: np.ndarray):
        self.mesh = mesh
        self.X = np.ascontiguousarray(mesh.p.T)
        self.T = np.ascontiguousarray(mesh.t.T)
        k = self.T.shape[1]
        (self.tet_face, self.boundary_face, self.pair_t1, self.pair_i1, self.pair_t2,
         self.pair_i2, self.local2, self.tet_pair, self.neighbor) = face_structure(
            self.T, face_vertices, len(self.X))
        self.local1 = face_vertices[self.pair_i1]
        self.XT = self.X[self.T]
        # the corners one at a time: a reduction over a short middle axis is slow
        self.lo, self.hi = self.XT[:, 0].copy(), self.XT[:, 0].copy()
        for j in range(1, k):
            np.minimum(self.lo, self.XT[:, j], out=self.lo)
            np.maximum(self.hi, self.XT[:, j], out=self.hi)
        self.glue_cache: dict[int, tuple] = {}
        self._hv: dict[int, tuple] = {}
        self._index = None
        self._extent = None
        self._nodes = None

    @property
    def n_tets(self) -> int:
        """Number of original elements."""
        return len(self.T)

    @property
    def nodes(self) -> NodeCollapse:
        """Slot grouping of the uncut mesh (built on first use)."""
        if self._nodes is None:
            self._nodes = NodeCollapse(self.T, len(self.X), self.pair_t1, self.pair_t2,
                                       self.local1, self.local2, self.tet_pair)
        return self._nodes

    @property
    def index(self) -> ElementIndex:
        """Spatial index of the rest elements (built on first use)."""
        if self._index is None:
            self._index = ElementIndex(self.XT)
        return self._index

    #: A box query whose box may hold more than this fraction of the elements scans their
    #: boxes instead of asking (and first building) the spatial index: both give the same
    #: elements in the same order, the scan is then cheaper.
    SCAN_FRACTION = 1 / 16

    def index_for(self, qlo: np.ndarray, qhi: np.ndarray) -> ElementIndex | None:
        """The spatial index for a query of the box ``[qlo, qhi]``, or None where scanning
        every element's box costs about as much (see :meth:`scans`)."""
        return None if self.scans(qlo[None, :], qhi[None, :])[0] else self.index

    def scans(self, qlo: np.ndarray, qhi: np.ndarray) -> np.ndarray:
        """Per box (rows of ``qlo``, ``qhi``), whether its query should scan every element's
        box rather than ask the spatial index, because the box may meet a good share of the
        elements: an over-estimate of that share, from the extent of the box widened by the
        largest element box against the extent of the mesh."""
        if self._extent is None:
            lo, hi = self.X.min(axis=0), self.X.max(axis=0)
            self._extent = lo, hi, (self.hi - self.lo).max(axis=0)
        lo, hi, cell = self._extent
        span = np.minimum(qhi + cell, hi) - np.maximum(qlo - cell, lo)
        share = np.prod(np.clip(span / np.maximum(hi - lo, 1e-300), 0.0, 1.0), axis=1)
        return share > self.SCAN_FRACTION

    def hvert(self, v: int) -> tuple:
        """Exact homogeneous coordinates of original node ``v`` (cached)."""
        h = self._hv.get(v)
        if h is None:
            h = self._hv[v] = homogeneous_from_floats(self.X[v])
        return h
