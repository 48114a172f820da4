"""XDMF + HDF5 volume series (cutfem.io.xdmf): the same arrays as the VTU frames.

The fields of a cut, loaded cantilever (two pieces, stresses) are written both ways; meshio's
XDMF reader and VTK's (through pyvista) must give back the VTU values exactly, the stress as
the same symmetric tensor, and the DOLFINx mesh file must describe the same mesh and tags.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import h5py
import meshio
import numpy as np
import pytest
import pyvista as pv

import cutfem
from cutfem.io import VOIGT
from cutfem.io.atomic import OutputError
from cutfem.io.xdmf import XdmfSeries, tensor_from_xdmf

SCENE = {
    "mesh": {"box": {"size": [4.0, 1.0, 1.0], "cells": [4, 2, 2]}},
    "material": {"E": 1000.0, "nu": 0.3},
    "cut": [{"plane": {"point": [2.3, 0.5, 0.5], "normal": [1.0, 0.3, 0.0]}}],
    "boundary": [{"region": {"side": "x-"}}, {"region": {"side": "x+"},
                                              "displacement": [0.0, -0.01, 0.0]}],
    "solver": {"linear": "direct"},
}


@pytest.fixture(scope="module")
def vtu_frame(tmp_path_factory):
    out = tmp_path_factory.mktemp("vtk") / "run"
    cutfem.Scene(SCENE).run(out=out, progress="quiet")
    return meshio.read(out / "volume_0000.vtu")


def _write(path, vol, times=(0.5, 1.0)):
    cells = vol.cells[0].data
    cdata = {k: v[0] for k, v in vol.cell_data.items()}
    with XdmfSeries(path) as s:
        for t in times:
            s.write_frame(t, vol.points, cells, {"displacement": t * vol.point_data[
                "displacement"]}, cdata)
    return cdata


def test_meshio_reads_the_vtu_values_back(tmp_path, vtu_frame):
    vol = vtu_frame
    assert len(np.unique(vol.cell_data["piece"][0])) == 2           # the cut splits the bar
    cdata = _write(tmp_path / "volume.xdmf", vol)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["volume.h5", "volume.xdmf",
                                                          "volume_mesh.xdmf"]
    with meshio.xdmf.TimeSeriesReader(tmp_path / "volume.xdmf") as r:
        points, cells = r.read_points_cells()
        assert np.array_equal(points, vol.points)
        assert np.array_equal(cells[0].data, vol.cells[0].data)
        assert r.num_steps == 2
        for k, t in enumerate((0.5, 1.0)):
            tk, pdata, cd = r.read_data(k)
            assert tk == t
            assert np.array_equal(pdata["displacement"], t * vol.point_data["displacement"])
            assert set(cd) == set(cdata)
            for name, values in cdata.items():
                got = cd[name][0]
                if name == "stress":
                    got = tensor_from_xdmf(got)
                assert got.dtype == values.dtype and np.array_equal(got, values), name


def test_vtk_reads_the_same_fields_and_the_full_stress_tensor(tmp_path, vtu_frame):
    vol = vtu_frame
    _write(tmp_path / "volume.xdmf", vol)
    reader = pv.get_reader(str(tmp_path / "volume.xdmf"))
    assert list(reader.time_values) == [0.5, 1.0]
    reader.set_active_time_value(1.0)
    blocks = reader.read()
    grid = blocks[blocks.keys().index("TimeSeries_meshio")]
    assert grid.n_cells == len(vol.cells[0].data) and grid.n_points == len(vol.points)
    assert np.array_equal(grid.point_data["displacement"], vol.point_data["displacement"])
    for name in ("piece", "parent", "material_fraction", "von_mises"):
        assert np.array_equal(grid.cell_data[name], vol.cell_data[name][0]), name
    # VTK expands XDMF's Tensor6 to 3 x 3: it must be the stress of the .vtu (Voigt order)
    s = vol.cell_data["stress"][0]
    full = grid.cell_data["stress"].reshape(-1, 3, 3)
    index = {c: i for i, c in enumerate(VOIGT)}
    for a, b, c in ((0, 0, "xx"), (1, 1, "yy"), (2, 2, "zz"), (1, 2, "yz"), (0, 2, "xz"),
                    (0, 1, "xy"), (2, 1, "yz"), (1, 0, "xy")):
        assert np.array_equal(full[:, a, b], s[:, index[c]]), (a, b)


def test_the_dolfinx_file_names_the_mesh_and_its_cell_tags(tmp_path, vtu_frame):
    vol = vtu_frame
    _write(tmp_path / "volume.xdmf", vol)
    root = ET.parse(tmp_path / "volume_mesh.xdmf").getroot()
    grids = {g.get("Name"): g for g in root.find("Domain")}
    assert list(grids) == ["mesh", "piece", "parent"]
    h5 = h5py.File(tmp_path / "volume.h5", "r")

    def data(item):
        name, path = item.text.split(":")
        assert name == "volume.h5"
        return h5[path][()]

    for name, g in grids.items():
        topo = g.find("Topology")
        assert topo.get("TopologyType") == "Tetrahedron"
        assert np.array_equal(data(topo.find("DataItem")), vol.cells[0].data)
        assert np.array_equal(data(g.find("Geometry/DataItem")), vol.points)
        if name != "mesh":
            att = g.find("Attribute")
            assert att.get("Center") == "Cell" and att.get("Name") == name
            assert np.array_equal(data(att.find("DataItem")), vol.cell_data[name][0])


def test_a_new_mesh_starts_a_new_grid_and_nothing_half_written_stays(tmp_path, vtu_frame):
    vol = vtu_frame
    cells = vol.cells[0].data
    with XdmfSeries(tmp_path / "volume.xdmf") as s:
        s.write_frame(0.0, vol.points, cells, {}, {"piece": vol.cell_data["piece"][0]})
        s.write_frame(1.0, vol.points, cells[:5], {}, {"piece": vol.cell_data["piece"][0][:5]})
        assert s.meshes == 2
    names = [g.get("Name") for g in ET.parse(tmp_path / "volume_mesh.xdmf").getroot()
             .find("Domain")]
    assert names == ["mesh", "piece", "mesh_1", "piece_1"]
    frames = ET.parse(tmp_path / "volume.xdmf").getroot().find("Domain").find("Grid")
    includes = [g[0].get("xpointer") for g in frames]
    assert ['"mesh"' in includes[0], '"mesh_1"' in includes[1]] == [True, True]
    # a frame that fails leaves no file behind, and no temporary folder
    with pytest.raises(OutputError):
        with XdmfSeries(tmp_path / "other.xdmf") as s:
            s.write_frame(0.0, vol.points, cells, {"displacement": np.full((3, 3), np.nan)})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["volume.h5", "volume.xdmf",
                                                          "volume_mesh.xdmf"]


def _frames_equal(vtk_dir, xdmf_dir):
    """Every frame of the VTU run equals the XDMF run's (VTK's reader), array for array."""
    import json

    from cutfem.io.xdmf import read_frame

    frames = json.loads((vtk_dir / "summary.json").read_text())["frames"]
    xframes = json.loads((xdmf_dir / "summary.json").read_text())["frames"]
    assert [f["time"] for f in frames] == [f["time"] for f in xframes]
    assert {f["volume"] for f in xframes} == {"volume.xdmf"}
    for k, f in enumerate(frames):
        v = pv.read(vtk_dir / f["volume"])
        g = read_frame(xdmf_dir / "volume.xdmf", k)
        assert np.array_equal(g.points, v.points) and g.n_cells == v.n_cells
        assert np.array_equal(g.celltypes, v.celltypes)
        assert np.array_equal(g.cell_connectivity, v.cell_connectivity)
        assert set(g.point_data.keys()) == set(v.point_data.keys())
        for name in v.point_data.keys():
            assert np.array_equal(g.point_data[name], v.point_data[name]), name
        assert set(g.cell_data.keys()) == set(v.cell_data.keys())
        for name in v.cell_data.keys():
            got = g.cell_data[name]
            if name == "stress":                 # 3 x 3 from XDMF, Voigt in the .vtu
                got = got.reshape(-1, 3, 3)[:, [0, 1, 2, 1, 0, 0], [0, 1, 2, 2, 2, 1]]
            assert np.array_equal(got, v.cell_data[name]), name
    return len(frames)


def test_a_dynamic_run_with_a_progressive_cut_in_both_formats(tmp_path):
    from cutfem.cli import main

    scene = tmp_path / "s.toml"
    scene.write_text("""
