"""The example scenes of docs/examples/ (the paper's figures at small size) and their numbers.

Every scene is run through ``cutfem run`` (in process); the outputs must load in pyvista with
the documented arrays. The slow ones (fig4, fig8, and the fig10 variant without springs; about
a minute each) run with ``pytest -m slow``.
"""

from __future__ import annotations

import copy
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

from cutfem import Scene
from cutfem.cli import main
from cutfem.scene import scene_to_dict, validate_scene_dict

EXAMPLES = Path(__file__).resolve().parents[1] / "docs" / "examples"
VOLUME_CELLS = {"piece", "parent", "material_fraction", "stress", "von_mises",
                "strain_energy_density"}


def _surfaces_module():
    spec = importlib.util.spec_from_file_location("make_surfaces",
                                                  EXAMPLES / "make_surfaces.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run(name: str, tmp_path: Path) -> dict:
    out = tmp_path / name
    assert main(["run", str(EXAMPLES / f"{name}.toml"), "--out", str(out), "--quiet"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["solve"]["converged"]
    vol = pv.read(out / s["frames"][-1]["volume"])
    assert VOLUME_CELLS <= set(vol.cell_data.keys())
    assert "displacement" in vol.point_data.keys()
    assert vol.n_cells == s["counts"]["elements"]
    surf = pv.read(out / s["frames"][-1]["surface"])
    assert surf.n_cells > 0 and "displacement" in surf.point_data.keys()
    assert np.isclose(sum(s["volume"]["pieces"]), s["volume"]["material"])
    if s["scene"].get("time"):
        assert "velocity" in vol.point_data.keys()
    return s


def test_every_example_is_a_valid_scene():
    names = sorted(p.stem for p in EXAMPLES.glob("*.toml"))
    assert names == ["cracked_panel", "fig10_head", "fig1_cloth", "fig2_tetrahedron",
                     "fig3_progressive", "fig4_sticks", "fig5_cookie_cutter", "fig8_slinky",
                     "perforated_plate"]
    for n in names:
        s = Scene.from_toml(EXAMPLES / f"{n}.toml").spec
        assert validate_scene_dict(scene_to_dict(s), base_dir=EXAMPLES) == s


def test_fig2_one_tetrahedron_many_fragments(tmp_path):
    s = run("fig2_tetrahedron", tmp_path)
    assert s["counts"]["original_elements"] == 1
    assert s["counts"]["pieces"] == s["counts"]["elements"] == 31   # one copy per fragment
    assert np.isclose(s["volume"]["material"], 1 / 6, rtol=1e-12)
    assert s["solve"]["kind"] == "dynamic"


def test_fig3_progressive_cuts_in_the_deformed_configuration(tmp_path):
    s = run("fig3_progressive", tmp_path)
    assert [c["pieces"] for c in s["cuts"]] == [2, 2, 3]
    assert [c["applied_at"] for c in s["cuts"]] == [0.05, 0.1, 0.15]
    assert all(c["deformed"] for c in s["cuts"])
    vols = sorted(s["volume"]["pieces"])
    # the first cut, x = 0.6, is unaffected by the vertical fall: corner 0.4^3 / 6
    assert np.isclose(vols[1], 0.4**3 / 6, rtol=1e-12)
    # the last, z = 0.55 in the world at t = 0.15, meets the fallen material higher up
    h = np.array(s["probes"]["top"]["history"])
    uz = h[np.isclose(h[:, 0], 0.15), 3][0]
    assert np.isclose(uz, -0.5 * 9.81 * 0.15**2, rtol=1e-9)     # Newmark: an exact fall
    assert np.isclose(vols[0], (1 - (0.55 - uz)) ** 3 / 6, rtol=1e-9)
    assert len(s["frames"]) == 10


def test_fig5_cookie_cutter_cuts_six_star_plugs(tmp_path):
    s = run("fig5_cookie_cutter", tmp_path)
    assert s["counts"]["original_elements"] == 625
    assert s["counts"]["pieces"] == 7
    plug = _surfaces_module().star_area() * 0.2
    vols = sorted(s["volume"]["pieces"])
    assert np.allclose(vols[:6], plug, rtol=1e-9)
    assert np.isclose(vols[6], 1 - 6 * plug, rtol=1e-9)
    assert len(s["counts"]["dropped_pieces"]) == 5       # the bottom plug is clamped too
    assert s["solve"]["kind"] == "linear" and "mass" in s["effects"]["not_built"]


def test_fig10_carve_incision_springs(tmp_path):
    s = run("fig10_head", tmp_path)
    c = s["counts"]
    assert c["original_elements"] == 432 and c["pieces"] == 1
    carve, incision = s["cuts"]
    assert carve["kind"] == "carve" and incision["elements"] > carve["elements"]
    # the carved volume is that of the polyhedral ellipsoid (below the smooth 4/3 pi abc)
    smooth = 4 / 3 * np.pi * 0.33 * 0.38 * 0.42
    assert 0.95 * smooth < s["volume"]["material"] < smooth
    assert s["solve"]["kind"] == "newton" and "spring" in s["effects"]["built"]
    assert s["effects"]["counts"]["spring"] == 3
    p = s["probes"]
    gap = p["upper-lip"]["displacement"][1] - p["lower-lip"]["displacement"][1]
    assert 0 < gap < 0.01


@pytest.mark.slow
def test_fig10_without_springs_gapes_wider(tmp_path):
    spec = Scene.from_toml(EXAMPLES / "fig10_head.toml").spec
    d = scene_to_dict(spec)
    d["load"] = [ld for ld in d["load"] if ld["kind"] != "spring"]
    with_springs = run("fig10_head", tmp_path)
    s = Scene(copy.deepcopy(d)).run(progress="quiet").summary
    assert "spring" in s["effects"]["not_built"] and s["solve"]["kind"] == "linear"

    def gap(x):
        return (x["probes"]["upper-lip"]["displacement"][1]
                - x["probes"]["lower-lip"]["displacement"][1])

    assert gap(s) > 1.5 * gap(with_springs)


@pytest.mark.slow
def test_fig4_289_sticks(tmp_path):
    s = run("fig4_sticks", tmp_path)
    c = s["counts"]
    assert c["original_elements"] == 320 and c["pieces"] == 289
    assert np.isclose(s["volume"]["material"], 1.0, rtol=1e-12)
    assert s["solve"]["kind"] == "linear" and s["effects"]["built"] == [
        "elasticity", "dirichlet", "gravity", "cut", "probe"]
    ux, uy, _ = s["probes"]["top-corner"]["displacement"]
    assert ux > 0 and uy > 0                          # the sticks bend along the body force


@pytest.mark.slow
def test_fig8_slinky_is_carved_and_cut_while_it_hangs(tmp_path):
    s = run("fig8_slinky", tmp_path)
    kinds = [c["kind"] for c in s["cuts"]]
    assert kinds == ["carve", "progressive_cut", "progressive_cut", "progressive_cut"]
    assert [c["applied_at"] for c in s["cuts"][1:]] == [0.0, 0.1, 0.2]
    assert [c["deformed"] for c in s["cuts"][1:]] == [False, True, True]
    assert s["counts"]["original_elements"] == 320 and s["counts"]["pieces"] == 1
    mod = _surfaces_module()
    sl = mod.SLINKY
    area = 0.5 * sl["n"] * np.sin(2 * np.pi / sl["n"]) * (sl["r_out"] ** 2 - sl["r_in"] ** 2)
    assert np.isclose(s["volume"]["material"], area * (sl["z1"] - sl["z0"]), rtol=1e-9)
    elements = [c["elements"] for c in s["cuts"]]
    assert elements == sorted(elements)               # every helix part adds copies
    h = np.array(s["probes"]["bottom"]["history"])
    assert h[-1, 3] < -0.05                           # the coil stretches under its weight
