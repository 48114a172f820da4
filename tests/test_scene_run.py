"""Running scenes: only the named effects are built, outputs, progressive cuts, probes."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import pyvista as pv

import cutfem
from cutfem import Scene
from cutfem.errors import SceneError
from cutfem.io import VOIGT

BAR = {
    "mesh": {"box": {"size": [4.0, 1.0, 1.0], "cells": [4, 1, 1], "pattern": "6tet"}},
    "material": {"model": "linear", "E": 1000.0, "nu": 0.3, "density": 1.0},
    "boundary": [{"region": {"side": "x-"}}],
    "load": [{"kind": "traction", "region": {"side": "x+"}, "traction": [2.0, 0.0, 0.0]}],
    "solver": {"linear": "direct"},
    "probe": [{"name": "tip", "point": [4.0, 0.5, 0.5]}],
}


def scene(**changes) -> dict:
    d = copy.deepcopy(BAR)
    for k, v in changes.items():
        if v is None:
            d.pop(k, None)
        else:
            d[k] = v
    return d


def test_static_linear_builds_only_named_effects(tmp_path):
    res = Scene(scene()).run(out=tmp_path / "out", progress="quiet")
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["effects"]["built"] == ["elasticity", "dirichlet", "traction", "probe"]
    for absent in ("gravity", "spring", "point_load", "mass", "newton", "cut"):
        assert absent in s["effects"]["not_built"]
    assert s["solve"] == {**s["solve"], "kind": "linear", "mass_matrix": False,
                          "newton_loop": False, "converged": True}
    assert len(s["newton"]) == 1 and s["newton"][0]["iterations"] == 1
    assert set(s["timings"]) == {"mesh", "cut", "assemble", "solve", "output", "total"}
    assert s["counts"]["elements"] == 24 and s["counts"]["pieces"] == 1
    assert s["scene"] == cutfem.scene.scene_to_dict(res.spec)
    # uniaxial tension: sigma_xx = traction, the rest (nearly) zero; tip moves by t L / E
    stress = res.fields["stress"]
    assert np.allclose(stress[:, 0].mean(), 2.0, rtol=0.05)
    assert abs(s["probes"]["tip"]["displacement"][0] - 2.0 * 4.0 / 1000.0) < 1e-3


def test_absent_effects_are_never_built(tmp_path):
    """The same scene with and without gravity, with and without [time]."""
    grav = {"kind": "gravity", "acceleration": [0.0, 0.0, -9.81]}
    with_g = Scene(scene(load=[*BAR["load"], grav])).run(progress="quiet").summary
    without = Scene(scene()).run(progress="quiet").summary
    assert "gravity" in with_g["effects"]["built"]
    assert "gravity" in without["effects"]["not_built"]
    assert with_g["effects"]["counts"]["gravity"] == 1
    dyn = Scene(scene(time={"dt": 0.01, "t_end": 0.02})).run(progress="quiet").summary
    assert without["solve"]["mass_matrix"] is False and "mass" in without["effects"]["not_built"]
    assert dyn["solve"]["mass_matrix"] is True and dyn["effects"]["counts"]["mass"] == 1
    assert dyn["solve"]["kind"] == "dynamic" and len(dyn["newton"]) == 2


def test_nonlinear_material_takes_newton(tmp_path):
    d = scene(material={"model": "neo-hookean", "E": 1000.0, "nu": 0.3},
              solver={"linear": "direct", "load_steps": 2})
    res = Scene(d).run(out=tmp_path / "nh", progress="quiet")
    s = res.summary
    assert "newton" in s["effects"]["built"] and s["solve"]["kind"] == "newton"
    assert [n["time"] for n in s["newton"]] == [0.5, 1.0]
    for n in s["newton"]:
        assert n["converged"] and n["residuals"][-1] < 1e-6 * n["residuals"][0]
    assert [f["time"] for f in s["frames"]] == [0.5, 1.0]       # one frame per load step
    lin = Scene(scene()).run(progress="quiet").summary
    assert "newton" in lin["effects"]["not_built"]


def test_output_files_load_in_pyvista_with_documented_arrays(tmp_path):
    d = scene(cut=[{"plane": {"point": [2.1, 0.5, 0.5], "normal": [1, 0, 0]}}],
              time={"dt": 0.01, "t_end": 0.03}, output={"every": 2})
    Scene(d).run(out=tmp_path / "o", progress="quiet")
    out = tmp_path / "o"
    s = json.loads((out / "summary.json").read_text())
    assert [f["time"] for f in s["frames"]] == pytest.approx([0.02, 0.03])  # every 2nd + last
    r = pv.get_reader(str(out / "volume.pvd"))
    assert list(r.time_values) == pytest.approx([0.02, 0.03])
    r.set_active_time_value(r.time_values[-1])
    vol = r.read()[0]
    assert {"displacement", "velocity"} <= set(vol.point_data.keys())
    assert {"piece", "parent", "material_fraction", "stress", "von_mises",
            "strain_energy_density"} <= set(vol.cell_data.keys())
    assert vol.cell_data["stress"].shape == (vol.n_cells, 6)
    arr = vol.GetCellData().GetArray("stress")
    assert [arr.GetComponentName(i) for i in range(6)] == list(VOIGT)
    assert vol.cell_data["material_fraction"].min() < 1.0           # cut copies
    surf = pv.read(out / s["frames"][-1]["surface"])
    assert {"displacement", "velocity"} <= set(surf.point_data.keys())
    assert {"piece", "parent", "stress", "von_mises",
            "strain_energy_density"} <= set(surf.cell_data.keys())
    # the surface is written deformed: rest points + displacement lie on the volume's warp
    assert np.abs(surf.point_data["displacement"]).max() > 0


def test_fields_selection_and_p2_output(tmp_path):
    d = scene(discretization={"order": 2},
              output={"fields": ["displacement", "von_mises"], "p2_output": True,
                      "surface": False})
    Scene(d).run(out=tmp_path / "p2", progress="quiet")
    vol = pv.read(tmp_path / "p2" / "volume_0000.vtu")
    assert vol.celltypes[0] == pv.CellType.QUADRATIC_TETRA
    assert set(vol.cell_data.keys()) == {"von_mises"}
    assert set(vol.point_data.keys()) == {"displacement"}
    assert not (tmp_path / "p2" / "surface.pvd").exists()


def test_stress_voigt_order_shear():
    """Simple shear u_x = g z: only the xz component (index 4 in Voigt order) is non-zero."""
    d = scene(boundary=[{"region": {"side": "z-"}},
                        {"region": {"side": "z+"}, "displacement": [0.01, 0.0, 0.0]}],
              load=None, probe=None,
              mesh={"box": {"size": [1.0, 1.0, 1.0], "cells": [2, 2, 2]}})
    # the free sides make it not exactly homogeneous; compare the dominant component
    res = Scene(d).run(progress="quiet")
    mean = np.abs(res.fields["stress"]).mean(axis=0)
    assert np.argmax(mean) == VOIGT.index("xz")
    mu = 1000.0 / (2 * 1.3)
    assert res.fields["stress"][:, 4].mean() == pytest.approx(mu * 0.01, rel=0.3)
    assert np.all(res.fields["strain_energy_density"] >= 0)


def test_progressive_cut_in_deformed_configuration_transfers_state(tmp_path):
    d = scene(load=[{"kind": "gravity", "acceleration": [0.0, 0.0, -10.0]}],
              cut=[{"plane": {"point": [2.1, 0.5, 0.5], "normal": [1, 0, 0]}, "time": 0.05}],
              time={"dt": 0.02, "t_end": 0.12},
              probe=[{"name": "tip", "point": [4.0, 0.5, 0.5]},
                     {"name": "root", "point": [1.0, 0.5, 0.5]}])
    res = Scene(d).run(progress="quiet")
    s = res.summary
    (cut,) = s["cuts"]
    assert cut["kind"] == "progressive_cut" and cut["deformed"] and cut["applied_at"] == 0.05
    assert cut["pieces"] == 2 and s["counts"]["pieces"] == 2
    times = [n["time"] for n in s["newton"]]
    assert 0.05 in [round(t, 12) for t in times]                     # a step lands on the cut
    assert "progressive_cut" in s["effects"]["built"]
    assert s["effects"]["counts"]["mass"] == 2                       # rebuilt on the new mesh
    h = np.array(s["probes"]["tip"]["history"])
    # the state is carried over: the tip's displacement is continuous across the cut and then
    # the free half falls faster than before
    i = int(np.flatnonzero(np.isclose(h[:, 0], 0.05))[0])
    jump = abs(h[i + 1, 3] - h[i, 3])
    assert jump < 0.1
    assert h[-1, 3] < h[i, 3] - 1e-3
    assert abs(s["probes"]["root"]["displacement"][2]) < abs(h[-1, 3])


def test_probe_picks_the_copy_whose_material_holds_the_point():
    """Two copies of one tetrahedron overlap the probe points; each probe follows its side."""
    d = scene(cut=[{"plane": {"point": [2.2, 0.5, 0.5], "normal": [1, 0, 0]}}],
              boundary=[{"region": {"side": "x-"}},
                        {"region": {"side": "x+"}, "displacement": [0.0, 0.0, 0.1]}],
              load=None,
              probe=[{"name": "left", "point": [2.1, 0.5, 0.5]},
                     {"name": "right", "point": [2.3, 0.5, 0.5]}])
    s = Scene(d).run(progress="quiet").summary
    assert s["counts"]["pieces"] == 2
    assert abs(s["probes"]["left"]["displacement"][2]) < 1e-9      # clamped piece: at rest
    assert s["probes"]["right"]["displacement"][2] == pytest.approx(0.1, abs=1e-6)


def test_rest_length_springs_are_nonlinear_and_hold_at_rest():
    spring = {"kind": "spring", "a": [3.5, 0.5, 0.5], "b": [1.0, 0.5, 0.5], "stiffness": 50.0}
    res = Scene(scene(load=[spring])).run(progress="quiet")
    s = res.summary
    assert "spring" in s["effects"]["built"] and s["solve"]["kind"] == "newton"
    assert np.abs(res.u).max() < 1e-12              # default rest length: no force at rest
    zero = dict(spring, rest_length=0.0)
    s0 = Scene(scene(load=[zero])).run(progress="quiet").summary
    assert s0["solve"]["kind"] == "linear"          # zero rest length: a linear spring
    assert s0["probes"]["tip"]["displacement"][0] < 0   # pulled toward x = 1


@pytest.mark.parametrize("change, key", [
    ({"boundary": [{"region": {"box": {"min": [9, 9, 9], "max": [10, 10, 10]}}}]},
     "boundary[0].region"),
    ({"load": [{"kind": "traction", "region": {"plane": {"point": [0, 0, 7],
                                                         "normal": [0, 0, 1]}},
                "traction": [0, 0, 1]}]}, "load[0].region"),
    ({"load": [{"kind": "point", "point": [9.0, 0.5, 0.5], "force": [0, 0, 1]}]},
     "load[0].point"),
])
def test_empty_regions_and_outside_points_are_scene_errors(tmp_path, change, key):
    old = tmp_path / "out"
    Scene(scene()).run(out=old, progress="quiet")
    before = sorted(p.name for p in old.iterdir())
    with pytest.raises(SceneError, match=key.replace("[", r"\[").replace("]", r"\]")):
        Scene(scene(**change)).run(out=old, progress="quiet")
    assert sorted(p.name for p in old.iterdir()) == before       # the old output is intact
    assert [p.name for p in tmp_path.iterdir()] == ["out"]        # no temporary left
