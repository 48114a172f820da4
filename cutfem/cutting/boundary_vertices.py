"""Vertices of the material boundary, in 2D and 3D: keyed by their exact rest point and the
simulation nodes that carry them, with their barycentric embedding in a copy's element.

Used by the material surface (:mod:`cutfem.cutting.material_surface`, triangles in 3D) and the
material boundary (:mod:`cutfem.cutting.boundary2d`, segments in 2D). Keying a vertex by its
carrying nodes keeps the points on the two sides of a cut distinct, so they move apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.polygon import value
from ..geometry.polyhedron import evaluate


@dataclass(kw_only=True)
class EmbeddedVertices:
    """The embedding of a boundary record's vertices in the simulation mesh (the fields are
    keyword-only, after the record's own).

    Attributes
    ----------
    vertex_element, vertex_bary : ndarray (n,), (n, d + 1)
        One embedding of every vertex: ``x = sum_i bary[i] * x[mesh.t[i, element]]``.
    element_nodes : ndarray (n_elements, d + 1)
        Nodes of every element (``mesh.t.T``).
    exact_points : list of (X, Y, W) or (X, Y, Z, W)
        Exact homogeneous rest positions of the vertices.
    """

    vertex_element: np.ndarray
    vertex_bary: np.ndarray
    element_nodes: np.ndarray
    exact_points: list | None = None

    def positions(self, x: np.ndarray) -> np.ndarray:
        """Vertex positions for simulation-node positions ``x`` of shape (n_nodes, d)."""
        x = np.asarray(x, dtype=float)
        nodes = self.element_nodes[self.vertex_element]
        return np.einsum("nk,nkd->nd", self.vertex_bary, x[nodes])


class VertexKeys:
    """Vertex registry: (rest point, carrying nodes) -> index, with barycentric weights.

    Attributes
    ----------
    index : dict
        ``(h, carrying nodes)`` -> vertex index.
    points, elem, bary : list
        Exact homogeneous rest point, copy and barycentric weights of each vertex.
    """

    def __init__(self, emb):
        self.emb = emb
        self.top = emb.topology
        self.k = self.top.dim + 1                     # vertices of an element
        self.value = value if self.top.dim == 2 else evaluate
        self.index: dict = {}
        self.points: list = []
        self.elem: list = []
        self.bary: list = []
        self._planes: dict = {}

    def _element_planes(self, copy: int):
        t = int(self.emb.element_parent[copy])
        got = self._planes.get(t)
        if got is None:
            got = self._planes[t] = self.top.element_planes(t)
        return got

    def weights(self, copy: int, h) -> list[float]:
        """Barycentric weights of ``h`` in the copy's element, each correctly rounded."""
        verts, planes = self._element_planes(copy)
        w = self.k - 1
        return [self.value(planes[i], h) * verts[i][w]
                / (self.value(planes[i], verts[i]) * h[w]) for i in range(self.k)]

    def key(self, copy: int, h):
        """(h, nodes carrying h): the nodes whose weight at h is not zero (exact signs)."""
        _, planes = self._element_planes(copy)
        nodes = self.emb.copy_nodes[copy]
        return (h, tuple(sorted(int(nodes[i]) for i in range(self.k)
                                if self.value(planes[i], h))))

    def get(self, copy: int, h) -> int:
        """Index of the vertex at ``h`` in ``copy`` (registered on first sight)."""
        k = self.key(copy, h)
        idx = self.index.get(k)
        if idx is None:
            idx = self.index[k] = len(self.points)
            self.points.append(h)
            self.elem.append(copy)
            self.bary.append(self.weights(copy, h))
        return idx

    def node_vertices(self, copies: np.ndarray, local: np.ndarray) -> np.ndarray:
        """Vertex indices (m, j) of the mesh nodes at local vertices ``local`` (m, j) of the
        uncut copies ``copies`` (m,), each keyed ``(rest point, (node,))``."""
        nodes = self.emb.copy_nodes[copies[:, None], local]
        uniq, first, inv = np.unique(nodes, return_index=True, return_inverse=True)
        index = np.empty(len(uniq), dtype=np.int64)
        flat_copy = np.repeat(copies, local.shape[1])
        flat_local = local.ravel()
        for u, (node, f) in enumerate(zip(uniq.tolist(), first.tolist(), strict=True)):
            h = self.top.hvert(int(self.emb.node_parent[node]))
            key = (h, (int(node),))
            idx = self.index.get(key)
            if idx is None:
                idx = self.index[key] = len(self.points)
                self.points.append(h)
                self.elem.append(int(flat_copy[f]))
                w = [0.0] * self.k
                w[int(flat_local[f])] = 1.0
                self.bary.append(w)
            index[u] = idx
        return index[inv.reshape(nodes.shape)]

    def cell_bary(self, cells: np.ndarray, elems: np.ndarray) -> np.ndarray:
        """Barycentric coordinates (m, j, d + 1) of the vertices of boundary cells ``cells``
        (m, j) in the copies ``elems`` (m,) that hold them."""
        bary = np.zeros((len(cells), cells.shape[1], self.k))
        for j, (cell, copy) in enumerate(zip(cells.tolist(), elems.tolist(), strict=True)):
            for k, v in enumerate(cell):
                bary[j, k] = (self.bary[v] if self.elem[v] == copy
                              else self.weights(copy, self.points[v]))
        return bary

    def float_points(self) -> np.ndarray:
        """Rest positions (n, d) of the vertices, each coordinate correctly rounded."""
        w = self.k - 1
        return np.array([[h[i] / h[w] for i in range(w)] for h in self.points]).reshape(-1, w)
