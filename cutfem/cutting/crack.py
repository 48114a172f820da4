"""The crack surface that fracture grows, element by element, as one connected surface.

A crack is built in the rest configuration of the original mesh (it is a material surface: the
same material points stay on it however the body deforms). Every cracked tetrahedron holds one
planar-as-possible polygon that splits its four vertices into two groups: a triangle (one
vertex against three) or a quadrilateral (two against two). The polygon's vertices lie on the
tetrahedron's edges, **one crack vertex per mesh edge**, shared by every tetrahedron around that
edge. A tetrahedron next to a cracked one takes the crossing pattern of their common face from it
(the same edges crossed, at the same vertices), so two cracked neighbours always share the crack
edge on their common face: the crack is one connected surface without gaps, and its free edges
(the *front*) lie on faces between cracked and uncracked tetrahedra or on the boundary.

Choosing a tetrahedron's polygon (:meth:`CrackSurface.plan`): an ideal plane (a point and a
normal) is given; where the tetrahedron already has crack vertices on faces it must follow, the
plane is turned to pass through them (through a front segment it keeps the normal's component
perpendicular to the segment). Of the seven vertex splits of the tetrahedron, the one that agrees
with every cracked neighbour and puts the fewest vertices (weighted by their distance) on the
wrong side of the plane is taken; new crack vertices are where the plane crosses the split's
edges, kept at least a tenth of the edge from its ends.

Separation. A crack vertex is a float point next to its edge, not on it (a point on a segment
between two float points is rarely representable). One that rounded to inside the tetrahedron
would leave a sliver of it next to the edge uncut, and the crack would not open there: so a new
crack vertex is moved by a few units in the last place until it lies strictly outside both faces
of the tetrahedron through its edge (decided exactly). A tetrahedron that a shared vertex still
leaves whole is cut again with a *ring* around its polygon (a band of width ``ring`` times the
polygon's radius, outside it): polygon and ring reach past every face by far more than any
rounding. Where a polygon or ring pokes into a neighbour it is a cut that ends inside that
tetrahedron, which separates nothing. Everything the cutter then does with these triangles is
exact, as for any cut; the rounding of shared vertices can still leave exact slivers of
material (volume fractions of 1e-50 and below) next to a crack vertex, which the finite-element
side treats as such (:data:`cutfem.fem.fracture.SLIVER`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import CutError
from ..geometry.exact import orient3d
from .blade import nondegenerate_triangles

#: The seven ways to split a tetrahedron's vertices 0..3 in two (vertex 0 always in group 0).
SPLITS = ((0, 1, 1, 1), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1),
          (0, 0, 1, 1), (0, 1, 0, 1), (0, 1, 1, 0))

#: Crack vertices are kept at least this fraction of an edge from its end points.
EDGE_MARGIN = 0.1

#: A tetrahedron is not cracked when every split it may take leaves vertices on the wrong side of
#: the ideal plane by more than this fraction of its largest vertex distance from the plane
#: (the plane misses it, or passes it only near a corner): forcing a polygon there would add a
#: sheet beside the crack instead of extending it.
MAX_MISFIT = 0.25

#: Default width of the ring around each polygon, relative to the polygon's radius.
RING = 1e-3


def crossed_edges(split) -> list[tuple[int, int]]:
    """Local edges ``(i, j)``, ``i < j``, whose end points lie in different groups."""
    return [(i, j) for i in range(4) for j in range(i + 1, 4) if split[i] != split[j]]


def polygon_cycle(split) -> list[tuple[int, int]]:
    """The crossed local edges in order around the polygon."""
    ones = [i for i in range(4) if split[i]]
    zeros = [i for i in range(4) if not split[i]]
    if len(ones) == 1 or len(zeros) == 1:
        a = ones[0] if len(ones) == 1 else zeros[0]
        b, c, d = (i for i in range(4) if i != a)
        return [(a, b), (a, c), (a, d)]
    (a, b), (c, d) = zeros, ones
    return [(a, c), (a, d), (b, d), (b, c)]


@dataclass
class CrackCell:
    """The crack in one tetrahedron.

    Attributes
    ----------
    tet : int
        Original tetrahedron.
    split : tuple of 4 ints
        Group (0 or 1) of each local vertex.
    vertices : list of int
        Crack vertices around the polygon (indices into :attr:`CrackSurface.points`).
    normal : ndarray (3,)
        Unit normal of the ideal plane the polygon was fitted to.
    ring : ndarray (m, 3)
        The ring's outer points, one per polygon vertex.
    """

    tet: int
    split: tuple
    vertices: list
    normal: np.ndarray
    ring: np.ndarray = field(repr=False)
    #: Planned, not yet committed: ``((a, b), point)`` of each new crack vertex; the planned
    #: ``vertices`` refer to them as ``-1, -2, ...``.
    new_points: list = field(default_factory=list, repr=False)


class CrackSurface:
    """A crack grown tetrahedron by tetrahedron in the rest mesh ``mesh``.

    Parameters
    ----------
    mesh : skfem.MeshTet
        The original (uncut) mesh, ``EmbeddedMesh.base_mesh``.
    ring : float
        Width of the ring around each polygon relative to the polygon's radius (> 0).
    """

    def __init__(self, mesh, ring: float = RING):
        if not ring > 0:
            raise CutError(f"crack ring width must be > 0, got {ring}")
        self.mesh = mesh
        self.ring = float(ring)
        self.X = np.ascontiguousarray(mesh.p.T, dtype=float)
        self.T = np.ascontiguousarray(mesh.t.T, dtype=np.int64)
        self.neighbors = face_neighbors(mesh)
        self._node_tets = _node_tets(self.T, len(self.X))
        self.points: list[np.ndarray] = []
        self.edge_vertex: dict[tuple[int, int], int] = {}
        self.cells: dict[int, CrackCell] = {}
        #: Uncracked tetrahedra with crack vertices on their edges (the crack's front), each
        #: with those vertices.
        self.touching: dict[int, set[int]] = {}

    # ------------------------------------------------------------------ topology
    def neighbor(self, t: int, i: int) -> int:
        """The tetrahedron across the face of ``t`` opposite its local vertex ``i`` (-1: none)."""
        return int(self.neighbors[t, i])

    def face_crossing(self, t: int, nodes) -> set[tuple[int, int]]:
        """Crossed edges (global node pairs, sorted) of cracked ``t`` among ``nodes``."""
        cell = self.cells[t]
        g = self.T[t]
        out = set()
        for i, j in crossed_edges(cell.split):
            a, b = int(g[i]), int(g[j])
            if a in nodes and b in nodes:
                out.add((min(a, b), max(a, b)))
        return out

    def front(self) -> list[tuple[int, int, int]]:
        """Front faces ``(cracked tet, local face, uncracked neighbour)``: faces the crack
        crosses with an uncracked tetrahedron on the other side."""
        out = []
        for t, cell in self.cells.items():
            for i in range(4):
                face = [v for k, v in enumerate(cell.split) if k != i]
                if len(set(face)) < 2:
                    continue                      # the crack does not cross this face
                n = self.neighbor(t, i)
                if n >= 0 and n not in self.cells:
                    out.append((t, i, n))
        return out

    def next_to_crack(self, t: int) -> bool:
        """Whether ``t`` is cracked or shares a node with a cracked tetrahedron."""
        if t in self.cells:
            return True
        indptr, idx = self._node_tets
        return any(int(k) in self.cells for v in self.T[t].tolist()
                   for k in idx[indptr[v]:indptr[v + 1]])

    def edge_tets(self, a: int, b: int) -> np.ndarray:
        """Tetrahedra around the mesh edge between nodes ``a`` and ``b``."""
        indptr, idx = self._node_tets
        return np.intersect1d(idx[indptr[a]:indptr[a + 1]], idx[indptr[b]:indptr[b + 1]],
                              assume_unique=True)

    def front_map(self) -> dict[int, list[tuple[int, int]]]:
        """Every uncracked tetrahedron across a front face, with the front faces
        ``(cracked tet, local face)`` it lies across."""
        out: dict[int, list] = {}
        for t, i, n in self.front():
            out.setdefault(n, []).append((t, i))
        return out

    def front_segment(self, t: int, i: int) -> tuple[int, int]:
        """The two crack vertices of cracked ``t`` on its face opposite local vertex ``i``."""
        g = self.T[t]
        on = [self.edge_vertex[tuple(sorted((int(g[a]), int(g[b]))))]
              for a, b in crossed_edges(self.cells[t].split) if i not in (a, b)]
        return on[0], on[1]

    # ------------------------------------------------------------------ growth
    def plan(self, t: int, normal, point=None, follow: bool = True) -> CrackCell | None:
        """The polygon that would crack ``t`` (nothing is changed); None when ``t`` is cracked
        already or no split agrees with its cracked neighbours.

        Parameters
        ----------
        t : int
            Original tetrahedron.
        normal : (3,)
            Normal of the ideal crack plane (rest configuration).
        point : (3,), optional
            A point of the ideal plane (default: the centroid of ``t``).
        follow : bool
            Turn the plane through the crack vertices ``t`` must share with cracked neighbours
            (True), or keep it as given (False: a prescribed plane, for an initial crack).
        """
        t = int(t)
        if t in self.cells:
            return None
        n = _unit(normal)
        g = [int(v) for v in self.T[t]]
        Xt = self.X[g]
        required = self._required(t, g)
        shared = sorted({self.edge_vertex[e] for faces in required.values() for e in faces})
        if not shared:
            shared = sorted(self.touching.get(t, ()))      # joins the crack where it touches
        c, n = self._ideal_plane(Xt, n, point, [self.points[v] for v in shared] if follow else [])
        s = (Xt - c) @ n
        split, misfit = self._best_split(g, s, required)
        if split is None or misfit > MAX_MISFIT * float(np.abs(s).max()):
            return None                  # the plane misses it: leave it to a neighbour
        verts, new_pts = [], []
        for i, j in polygon_cycle(split):
            a, b = (g[i], g[j]) if g[i] < g[j] else (g[j], g[i])
            v = self.edge_vertex.get((a, b))
            if v is None:
                sa, sb = s[g.index(a)], s[g.index(b)]
                lam = 0.5 if sa == sb else sa / (sa - sb)
                lam = min(max(lam, EDGE_MARGIN), 1.0 - EDGE_MARGIN)
                p = self.X[a] + lam * (self.X[b] - self.X[a])
                new_pts.append(((a, b), outside_wedge(p, Xt, i, j)))
                v = -len(new_pts)                  # provisional until committed
            verts.append(v)
        return CrackCell(tet=t, split=split, vertices=verts, normal=n, ring=np.zeros((0, 3)),
                         new_points=new_pts)

    def commit(self, cell: CrackCell) -> CrackCell:
        """Add a planned polygon to the crack (creates its new crack vertices and its ring)."""
        if cell.tet in self.cells:
            raise CutError(f"tetrahedron {cell.tet} is cracked already")
        ids, new_edges = [], list(cell.new_points)
        for (a, b), p in cell.new_points:
            if (a, b) in self.edge_vertex:
                raise CutError(f"edge {(a, b)} has a crack vertex already (plan is stale)")
            self.edge_vertex[(a, b)] = len(self.points)
            self.points.append(np.asarray(p, float))
            ids.append(len(self.points) - 1)
        cell.vertices = [ids[-v - 1] if v < 0 else v for v in cell.vertices]
        cell.new_points = []
        self.touching.pop(cell.tet, None)
        for v, (a, b) in zip(ids, (e for e, _ in new_edges), strict=True):
            for t in self.edge_tets(a, b).tolist():
                if t != cell.tet and t not in self.cells:
                    self.touching.setdefault(t, set()).add(v)
        P = np.array([self.points[v] for v in cell.vertices])
        cell.ring = P + self.ring * (P - P.mean(axis=0))
        self.cells[cell.tet] = cell
        return cell

    def crack(self, t: int, normal, point=None, follow: bool = True) -> CrackCell | None:
        """:meth:`plan` and :meth:`commit` in one call."""
        cell = self.plan(t, normal, point, follow)
        return None if cell is None else self.commit(cell)

    def _required(self, t: int, g: list[int]) -> dict[int, set]:
        """Per face of ``t`` with a cracked neighbour: the crossed edges it must have there."""
        out = {}
        for i in range(4):
            nb = self.neighbor(t, i)
            if nb >= 0 and nb in self.cells:
                out[i] = self.face_crossing(nb, {g[k] for k in range(4) if k != i})
        return out

    @staticmethod
    def _ideal_plane(Xt, n, point, shared: list) -> tuple[np.ndarray, np.ndarray]:
        if not shared:
            c = Xt.mean(axis=0) if point is None else np.asarray(point, float)
            return c, n
        S = np.array(shared)
        c = S.mean(axis=0)
        if len(S) == 2:
            d = _unit(S[1] - S[0])
            m = n - (n @ d) * d
            if np.linalg.norm(m) < 1e-8:          # normal along the segment: any plane through it
                m = np.cross(d, np.eye(3)[int(np.argmin(np.abs(d)))])
            return c, _unit(m)
        if len(S) >= 3:
            m = np.linalg.svd(S - c)[2][-1]
            return c, _unit(m if m @ n >= 0 else -m)
        return c, n

    @staticmethod
    def _best_split(g, s, required) -> tuple | None:
        best, best_cost = None, np.inf
        for split in SPLITS:
            crossed = {(min(g[i], g[j]), max(g[i], g[j])) for i, j in crossed_edges(split)}
            if any({e for e in crossed if f_face_has(e, g, i)} != need
                   for i, need in required.items()):
                continue
            sign = np.where(np.array(split) == 1, 1.0, -1.0)
            cost = min(np.maximum(0.0, -sign * s).sum(), np.maximum(0.0, sign * s).sum())
            if cost < best_cost:
                best, best_cost = split, cost
        return best, best_cost

    # ------------------------------------------------------------------ output
    def polygon_triangles(self, cells) -> tuple[np.ndarray, np.ndarray]:
        """The polygons of ``cells`` as triangles (a fan of each), over shared crack vertices."""
        return self._triangles(cells, ring=False)

    def ring_triangles(self, cells) -> tuple[np.ndarray, np.ndarray]:
        """The rings of ``cells``: two triangles per polygon edge, from the edge outward."""
        return self._triangles(cells, ring=True)

    def _triangles(self, cells, ring: bool) -> tuple[np.ndarray, np.ndarray]:
        pts, tris = [], []
        for cell in cells:
            P = np.array([self.points[v] for v in cell.vertices])
            m, base = len(P), len(pts)
            pts.extend(P)
            if not ring:
                tris.extend((base, base + k, base + k + 1) for k in range(1, m - 1))
                continue
            pts.extend(cell.ring)
            for k in range(m):
                a, b = base + k, base + (k + 1) % m
                tris += [(a, b, m + b), (a, m + b, m + a)]
        if not tris:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
        return nondegenerate_triangles(np.array(pts), np.array(tris, dtype=np.int64))

    def copy(self) -> CrackSurface:
        """An independent copy (for a trial extension that may be discarded)."""
        out = CrackSurface.__new__(CrackSurface)
        out.__dict__.update(self.__dict__)
        out.points = list(self.points)
        out.edge_vertex = dict(self.edge_vertex)
        out.cells = dict(self.cells)
        out.touching = {t: set(v) for t, v in self.touching.items()}
        return out

    def surface(self) -> tuple[np.ndarray, np.ndarray]:
        """The crack surface without rings: ``(points, triangles)`` over :attr:`points`."""
        tris = []
        for cell in self.cells.values():
            v = cell.vertices
            tris.extend((v[0], v[k], v[k + 1]) for k in range(1, len(v) - 1))
        pts = np.array(self.points) if self.points else np.zeros((0, 3))
        return pts, np.array(tris, dtype=np.int64).reshape(-1, 3)

    def polygon_area(self, cell: CrackCell) -> float:
        """Rest area of a cell's polygon (without its ring)."""
        P = np.array([self.points[v] for v in cell.vertices])
        return float(sum(np.linalg.norm(np.cross(P[k] - P[0], P[k + 1] - P[0]))
                         for k in range(1, len(P) - 1)) / 2)


