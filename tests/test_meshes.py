"""Box mesh generators and the mesh checks of read_mesh."""

import meshio
import numpy as np
import pytest

import cutfem
from cutfem.geometry.exact import orient3d
from cutfem.mesh_input import make_tet_mesh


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


def _plain_grid_tets(size, cells, origin, pattern):
    """The reference generator: cube by cube, tetrahedron by tetrahedron, in Python loops
    (the generator box_mesh had before it was vectorised)."""
    import itertools
    axes = [np.linspace(o, o + s, n + 1) for o, s, n in zip(origin, size, cells, strict=True)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    nx, ny, nz = cells
    five = [(0, 4, 2, 1), (6, 4, 2, 7), (5, 4, 1, 7), (3, 2, 1, 7), (4, 2, 1, 7)]
    mirror = [(4, 0, 6, 5), (2, 0, 6, 3), (1, 0, 5, 3), (7, 6, 5, 3), (0, 6, 5, 3)]
    tets = []
    for i, j, k in itertools.product(range(nx), range(ny), range(nz)):
        c = [((i + dx) * (ny + 1) + j + dy) * (nz + 1) + k + dz
             for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)]
        if pattern == "5tet":
            rows = five if (i + j + k) % 2 == 0 else mirror
            tets.extend([c[a] for a in row] for row in rows)
            continue
        for perm in itertools.permutations(range(3)):
            bits, chain = [0, 0, 0], [c[0]]
            for axis in perm:
                bits[axis] = 1
                chain.append(c[4 * bits[0] + 2 * bits[1] + bits[2]])
            tets.append(chain)
    return make_tet_mesh(pts, np.array(tets), orient=True)


@pytest.mark.parametrize("pattern", ["5tet", "6tet"])
@pytest.mark.parametrize("size,cells,origin", [
    ((1.0, 1.0, 1.0), (1, 1, 1), (0.0, 0.0, 0.0)),
    ((2.0, 1.0, 3.0), (2, 3, 4), (0.0, 0.0, 0.0)),
    ((0.3, 7.0, 1e-3), (5, 1, 3), (-1.0, 0.1, 2.5)),
    ((1.0, 1.0, 1.0), (7, 6, 5), (0.5037, -0.25, 1.0 / 3.0))])
def test_vectorised_grid_is_the_plain_one(pattern, size, cells, origin):
    """The vectorised 5tet/6tet generator, which skips the exact checks (it passes them by
    construction), gives the very arrays of the cube-by-cube loops validated by
    make_tet_mesh(orient=True): same nodes, same elements in the same order and vertex
    order."""
    ref = _plain_grid_tets(size, cells, origin, pattern)
    got = cutfem.box_mesh(size, cells, pattern, origin=origin)
    assert np.array_equal(got.p, ref.p)
    assert got.t.dtype == ref.t.dtype and np.array_equal(got.t, ref.t)


def test_grid_with_flat_cubes_still_checked():
    """Cells too thin for float coordinates make flat tetrahedra: the generator does not
    skip the checks then, and says so."""
    with pytest.raises(cutfem.MeshError, match="flat"):
        cutfem.box_mesh((1e-300, 1.0, 1.0), (4, 1, 1), "6tet", origin=(1.0, 0.0, 0.0))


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
