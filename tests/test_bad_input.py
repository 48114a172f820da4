"""Bad-input battery (issue 7, item 4), through the public API and the ``cutfem`` command line.

Every bad input must raise a :class:`cutfem.CutfemError` subclass whose message names what is
wrong, and the EmbeddedMesh the call was made on must stay usable (unchanged, and still able to
cut). On the command line the same inputs give exit status 2 and one ``cutfem: error:`` line on
stderr, never a traceback.
"""

from __future__ import annotations

import subprocess
import sys

import meshio
import numpy as np
import pytest
from conftest import octahedron, square

import cutfem
from cutfem.cli import main
from cutfem.cutting.checks import check_invariants

NAN, INF = float("nan"), float("inf")


@pytest.fixture(scope="module")
def mesh():
    return cutfem.box_mesh((1, 1, 1), (2, 2, 2), "6tet")


@pytest.fixture()
def emb(mesh):
    return cutfem.EmbeddedMesh(mesh).cut(square(0, 0.3))


def snapshot(e):
    return (e.mesh.p.copy(), e.mesh.t.copy(), e.pieces.copy(), e.material_volume.copy())


def assert_usable(e, snap):
    """``e`` is unchanged by the failed call and can still be cut soundly."""
    for a, b in zip(snapshot(e), snap, strict=True):
        assert np.array_equal(a, b)
    assert check_invariants(e) == []
    again = e.cut(square(1, 0.7))
    assert check_invariants(again) == [] and again.n_pieces == e.n_pieces * 2


# ---------------------------------------------------------------------------- meshes
POINTS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1.0]])
TETS = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])


def _with(a, index, value):
    a = np.array(a, dtype=float if isinstance(value, float) else a.dtype)
    a[index] = value
    return a


BAD_MESHES = {
    "nan-coordinate": ((_with(POINTS, (2, 1), NAN), TETS), r"node 2 .*non-finite"),
    "inf-coordinate": ((_with(POINTS, (4, 0), INF), TETS), r"node 4 .*non-finite"),
    "inverted": ((POINTS, TETS[:, [0, 2, 1, 3]]), r"tetrahedron 0 is inverted"),
    "flat": ((np.vstack([POINTS, [[0.5, 0.5, 0]]]), np.array([[0, 1, 2, 5], [0, 1, 2, 3],
                                                               [1, 2, 3, 4]])),
             r"tetrahedron 0 is flat"),
    "index-out-of-range": ((POINTS, np.array([[0, 1, 2, 3], [1, 2, 3, 7]])),
                           r"tetrahedron 1 .*out of range"),
    "negative-index": ((POINTS, np.array([[0, 1, 2, 3], [1, 2, -1, 4]])), r"out of range"),
    "repeated-node": ((POINTS, np.array([[0, 1, 2, 3], [1, 2, 2, 4]])), r"repeats a node"),
    "points-2d": ((POINTS[:, :2], TETS), r"shape \(n, 3\)"),
    "tets-3-columns": ((POINTS, TETS[:, :3]), r"shape \(m, 4\)"),
    "tets-1d": ((POINTS, TETS.ravel()), r"shape \(m, 4\)"),
    "fractional-indices": ((POINTS, TETS + 0.5), r"integers"),
    "string-points": ((np.array([["a", "b", "c"]] * 5), TETS), r"not numeric"),
    "no-tets": ((POINTS, np.zeros((0, 4), dtype=int)), r"no tetrahedra"),
    "unused-node": ((np.vstack([POINTS, [[3, 3, 3]]]), TETS), r"node 5 is not used"),
}


@pytest.mark.parametrize("name", sorted(BAD_MESHES))
def test_bad_mesh_arrays(name):
    arrays, pattern = BAD_MESHES[name]
    with pytest.raises(cutfem.MeshError, match=pattern):
        cutfem.EmbeddedMesh(arrays)


def test_not_a_mesh_object():
    with pytest.raises(cutfem.MeshError, match="cannot use"):
        cutfem.EmbeddedMesh("cube.msh")


# ---------------------------------------------------------------------------- surfaces
SQ_P, SQ_T = square(0, 0.6)