def outside_wedge(p: np.ndarray, Xt: np.ndarray, i: int, j: int) -> np.ndarray:
    """``p`` (a float point next to edge ``ij`` of the tetrahedron ``Xt``) moved, if needed, by
    a few units in the last place so that it lies strictly outside both faces of the
    tetrahedron through that edge (decided exactly).

    The point on the edge itself is rarely representable; one that rounds to inside would leave
    a sliver of the tetrahedron next to the edge uncut, and the crack would not open there.
    """
    k, m = (v for v in range(4) if v not in (i, j))
    a, b, c, d = Xt[i], Xt[j], Xt[k], Xt[m]
    inward = []
    for c_, d_ in ((c, d), (d, c)):                 # face (a, b, c_) with d_ on its inside
        nrm = np.cross(b - a, c_ - a)
        inward.append(nrm if nrm @ (d_ - a) > 0 else -nrm)
    out = -(inward[0] / np.linalg.norm(inward[0]) + inward[1] / np.linalg.norm(inward[1]))
    out /= np.linalg.norm(out)
    scale = float(np.abs(Xt).max()) + float(np.linalg.norm(b - a))
    step = 4 * np.finfo(float).eps * scale
    q = p
    for _ in range(200):
        if (orient3d(a, b, c, q)[0] == -orient3d(a, b, c, d)[0]
                and orient3d(a, b, d, q)[0] == -orient3d(a, b, d, c)[0]):
            return q
        q = p + step * out
        step *= 2.0
    raise CutError("could not place a crack vertex outside its tetrahedron")  # pragma: no cover


