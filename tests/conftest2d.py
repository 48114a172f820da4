"""Shared helpers for the 2D cutting tests."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

import cutfem
from cutfem.cutting.checks import check_invariants


def square_mesh(n: int = 4, pattern: str = "2tri", perturb: float = 0.0, seed: int = 0):
    """The unit square in n x n squares (nodes at multiples of 1/n)."""
    return cutfem.box_mesh((1.0, 1.0), (n, n), pattern, perturb=perturb, seed=seed)


def embed(mesh) -> cutfem.EmbeddedMesh:
    emb = cutfem.EmbeddedMesh(mesh)
    assert isinstance(emb, cutfem.EmbeddedMesh2D)
    return emb


def soup(*segments) -> tuple[np.ndarray, np.ndarray]:
    """``(points, segments)`` of segments given by their two end points."""
    pts = np.array([p for s in segments for p in s], dtype=float).reshape(-1, 2)
    return pts, np.arange(len(pts)).reshape(-1, 2)


def piece_areas(emb) -> list[Fraction]:
    """Exact material area of every piece, sorted."""
    area = [Fraction(0)] * emb.n_pieces
    for k in range(emb.n_elements):
        area[int(emb.pieces[k])] += emb.material_volume_exact(k)
    return sorted(area)


def mesh_area(emb) -> Fraction:
    top = emb.topology
    return sum((top.exact_volume(t) for t in range(len(top.T))), Fraction(0))


def assert_sound(emb, pieces: int | None = None, total: Fraction | None = None) -> None:
    """Exact invariants, material fractions in (0, 1], exact total area, finite mesh."""
    assert check_invariants(emb) == []
    frac = emb.material_fraction
    assert np.all(frac > 0) and np.all(frac <= 1 + 1e-15)
    assert sum(piece_areas(emb), Fraction(0)) == (mesh_area(emb) if total is None else total)
    assert np.all(np.isfinite(emb.mesh.p))
    if pieces is not None:
        assert emb.n_pieces == pieces


def exact_state(emb):
    """Every exact decision of a cut: the pieces of every cut triangle (vertices, lines,
    coverage), the cells, the copies, the nodes and the exact piece areas."""
    out = {}
    for t in emb.cut_triangles():
        st = emb.state(t)
        out[t] = (tuple((pc.verts, pc.lines, pc.sides) for pc in st.pieces), st.piece_cell,
                  st.cell_material)
    return out, emb.element_parent.tolist(), emb.copy_nodes.tolist(), piece_areas(emb)
