"""The exact cutting core: piece counts, exact volumes, closed surfaces, face agreement."""

from fractions import Fraction

import numpy as np
import pytest
from conftest import merge, octahedron, square

import cutfem
from cutfem.cutting.checks import check_invariants
from cutfem.geometry.exact import float_to_fraction

MESHES = {
    "5tet": lambda: cutfem.box_mesh((1, 1, 1), (3, 3, 3), "5tet"),
    "6tet": lambda: cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet"),
    "bcc": lambda: cutfem.box_mesh((1, 1, 1), (2, 2, 2), "bcc"),
    "perturbed": lambda: cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet", perturb=0.15, seed=1),
}


def piece_volumes_exact(emb):
    vols = [Fraction(0)] * emb.n_pieces
    for k in range(emb.n_elements):
        vols[emb.pieces[k]] += emb.material_volume_exact(k)
    return sorted(vols)


def slab_volumes(cuts):
    lengths = []
    for xs in cuts:
        b = [Fraction(0)] + sorted(float_to_fraction(x) for x in xs) + [Fraction(1)]
        lengths.append([b[i + 1] - b[i] for i in range(len(b) - 1)])
    return sorted(a * b * c for a in lengths[0] for b in lengths[1] for c in lengths[2])


@pytest.mark.parametrize("name", list(MESHES))
def test_axis_planes_give_exact_slabs(name):
    cuts = ([0.31, 0.62], [0.5], [0.27, 0.45, 0.77])
    surf = merge(*[square(axis, x) for axis, xs in enumerate(cuts) for x in xs])
    emb = cutfem.EmbeddedMesh(MESHES[name]()).cut(surf)
    assert emb.n_pieces == 3 * 2 * 4
    assert piece_volumes_exact(emb) == slab_volumes(cuts)
    assert check_invariants(emb) == []


def test_planes_through_mesh_nodes_and_faces():
    # x = 1/3 holds mesh nodes and faces of the 3x3x3 grid: a cut along existing faces
    cuts = ([1 / 3, 0.5], [2 / 3], [0.25])
    surf = merge(*[square(axis, x) for axis, xs in enumerate(cuts) for x in xs])
    emb = cutfem.EmbeddedMesh(MESHES["6tet"]()).cut(surf)
    assert emb.n_pieces == 3 * 2 * 2
    assert piece_volumes_exact(emb) == slab_volumes(cuts)
    assert check_invariants(emb) == []


def test_fig4_sticks():
    """Paper Fig. 4: 32 planes slice a 320-element mesh into 289 sticks."""
    mesh = cutfem.box_mesh((1, 1, 1), (4, 4, 4), "5tet")
    assert mesh.t.shape[1] == 320
    xs = (np.arange(16) + 0.5) / 16 + 0.013
    surf = merge(*[square(0, x) for x in xs], *[square(1, y) for y in xs - 0.027])
    emb = cutfem.EmbeddedMesh(mesh).cut(surf)
    assert emb.n_pieces == 289
    assert sum(piece_volumes_exact(emb)) == 1
    assert emb.n_elements > 5000


def test_octahedron_inside_one_tetrahedron():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    # dyadic centre and radius: the octahedron's vertices are exact, so is its volume
    emb = cutfem.EmbeddedMesh((p, [[0, 1, 2, 3]])).cut(octahedron([0.25, 0.25, 0.25], 0.125))
    assert emb.n_pieces == 2
    assert emb.n_elements == 2
    inner = int(np.argmin(emb.material_volume))
    assert emb.material_volume_exact(inner) == Fraction(4, 3) * Fraction(1, 8) ** 3
    # the inner piece touches no node or face of the tetrahedron: its own nodes, and its
    # material surface is the octahedron alone
    assert not set(emb.copy_nodes[inner]) & set(emb.copy_nodes[1 - inner])
    s = emb.material_surface()
    inner_area = s.area() - (1.5 + np.sqrt(3) / 2)
    oct_area = 8 * np.sqrt(3) / 4 * (0.125 * np.sqrt(2)) ** 2
    assert inner_area == pytest.approx(2 * oct_area, rel=1e-12)   # both sides of the shell
    assert check_invariants(emb) == []


def test_partial_cut_resolves_but_does_not_separate():
    mesh = cutfem.box_mesh((1, 1, 1), (3, 3, 3), "6tet")
    # a square that stops inside the mesh at x in [0.2, 0.55]
    p = np.array([[0.2, -1, 0.4], [0.55, -1, 0.4], [0.55, 2, 0.4], [0.2, 2, 0.4]])
    emb = cutfem.EmbeddedMesh(mesh).cut((p, [[0, 1, 2], [0, 2, 3]]))
    assert emb.n_pieces == 1
    assert len(emb.cut_tetrahedra()) > 0
    s = emb.material_surface()
    assert s.area() == pytest.approx(6 + 2 * 0.35, rel=1e-12)
    assert check_invariants(emb) == []


def _summary(emb):
    return emb.n_pieces, piece_volumes_exact(emb), round(emb.material_surface().area(), 12)


def test_order_of_triangles_does_not_matter():
    mesh = MESHES["perturbed"]()
    surf = merge(square(0, 0.41), square(1, 0.37), octahedron([0.5, 0.5, 0.5], 0.3),
                 (np.array([[0.1, 0.1, 0.1], [0.9, 0.2, 0.8], [0.3, 0.9, 0.6]]), [[0, 1, 2]]))
    ref = _summary(cutfem.EmbeddedMesh(mesh).cut(surf))
    rng = np.random.default_rng(0)
    for _ in range(2):
        perm = rng.permutation(len(surf[1]))
        got = _summary(cutfem.EmbeddedMesh(mesh).cut((surf[0], surf[1][perm])))
        assert got == ref


DEGENERATE = {
    "through a vertex": (np.array([[1 / 3, 1 / 3, 1 / 3], [2, -1, 0.2], [-1, 2, 0.9]]),
                         [[0, 1, 2]]),
    "along an edge": (np.array([[0, 0, 0], [1, 1, 1], [1, 0, 0.5]]) * 3 - 1, [[0, 1, 2]]),
    "in a face plane": square(0, 1 / 3),
    "identical triangles": merge(square(2, 0.4), square(2, 0.4)),
    "four cuts through one point": merge(*[
        (np.array([[0.5, 0.5, 0.5], [0.5 + 2 * np.cos(a), 0.5 + 2 * np.sin(a), -1],
                   [0.5 + 2 * np.cos(a), 0.5 + 2 * np.sin(a), 2]]), [[0, 1, 2]])
        for a in (0.1, 1.7, 3.3, 4.9)]),
}


@pytest.mark.parametrize("name", list(DEGENERATE))
def test_degenerate_contact_is_handled(name):
    emb = cutfem.EmbeddedMesh(MESHES["6tet"]()).cut(DEGENERATE[name])
    assert check_invariants(emb) == []
    assert sum(piece_volumes_exact(emb)) == 1


def test_save_writes_files_paraview_reads(tmp_path):
    import pyvista as pv

    emb = cutfem.EmbeddedMesh(MESHES["5tet"]()).cut(square(0, 0.4))
    vol, surf = emb.save(tmp_path / "cut.vtu")
    g = pv.read(vol)
    assert g.n_cells == emb.n_elements
    for name in ("piece", "parent", "material_fraction"):
        assert name in g.cell_data
    assert np.array_equal(g.cell_data["piece"], emb.pieces)
    s = pv.read(surf)
    assert s.n_cells == len(emb.material_surface().triangles)
    assert s.n_open_edges == 0