def f_face_has(edge, g, i) -> bool:
    """Whether the global edge lies on the face of tetrahedron ``g`` opposite local vertex
    ``i``."""
    return g[i] not in edge


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    nv = float(np.linalg.norm(v))
    if not (nv > 0 and np.isfinite(nv)):
        raise CutError(f"crack normal must be a finite non-zero vector, got {v.tolist()}")
    return v / nv


def _node_tets(T: np.ndarray, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR ``(indptr, tets)`` of the tetrahedra at every node."""
    nodes = T.ravel()
    order = np.argsort(nodes, kind="stable")
    indptr = np.zeros(n_nodes + 1, dtype=np.int64)
    np.cumsum(np.bincount(nodes, minlength=n_nodes), out=indptr[1:])
    return indptr, (order // 4).astype(np.int64)


def face_neighbors(mesh) -> np.ndarray:
    """``(m, 4)`` array: the tetrahedron across the face opposite each local vertex, -1 on the
    boundary (from the mesh's facet tables ``t2f`` and ``f2t``)."""
    t = np.asarray(mesh.t)
    t2f, f2t, facets = np.asarray(mesh.t2f), np.asarray(mesh.f2t), np.asarray(mesh.facets)
    m = t.shape[1]
    out = -np.ones((m, 4), dtype=np.int64)
    tets = np.arange(m)
    for k in range(t2f.shape[0]):
        f = t2f[k]
        nodes = facets[:, f]                                        # (3, m)
        opposite = np.argmax(~np.any(t[:, None, :] == nodes[None, :, :], axis=1), axis=0)
        pair = f2t[:, f]                                            # (2, m)
        other = np.where(pair[0] == tets, pair[1], pair[0])
        out[tets, opposite] = other
    return out


__all__ = ["CrackCell", "CrackSurface", "EDGE_MARGIN", "RING", "SPLITS", "crossed_edges",
           "face_neighbors", "polygon_cycle"]
