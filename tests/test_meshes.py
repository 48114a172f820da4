"""Box mesh generators and the mesh checks of read_mesh."""

import meshio
import numpy as np
import pytest

import cutfem
from cutfem.geometry.exact import orient3d


@pytest.mark.parametrize("pattern,per_cube", [("5tet", 5), ("6tet", 6), ("bcc", None)])
def test_box_mesh_fills_box_conformingly(pattern, per_cube):
    m = cutfem.box_mesh((2.0, 1.0, 3.0), (2, 3, 4), pattern)
    p, t = m.p.T, m.t.T
    if per_cube:
        assert len(t) == per_cube * 24
    assert np.all(orient3d(p[t[:, 0]], p[t[:, 1]], p[t[:, 2]], p[t[:, 3]]) > 0)
    vol = np.einsum("ij,ij->i", np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]),
                    p[t[:, 3]] - p[t[:, 0]]) / 6
    assert vol.sum() == pytest.approx(6.0, rel=1e-13)
    faces = np.sort(t[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]].reshape(-1, 3), axis=1)
    _, counts = np.unique(faces, axis=0, return_counts=True)
    assert counts.max() == 2                      # conforming: no face used three times
    bnd = faces[np.isin(np.arange(len(faces)), np.flatnonzero(counts == 1))]
    assert len(bnd) > 0


def test_perturbed_mesh_stays_valid_and_boxed():
    m = cutfem.box_mesh((1, 1, 1), (4, 4, 4), "6tet", perturb=0.15, seed=3)
    assert m.p.min() == 0.0 and m.p.max() == 1.0


def _write(tmp_path, points, cells, name="m.vtu"):
    path = tmp_path / name
    meshio.write(path, meshio.Mesh(points, cells))
    return path


def test_read_mesh_roundtrip(tmp_path):
    m = cutfem.box_mesh(cells=(2, 2, 2))
    path = _write(tmp_path, m.p.T, [("tetra", m.t.T), ("triangle", m.facets[:, :3].T)])
    r = cutfem.read_mesh(path)
    assert r.t.shape == m.t.shape


@pytest.mark.parametrize("mutate,message", [
    (lambda p, t: (np.where(np.arange(p.size).reshape(p.shape) == 4, np.nan, p), t),
     "node 1 has a non-finite"),
    (lambda p, t: (p, t[:, [0, 1, 3, 2]]), "tetrahedron 0 is inverted"),
    (lambda p, t: (np.vstack([p, [[5.0, 5.0, 5.0]]]), t), "is not used"),
])
def test_read_mesh_rejects_bad_meshes(tmp_path, mutate, message):
    m = cutfem.box_mesh()
    p, t = mutate(m.p.T.copy(), m.t.T.copy())
    path = _write(tmp_path, p, [("tetra", t)])
    with pytest.raises(cutfem.MeshError, match=message):
        cutfem.read_mesh(path)


def test_flat_tetrahedron_is_reported():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.0]])
    with pytest.raises(cutfem.MeshError, match="tetrahedron 0 is flat"):
        cutfem.EmbeddedMesh((p, [[0, 1, 2, 3]]))


def test_non_tet_cells_and_garbage_files(tmp_path):
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0],
                  [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1.0]])
    path = _write(tmp_path, p, [("hexahedron", np.arange(8)[None])])
    with pytest.raises(cutfem.MeshError, match="hexahedron"):
        cutfem.read_mesh(path)
    bad = tmp_path / "broken.vtu"
    bad.write_text("<VTKFile> this is not a mesh")
    with pytest.raises(cutfem.MeshError, match="broken.vtu"):
        cutfem.read_mesh(bad)
    with pytest.raises(cutfem.MeshError, match="no such mesh file"):
        cutfem.read_mesh(tmp_path / "missing.msh")
    trunc = tmp_path / "trunc.vtu"
    m = cutfem.box_mesh()
    full = _write(tmp_path, m.p.T, [("tetra", m.t.T)], name="full.vtu").read_bytes()
    trunc.write_bytes(full[: len(full) // 2])
    with pytest.raises(cutfem.MeshError, match="trunc.vtu"):
        cutfem.read_mesh(trunc)


def test_wrong_shapes_and_indices():
    with pytest.raises(cutfem.MeshError, match="shape"):
        cutfem.EmbeddedMesh((np.zeros((4, 2)), [[0, 1, 2, 3]]))
    with pytest.raises(cutfem.MeshError, match="out of range"):
        cutfem.EmbeddedMesh((np.eye(3).tolist() + [[0, 0, 0]], [[0, 1, 2, 7]]))