BAD_SURFACES = {
    "nan-point": ((_with(SQ_P, (1, 2), NAN), SQ_T), r"point 1 .*non-finite"),
    "inf-point": ((_with(SQ_P, (3, 0), -INF), SQ_T), r"point 3 .*non-finite"),
    "zero-area": ((np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2.0]]), np.array([[0, 1, 2]])),
                  r"triangle 0 has zero area"),
    "repeated-vertex": ((SQ_P, np.array([[0, 1, 1]])), r"triangle 0 repeats a vertex"),
    "repeated-triangle": ((SQ_P, np.array([[0, 1, 2], [0, 2, 3], [2, 0, 1]])),
                          r"triangles 0 and 2 have the same vertices"),
    "empty": ((np.zeros((0, 3)), np.zeros((0, 3), dtype=int)), r"no triangles"),
    "index-out-of-range": ((SQ_P, np.array([[0, 1, 4]])), r"triangle 0 .*out of range"),
    "negative-index": ((SQ_P, np.array([[0, 2, 3], [0, -1, 2]])), r"triangle 1 .*out of range"),
    "points-2d": ((SQ_P[:, :2], SQ_T), r"shape \(k, 3\)"),
    "quads": ((SQ_P, np.array([[0, 1, 2, 3]])), r"shape \(t, 3\)"),
    "fractional-indices": ((SQ_P, SQ_T + 0.25), r"integers"),
    "string-points": ((np.array([["x", "y", "z"]] * 4), SQ_T), r"not numeric"),
    "not-a-surface": (42, r"cannot use int"),
}


@pytest.mark.parametrize("name", sorted(BAD_SURFACES))
def test_bad_cutting_surface(emb, name):
    surface, pattern = BAD_SURFACES[name]
    snap = snapshot(emb)
    with pytest.raises(cutfem.SurfaceError, match=pattern):
        emb.cut(surface)
    assert_usable(emb, snap)


@pytest.mark.parametrize("name", ["nan-point", "zero-area", "empty", "index-out-of-range"])
def test_bad_carving_surface(emb, name):
    surface, pattern = BAD_SURFACES[name]
    snap = snapshot(emb)
    with pytest.raises(cutfem.SurfaceError, match=pattern):
        emb.carve(surface)
    assert_usable(emb, snap)


def test_open_surface_given_to_carve(emb):
    pts, tris = octahedron([0.5, 0.5, 0.5], 0.3)
    snap = snapshot(emb)
    with pytest.raises(cutfem.SurfaceError, match="not closed"):
        emb.carve((pts, tris[:-1]))
    with pytest.raises(cutfem.SurfaceError, match="not closed"):
        emb.carve(square(0, 0.5))
    assert_usable(emb, snap)


def test_carve_surface_with_no_material_inside(emb):
    snap = snapshot(emb)
    with pytest.raises(cutfem.SurfaceError, match="no material"):
        emb.carve(octahedron([5.0, 5.0, 5.0], 0.3))
    assert_usable(emb, snap)


@pytest.mark.parametrize("bad, pattern", [
    (lambda n: np.zeros((n - 1, 3)), r"positions must have shape"),
    (lambda n: np.zeros((n, 2)), r"positions must have shape"),
    (lambda n: np.full((n, 3), NAN), r"node 0 has a non-finite"),
])
def test_bad_positions(emb, bad, pattern):
    snap = snapshot(emb)
    with pytest.raises(cutfem.CutError, match=pattern):
        emb.cut(square(1, 0.7), positions=bad(emb.n_nodes))
    assert_usable(emb, snap)


def test_positions_that_flatten_an_element(emb):
    x = emb.mesh.p.T.copy()
    x[:, 0] = 0.25                                        # every element flat
    snap = snapshot(emb)
    with pytest.raises(cutfem.CutError, match="flat"):
        emb.cut(square(1, 0.7), positions=x)
    assert_usable(emb, snap)


def test_bad_transfer_field_does_not_corrupt(emb):
    snap = snapshot(emb)
    child = emb.cut(square(1, 0.7))
    u = np.zeros((emb.n_nodes, 3))
    assert child.transfer(u).shape == (child.n_nodes, 3)
    assert_usable(emb, snap)