[mesh]
box = { size = [4.0, 1.0, 1.0], cells = [4, 2, 2] }
[material]
E = 1000.0
nu = 0.3
density = 1.0
[[cut]]
plane = { point = [2.3, 0.5, 0.5], normal = [1.0, 0.3, 0.0] }
[[cut]]
plane = { point = [1.3, 0.5, 0.5], normal = [1.0, 0.0, 0.0] }
time = 0.02
[[boundary]]
region = { side = "x-" }
[[load]]
kind = "gravity"
acceleration = [0.0, -9.81, 0.0]
[time]
dt = 0.01
t_end = 0.04
""")
    assert main(["run", str(scene), "--out", str(tmp_path / "vtk"), "--quiet"]) == 0
    assert main(["run", str(scene), "--out", str(tmp_path / "xdmf"), "--quiet",
                 "--format", "xdmf"]) == 0
    assert not list((tmp_path / "xdmf").glob("*.vtu"))
    assert (tmp_path / "xdmf" / "surface.pvd").is_file()         # the surface stays VTP
    assert _frames_equal(tmp_path / "vtk", tmp_path / "xdmf") == 4
    names = [g.get("Name") for g in ET.parse(tmp_path / "xdmf" / "volume_mesh.xdmf")
             .getroot().find("Domain")]
    assert names == ["mesh", "piece", "parent", "mesh_1", "piece_1", "parent_1"]


def test_a_p2_run_with_tetra10_cells_in_both_formats(tmp_path):
    scene = {**SCENE, "discretization": {"order": 2}, "output": {"p2_output": True}}
    cutfem.Scene(scene).run(out=tmp_path / "vtk", progress="quiet")
    scene["output"] = {"p2_output": True, "format": "xdmf"}
    cutfem.Scene(scene).run(out=tmp_path / "xdmf", progress="quiet")
    assert _frames_equal(tmp_path / "vtk", tmp_path / "xdmf") == 1
    root = ET.parse(tmp_path / "xdmf" / "volume_mesh.xdmf").getroot()
    assert root.find("Domain/Grid/Topology").get("TopologyType") == "Tetrahedron_10"
