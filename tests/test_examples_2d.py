"""The 2D example scenes of docs/examples/: Fig. 1 (a spiral cut into hanging cloth), a carved
perforated plate and an edge-cracked panel, run through ``cutfem run`` and checked for the
physics their comments claim. The full Fig. 1 run (one second of cloth) is slow."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv
from test_examples import EXAMPLES, run

from cutfem import Scene
from cutfem.cli import main
from cutfem.geometry.exact import homogeneous_from_floats
from cutfem.geometry.polygon import signed_area
from cutfem.scene import scene_to_dict


def test_perforated_plate_is_carved_and_stretches_more_than_a_solid_one(tmp_path):
    s = run("perforated_plate", tmp_path)
    # the material is the rectangle minus the three 48-gon holes, exactly
    t = 2 * np.pi * np.arange(48) / 48
    hole = signed_area([homogeneous_from_floats((15.0 * np.cos(a), 15.0 * np.sin(a)))
                        for a in t])
    assert s["volume"]["material"] == pytest.approx(200.0 * 100.0 - 3 * float(hole), rel=1e-12)
    assert s["counts"]["pieces"] == 1
    ux = s["probes"]["right"]["displacement"][0]
    solid = 100.0 / 210000.0 * 200.0                 # sigma L / E without holes
    assert solid < ux < 1.6 * solid
    out = tmp_path / "perforated_plate"
    mat = pv.read(out / s["frames"][-1]["material"])           # deformed: rest = x - u
    mat.points = np.asarray(mat.points) - np.asarray(mat.point_data["displacement"])
    assert mat.n_cells > 0 and np.isclose(mat.area, s["volume"]["material"], rtol=1e-9)


def test_cracked_panel_opens_its_crack(tmp_path):
    s = run("cracked_panel", tmp_path)
    p = s["probes"]
    opening = (p["crack_mouth_upper"]["displacement"][1]
               - p["crack_mouth_lower"]["displacement"][1])
    # the crack mouth opens, by more than the uncracked strip's strain over the same 0.0002 mm
    assert opening > 0.05
    assert s["counts"]["cut_elements"] > 0 and s["counts"]["pieces"] == 1
    assert np.isclose(s["volume"]["material"], 100.0 * 200.0, rtol=1e-12)


def _fig1(t_end: float) -> dict:
    spec = Scene.from_toml(EXAMPLES / "fig1_cloth.toml").spec
    d = scene_to_dict(spec)
    d["time"]["t_end"] = t_end
    return d


def test_fig1_spiral_cut_arrives_during_the_run(tmp_path):
    d = _fig1(0.06)
    res = Scene(copy.deepcopy(d), base_dir=EXAMPLES).run(out=tmp_path / "fig1",
                                                          progress="quiet")
    s = res.summary
    assert s["counts"]["original_elements"] == 128
    cut = s["cuts"][0]
    assert cut["kind"] == "progressive_cut" and cut["applied_at"] == pytest.approx(0.05)
    assert cut["elements"] == 584 and cut["pieces"] == 1            # the paper: 587
    assert s["counts"]["elements"] == 584
    # pinned border (its material points; virtual nodes of copies that hold only ribbon are
    # free, see docs/scene.md, Regions), sagging centre
    border = np.array([[0.0, 0.3], [1.0, 0.7], [0.45, 0.0], [0.6, 1.0], [0.0, 0.0]])
    assert np.all(res.problem.disc.point_operator(*res.emb.locate(border)) @ res.u == 0)
    assert s["probes"]["centre"]["displacement"][2] < -1e-3
    frame = json.loads((tmp_path / "fig1" / "summary.json").read_text())["frames"][-1]
    assert pv.read(tmp_path / "fig1" / frame["material"]).n_cells > 0


@pytest.mark.slow
def test_fig1_ribbon_unwinds(tmp_path):
    """One second of cloth: the centre falls metres below the pinned frame and stays attached
    to it by the ribbon, which has been pulled out of the spiral (its material spans the whole
    drop), and the picture shows it."""
    out = tmp_path / "fig1"
    assert main(["run", str(EXAMPLES / "fig1_cloth.toml"), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["solve"]["converged"] and s["counts"]["pieces"] == 1
    drop = -s["probes"]["centre"]["displacement"][2]
    assert drop > 2.0
    mat = pv.read(out / s["frames"][-1]["material"])
    z = np.asarray(mat.points)[:, 2]
    assert z.max() == 0.0 and z.min() < -0.9 * drop                # frame to centre, unbroken
    mat.points = np.asarray(mat.points) - np.asarray(mat.point_data["displacement"])
    assert np.isclose(mat.area, 1.0, rtol=1e-9)                     # all the sheet is there
    assert main(["render", str(out), "--out", str(tmp_path / "fig1.png")]) == 0
    assert Path(tmp_path / "fig1.png").stat().st_size > 10_000


def test_scene_bending_key_builds_the_term_on_membranes_only(tmp_path):
    from cutfem.errors import SceneError
    d = _fig1(0.004)
    d.pop("cut")
    d["planar"]["bending"] = 1e-4
    res = Scene(copy.deepcopy(d), base_dir=EXAMPLES).run(out=tmp_path / "bent",
                                                          progress="quiet")
    assert "bending" in res.effects
    (term,) = [t for t in res.problem.terms if t.name == "bending"]
    assert term.energy(res.u) >= 0
    d["planar"]["model"] = "plane-stress"
    d["load"][0]["acceleration"] = [0.0, -9.81]
    with pytest.raises(SceneError, match="planar.bending"):
        Scene(d, base_dir=EXAMPLES)