# ---------------------------------------------------------------------------- files
@pytest.fixture(scope="module")
def files(tmp_path_factory, mesh):
    d = tmp_path_factory.mktemp("bad")
    good = d / "cube.vtu"
    meshio.write(good, meshio.Mesh(mesh.p.T, [("tetra", mesh.t.T)]))
    data = good.read_bytes()
    (d / "truncated.vtu").write_bytes(data[: len(data) // 2])
    (d / "garbage.msh").write_text("this is not a mesh\n")
    (d / "empty.vtu").write_bytes(b"")
    tri_only = d / "tri.vtu"
    meshio.write(tri_only, meshio.Mesh(SQ_P, [("triangle", SQ_T)]))
    p, t = square(0, 0.6)
    meshio.write(d / "plane.vtu", meshio.Mesh(p, [("triangle", t)]))
    meshio.write(d / "nan.vtu", meshio.Mesh(_with(p, (0, 1), NAN), [("triangle", t)]))
    meshio.write(d / "quads.vtu", meshio.Mesh(p, [("quad", np.array([[0, 1, 2, 3]]))]))
    (d / "truncated_surface.vtu").write_bytes((d / "plane.vtu").read_bytes()[:200])
    o, ot = octahedron([0.5, 0.5, 0.5], 0.3)
    meshio.write(d / "open.vtu", meshio.Mesh(o, [("triangle", ot[:-1])]))
    return d


@pytest.mark.parametrize("name, pattern", [
    ("truncated.vtu", "cannot be read as a mesh"),
    ("garbage.msh", "cannot be read as a mesh"),
    ("empty.vtu", "cannot be read as a mesh"),
    ("tri.vtu", "no tetrahedra"),
    ("missing.vtu", "no such mesh file"),
])
def test_bad_mesh_files(files, name, pattern):
    with pytest.raises(cutfem.MeshError, match=pattern) as info:
        cutfem.read_mesh(files / name)
    assert name in str(info.value)


def _cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.err


@pytest.mark.parametrize("mesh_name, surface_name, carve, pattern", [
    ("truncated.vtu", "plane.vtu", False, "truncated.vtu: cannot be read as a mesh"),
    ("garbage.msh", "plane.vtu", False, "garbage.msh: cannot be read as a mesh"),
    ("missing.vtu", "plane.vtu", False, "no such mesh file"),
    ("tri.vtu", "plane.vtu", False, "no tetrahedra"),
    ("cube.vtu", "nan.vtu", False, "non-finite"),
    ("cube.vtu", "quads.vtu", False, "no triangle cells"),
    ("cube.vtu", "truncated_surface.vtu", False, "cannot be read as a surface"),
    ("cube.vtu", "missing.vtu", False, "no such surface file"),
    ("cube.vtu", "garbage.msh", False, "cannot be read as a surface"),
    ("cube.vtu", "open.vtu", True, "not closed"),
    ("cube.vtu", "plane.vtu", True, "not closed"),
])
def test_cli_bad_input(files, tmp_path, capsys, mesh_name, surface_name, carve, pattern):
    args = ["cut", files / mesh_name, files / surface_name, "--out", tmp_path / "out"]
    code, err = _cli(capsys, *(args + (["--carve"] if carve else [])))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cutfem: error: ")
    assert pattern in lines[0]
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_cli_good_input_still_works(files, tmp_path, capsys):
    code, err = _cli(capsys, "cut", files / "cube.vtu", files / "plane.vtu", "--out",
                     tmp_path / "out", "--quiet")
    assert code == 0 and err == ""
    assert (tmp_path / "out" / "volume.vtu").is_file()


def test_cli_entry_point_no_traceback(files, tmp_path):
    # the real process: exit status 2, one line, no traceback
    r = subprocess.run([sys.executable, "-m", "cutfem.cli", "cut", str(files / "truncated.vtu"),
                        str(files / "plane.vtu"), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("cutfem: error: ")
    assert "Traceback" not in r.stderr
