"""2D meshes in and out: generators, reading with meshio, VTK output, exact state files, errors."""

import meshio
import numpy as np
import pytest
import skfem
from conftest2d import embed, exact_state, piece_areas, soup, square_mesh

import cutfem
from cutfem.cutting.checks import check_invariants
from cutfem.examples import fig1_spiral


@pytest.mark.parametrize("pattern,per_square", [("2tri", 2), ("2tri-alt", 2), ("4tri", 4)])
def test_box_mesh_2d_patterns(pattern, per_square):
    mesh = cutfem.box_mesh((2.0, 0.5), (4, 3), pattern, origin=(1.0, -1.0))
    assert isinstance(mesh, skfem.MeshTri)
    assert mesh.t.shape[1] == per_square * 12
    p = mesh.p.T[mesh.t.T]
    area = 0.5 * ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
                  - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    assert np.all(area > 0) and area.sum() == pytest.approx(1.0)
    assert mesh.p[0].min() == 1.0 and mesh.p[1].max() == -0.5
    perturbed = cutfem.box_mesh((1, 1), (5, 5), pattern, perturb=0.15, seed=2)
    assert cutfem.check_tri_mesh(perturbed.p.T, perturbed.t.T)[1].shape[0] == 25 * per_square


def test_fig1_sheet_has_the_papers_128_triangles():
    mesh, (pts, segs) = fig1_spiral()
    assert mesh.t.shape[1] == 128
    assert len(segs) == 17 * 60
    r = np.linalg.norm(pts - 0.5, axis=1)
    assert r.max() < 0.5                                # the spiral stays inside the sheet


def test_read_a_planar_mesh_file(tmp_path):
    mesh = square_mesh(3, "2tri-alt")
    p3 = np.column_stack([mesh.p.T, np.zeros(mesh.p.shape[1])])
    lines = np.array([[0, 1], [1, 2]])
    path = tmp_path / "plate.vtu"
    meshio.write(path, meshio.Mesh(p3, [("triangle", mesh.t.T), ("line", lines)]))
    back = cutfem.read_mesh(path)
    assert np.array_equal(back.p, mesh.p) and np.array_equal(back.t, mesh.t)
    emb = cutfem.EmbeddedMesh(meshio.read(path))
    assert emb.dim == 2 and emb.n_elements == mesh.t.shape[1]
    p3[0, 2] = 0.25                                     # not planar: not a 2D mesh
    meshio.write(path, meshio.Mesh(p3, [("triangle", mesh.t.T)]))
    with pytest.raises(cutfem.MeshError, match="no tetrahedra"):
        cutfem.read_mesh(path)


def test_vtk_output_has_triangles_and_boundary_lines(tmp_path):
    import pyvista as pv

    emb = embed(square_mesh(4)).cut(soup(((-1, 0.3), (2, 0.6))))
    x = emb.mesh.p.T + [0.0, 0.01]
    vol, lines = emb.save(tmp_path / "cut.vtu", positions=x)
    grid, poly = pv.read(vol), pv.read(lines)
    assert set(grid.celltypes.tolist()) == {pv.CellType.TRIANGLE}
    assert grid.n_cells == emb.n_elements
    assert np.allclose(grid.point_data["displacement"][:, :2], 0.01 * np.array([0, 1]))
    assert np.all(np.asarray(grid.points)[:, 2] == 0)
    b = emb.material_boundary()
    assert poly.n_cells == len(b.segments) and poly.n_lines == len(b.segments)
    assert set(np.unique(poly.cell_data["piece"])) == {0, 1}
    assert poly.cell_data["cut"].sum() == b.segment_cut.sum() > 0
    # a sheet in space: 3D positions
    x3 = np.column_stack([emb.mesh.p.T, 0.1 * emb.mesh.p[0]])
    vol, _ = emb.save(tmp_path / "sheet.vtu", positions=x3)
    assert np.allclose(np.asarray(pv.read(vol).points)[:, 2], 0.1 * emb.mesh.p[0])


def test_state_round_trip_is_exact_and_cutting_resumes(tmp_path):
    mesh = square_mesh(5, "4tri")
    th = np.linspace(0, 2 * np.pi, 31)[:-1]
    ring = np.column_stack([0.5 + 0.3 * np.cos(th), 0.5 + 0.3 * np.sin(th)])
    carved = embed(mesh).carve(cutfem.polyline(ring, closed=True)).cut(
        soup(((0.1, 0.5), (0.7, 0.55))))
    path = tmp_path / "state.json.gz"
    carved.save_state(path)
    back = cutfem.EmbeddedMesh.load_state(path)
    assert isinstance(back, cutfem.EmbeddedMesh2D)
    assert exact_state(back) == exact_state(carved)
    assert np.array_equal(back.node_origin, carved.node_origin)
    more = soup(((0.5, -1), (0.5, 2)))
    assert exact_state(back.cut(more)) == exact_state(carved.cut(more))
    assert check_invariants(back.cut(more)) == []


def test_bad_2d_input_raises_cutfem_errors():
    emb = embed(square_mesh(2))
    bad = [((np.array([[0, 0], [1, np.nan]]), np.array([[0, 1]])), "non-finite"),
           ((np.array([[0, 0], [1, 1]]), np.array([[0, 2]])), "out of range"),
           ((np.array([[0, 0], [0, 0]]), np.array([[0, 1]])), "zero length"),
           ((np.zeros((2, 3)), np.array([[0, 1]])), r"shape \(n, 2\)"),
           ((np.zeros((2, 2)), np.zeros((0, 2), int)), "no segments")]
    for cut, pattern in bad:
        with pytest.raises(cutfem.SurfaceError, match=pattern):
            emb.cut(cut)
    with pytest.raises(cutfem.SurfaceError, match="not closed"):
        emb.carve(soup(((0, 0), (1, 0)), ((1, 0), (1, 1))))
    with pytest.raises(cutfem.SurfaceError, match="no material"):
        emb.carve(cutfem.polyline(np.array([[3, 3], [4, 3], [4, 4]]), closed=True))
    with pytest.raises(cutfem.CutError, match="shape"):
        emb.cut(soup(((0, 0), (1, 1))), positions=np.zeros((3, 2)))
    with pytest.raises(cutfem.CutError, match="flat"):
        emb.cut(soup(((0, 0), (1, 1))), positions=np.zeros((emb.n_nodes, 2)))
    with pytest.raises(cutfem.MeshError, match="clockwise"):
        cutfem.EmbeddedMesh((np.array([[0, 0], [1, 0], [0, 1.0]]), np.array([[0, 2, 1]])))
    with pytest.raises(cutfem.MeshError, match="flat"):
        cutfem.EmbeddedMesh((np.array([[0, 0], [1, 0], [2, 0.0]]), np.array([[0, 1, 2]])))
    assert piece_areas(emb) == piece_areas(embed(square_mesh(2)))     # emb is unchanged
