"""Tests of cutfem.io: VTU/VTP/PVD files, atomic writes, summary.json."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
import pyvista as pv

from cutfem.errors import CutfemError
from cutfem.io import (
    MARKER,
    VOIGT,
    OutputError,
    atomic_output_dir,
    frame_name,
    read_summary,
    to_jsonable,
    write_pvd,
    write_summary,
    write_surface,
    write_text,
    write_volume,
)

EDGES = [(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)]  # VTK tetra10 mid-edge order


@pytest.fixture
def tet_mesh():
    rng = np.random.default_rng(0)
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1.0]])
    tets = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])
    point_data = {"displacement": rng.normal(size=(5, 3)), "velocity": rng.normal(size=(5, 3))}
    cell_data = {"piece": np.array([0, 1]), "parent": np.array([7, 9]),
                 "material_fraction": np.array([1.0, 0.25]), "stress": rng.normal(size=(2, 6)),
                 "von_mises": rng.random(2), "strain_energy_density": rng.random(2)}
    return points, tets, point_data, cell_data


def _leftovers(directory):
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


def test_volume_roundtrip(tmp_path, tet_mesh):
    points, tets, pdata, cdata = tet_mesh
    path = write_volume(tmp_path / "volume.vtu", points, tets, pdata, cdata)
    grid = pv.read(path)
    assert grid.n_points == 5 and grid.n_cells == 2
    assert np.all(grid.celltypes == pv.CellType.TETRA)
    np.testing.assert_array_equal(grid.points, points)
    np.testing.assert_array_equal(grid.cells_dict[pv.CellType.TETRA], tets)
    for name, values in pdata.items():
        np.testing.assert_array_equal(grid.point_data[name], values)
    for name, values in cdata.items():
        np.testing.assert_array_equal(grid.cell_data[name], values)
    stress = grid.cell_data.GetArray("stress")
    assert [stress.GetComponentName(i) for i in range(6)] == list(VOIGT)
    assert _leftovers(tmp_path) == []
    umask = os.umask(0)
    os.umask(umask)
    assert os.stat(path).st_mode & 0o777 == 0o666 & ~umask


def test_volume_tetra10(tmp_path, tet_mesh):
    points, tets, _, cdata = tet_mesh
    mids = np.array([[(points[t[a]] + points[t[b]]) / 2 for a, b in EDGES] for t in tets])
    points10 = np.vstack([points, mids.reshape(-1, 3)])
    tets10 = np.hstack([tets, 5 + np.arange(12).reshape(2, 6)])
    disp = np.arange(3.0 * len(points10)).reshape(-1, 3)
    write_volume(tmp_path / "v.vtu", points, tets, {"displacement": disp}, cdata,
                 p2=(points10, tets10))
    grid = pv.read(tmp_path / "v.vtu")
    assert np.all(grid.celltypes == pv.CellType.QUADRATIC_TETRA)
    np.testing.assert_array_equal(grid.point_data["displacement"], disp)


def test_volume_rejects_bad_shapes(tmp_path, tet_mesh):
    points, tets, pdata, cdata = tet_mesh
    with pytest.raises(OutputError, match="stress"):
        write_volume(tmp_path / "v.vtu", points, tets, cell_data={"stress": np.ones((2, 9))})
    with pytest.raises(OutputError, match="displacement"):
        write_volume(tmp_path / "v.vtu", points, tets, {"displacement": np.ones((4, 3))})
    with pytest.raises(OutputError, match="indices"):
        write_volume(tmp_path / "v.vtu", points, tets + 1)
    assert not (tmp_path / "v.vtu").exists() and _leftovers(tmp_path) == []


def test_surface_roundtrip(tmp_path, tet_mesh):
    points, _, pdata, _ = tet_mesh
    tris = np.array([[0, 1, 2], [1, 2, 4], [0, 3, 4]])
    cdata = {"stress": np.arange(18.0).reshape(3, 6), "piece": np.array([0, 0, 1])}
    path = write_surface(tmp_path / "surface.vtp", points, tris, pdata, cdata)
    poly = pv.read(path)
    np.testing.assert_array_equal(poly.points, points)
    np.testing.assert_array_equal(poly.faces.reshape(-1, 4)[:, 1:], tris)
    for name, values in {**pdata}.items():
        np.testing.assert_array_equal(poly.point_data[name], values)
    for name, values in cdata.items():
        np.testing.assert_array_equal(poly.cell_data[name], values)
    assert poly.cell_data.GetArray("stress").GetComponentName(3) == "yz"
    assert _leftovers(tmp_path) == []


def test_pvd_series(tmp_path, tet_mesh):
    points, tets, pdata, cdata = tet_mesh
    entries = []
    for i, t in enumerate([0.0, 0.5, 1.0]):
        name = frame_name("volume", i, "vtu")
        write_volume(tmp_path / name, points, tets, {"displacement": pdata["displacement"] * t},
                     cdata)
        entries.append((t, name))
    write_pvd(tmp_path / "volume.pvd", entries)
    text = (tmp_path / "volume.pvd").read_text()
    assert all(f'file="{name}"' in text for _, name in entries)
    reader = pv.get_reader(tmp_path / "volume.pvd")
    assert isinstance(reader, pv.PVDReader)
    assert reader.time_values == [0.0, 0.5, 1.0]
    reader.set_active_time_value(0.5)
    block = reader.read()[0]
    np.testing.assert_allclose(block.point_data["displacement"], pdata["displacement"] * 0.5)


def test_pvd_rejects_bad_entries(tmp_path):
    with pytest.raises(OutputError, match="increasing"):
        write_pvd(tmp_path / "a.pvd", [(1.0, "a.vtu"), (0.0, "b.vtu")])
    with pytest.raises(OutputError, match="relative"):
        write_pvd(tmp_path / "a.pvd", [(0.0, "/abs/a.vtu")])
    assert frame_name("surface", 12, "vtp") == "surface_0012.vtp"


def test_output_dir_created_and_replaced(tmp_path):
    out = tmp_path / "out"
    with atomic_output_dir(out) as d:
        write_text(d / "a.txt", "first")
    assert (out / "a.txt").read_text() == "first" and (out / MARKER).exists()
    with atomic_output_dir(out) as d:
        write_text(d / "b.txt", "second")
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "b.txt"])
    assert _leftovers(tmp_path) == []


def test_failed_run_leaves_previous_contents(tmp_path, tet_mesh):
    points, tets, pdata, cdata = tet_mesh
    out = tmp_path / "out"
    with atomic_output_dir(out) as d:
        write_text(d / "summary.json", "{}")
    with pytest.raises(RuntimeError, match="boom"), atomic_output_dir(out) as d:
        write_volume(d / "volume_0000.vtu", points, tets, pdata, cdata)
        raise RuntimeError("boom")
    assert sorted(p.name for p in out.iterdir()) == sorted([MARKER, "summary.json"])
    assert _leftovers(tmp_path) == []


def test_failed_first_run_leaves_no_directory(tmp_path):
    with pytest.raises(OutputError), atomic_output_dir(tmp_path / "out") as d:
        write_summary(d / "summary.json", {"x": float("nan")})
    assert list(tmp_path.iterdir()) == []


def test_refuses_foreign_directory(tmp_path):
    (tmp_path / "home").mkdir()
    (tmp_path / "home" / "precious.txt").write_text("keep")
    with pytest.raises(OutputError, match="not written by cutfem"), \
            atomic_output_dir(tmp_path / "home"):
        pass
    assert (tmp_path / "home" / "precious.txt").read_text() == "keep"
    (tmp_path / "file").write_text("x")
    with pytest.raises(CutfemError, match="not a directory"), atomic_output_dir(tmp_path / "file"):
        pass


def test_summary_roundtrip(tmp_path):
    summary = {"counts": {"elements": np.int64(12), "pieces": 2}, "history": np.array([1.0, 1e-9]),
               "probe": (np.float32(0.5), None, True), "path": tmp_path}
    write_summary(tmp_path / "summary.json", summary)
    back = read_summary(tmp_path / "summary.json")
    assert back == {"counts": {"elements": 12, "pieces": 2}, "history": [1.0, 1e-9],
                    "probe": [0.5, None, True], "path": str(tmp_path)}
    json.loads((tmp_path / "summary.json").read_text())


@pytest.mark.parametrize("bad", [float("nan"), np.inf, np.array([0.0, -np.inf]), np.float64("nan")])
def test_summary_rejects_non_finite(tmp_path, bad):
    with pytest.raises(OutputError, match=r"summary\.newton\.history"):
        write_summary(tmp_path / "summary.json", {"newton": {"history": [1.0, bad]}})
    assert list(tmp_path.iterdir()) == []


def test_summary_rejects_unknown_types():
    with pytest.raises(OutputError, match="set"):
        to_jsonable({"a": {1, 2}})
    with pytest.raises(OutputError, match="keys"):
        to_jsonable({1: 2})
