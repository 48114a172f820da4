"""The example scenes of docs/examples/ (the paper's figures at small size) and their numbers.

Every scene is run through ``cutfem run`` (in process); the outputs must load in pyvista with
the documented arrays, and each test checks the physics the scene's comment claims. The slow
ones (fig2, fig4, fig8; about a minute each) run with ``pytest -m slow``.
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


def min_det_f(out: Path, summary: dict, min_fraction: float = 1e-9) -> float:
    """The smallest det F over the written frames, on every element holding more than
    ``min_fraction`` of its tetrahedron (det F = deformed over rest volume of the element's
    tetrahedron: a copy spans the whole original tetrahedron, so it is never a sliver)."""
    worst = np.inf
    for frame in summary["frames"]:
        vol = pv.read(out / frame["volume"])
        X = np.asarray(vol.points)
        x = X + np.asarray(vol.point_data["displacement"])
        assert np.all(np.isfinite(x))
        cells = np.asarray(vol.cells_dict[pv.CellType.TETRA])
        keep = np.asarray(vol.cell_data["material_fraction"]) > min_fraction

        def six_volumes(P, cells=cells[keep]):
            a, b, c, d = (P[cells[:, k]] for k in range(4))
            return np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a)

        worst = min(worst, float(np.min(six_volumes(x) / six_volumes(X))))
    return worst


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
    assert names == ["bar_breaks", "blade_incision", "cracked_panel", "fig10_head", "fig1_cloth",
                     "fig2_tetrahedron", "fig3_progressive", "fig4_sticks", "fig5_cookie_cutter",
                     "fig8_slinky", "notched_beam", "perforated_plate"]
    for n in names:
        s = Scene.from_toml(EXAMPLES / f"{n}.toml").spec
        assert validate_scene_dict(scene_to_dict(s), base_dir=EXAMPLES) == s


@pytest.mark.slow
def test_fig2_one_tetrahedron_over_a_thousand_fragments_falling(tmp_path):
    s = run("fig2_tetrahedron", tmp_path)
    assert s["counts"]["original_elements"] == 1
    assert s["counts"]["pieces"] == s["counts"]["elements"] > 1000   # one copy per fragment
    assert np.isclose(s["volume"]["material"], 1 / 6, rtol=1e-12)
    assert s["solve"]["kind"] == "dynamic"
    # every fragment falls freely: Newmark's fall is exact, u_z = -g t^2 / 2 at every node of
    # a fragment holding more than 1e-9 of the tetrahedron; the slivers below that (about 40,
    # down to 1e-16) are resolved only to Newton's tolerance, which is relative to the forces
    # of the whole body: they fall within 1 % of it
    vol = pv.read(tmp_path / "fig2_tetrahedron" / s["frames"][-1]["volume"])
    t = s["frames"][-1]["time"]
    u = np.asarray(vol.point_data["displacement"])
    cells = np.asarray(vol.cells_dict[pv.CellType.TETRA])
    big = cells[np.asarray(vol.cell_data["material_fraction"]) > 1e-9].ravel()
    fall = -0.5 * 9.81 * t ** 2
    assert np.allclose(u[big, 2], fall, rtol=1e-9, atol=0.0)
    # no fragment inverts in any frame, the slivers included; those above 1e-9 fall rigidly
    assert min_det_f(tmp_path / "fig2_tetrahedron", s, min_fraction=0.0) > 0
    assert min_det_f(tmp_path / "fig2_tetrahedron", s) == pytest.approx(1.0, abs=1e-6)
    assert np.allclose(u[:, 2], fall, rtol=1e-2, atol=0.0)
    assert np.abs(u[big, :2]).max() < 1e-9 * abs(fall)
    assert np.abs(u[:, :2]).max() < 1e-2 * abs(fall)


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


def _lip_opening(summary: dict) -> float:
    p = summary["probes"]
    return p["upper-lip"]["displacement"][1] - p["lower-lip"]["displacement"][1]


def test_fig10_incision_gapes_and_springs_close_it(tmp_path):
    """The lips, pulled apart by +-30, open by about 0.12 on a head 0.66 wide without the
    springs across the incision and stay within 0.01 of each other with them (the opening is
    the y-distance the two lip probes move apart)."""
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
    d = copy.deepcopy(s["scene"])
    d["load"] = [ld for ld in d["load"] if ld["kind"] != "spring"]
    open_ = Scene(d).run(progress="quiet").summary
    assert "spring" in open_["effects"]["not_built"] and open_["solve"]["kind"] == "linear"
    closed, gaping = _lip_opening(s), _lip_opening(open_)
    assert gaping > 0.1 and 0 < closed < 0.01
    assert gaping > 10 * closed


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
    """Held at its top (the tube's top cap lies on the block's top face, z+), the coil
    stretches under its weight and oscillates (Newmark): its top stays put, its bottom sinks
    and comes back up, nothing like a free fall."""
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
    top = np.array(s["probes"]["top"]["history"])
    bottom = np.array(s["probes"]["bottom"]["history"])
    assert np.abs(top[:, 1:]).max() < 0.005           # held: within the (zero) boundary value
    t, uz = bottom[:, 0], bottom[:, 3]
    assert uz.min() < -0.1                            # the coil stretches under its weight
    # and stays hanging: a free fall would be 7 m down at t = 1.2, the bottom stays within 5 %
    assert np.abs(uz).max() < 0.05 * 0.5 * 9.81 * t[-1] ** 2
    k = int(np.argmin(uz[: len(uz) // 2 + 1]))
    assert uz[k:].max() - uz[k] > 0.05                # and springs back up: it oscillates
    assert min_det_f(tmp_path / "fig8_slinky", s) > 0    # it deforms, nothing inverts


# ------------------------------------------------------------------ cuts the run makes


def test_bar_breaks_where_the_stress_reaches_the_strength(tmp_path):
    """Step 6 takes the uniform stress E d / L from 262.5 to 315 MPa, past the 300 MPa
    strength: the bar breaks in that step (all its cracks are cut there) and is in two pieces;
    before, the stress is E d / L everywhere, after the break it is zero (no reaction)."""
    s = run("bar_breaks", tmp_path)
    f = s["effects"]["fracture"]
    assert {k for k, _ in f["history"]} == {6} and f["events"] >= 24
    assert s["counts"]["pieces"] == 2 and "blade" not in s["effects"]
    # the example checks the exact invariants after every step that cracked (check = true)
    assert f["invariant_checks"] == len(f["history"]) == 1
    assert min_det_f(tmp_path / "bar_breaks", s) > 0
    out = tmp_path / "bar_breaks"
    for frame in s["frames"]:
        sxx = np.asarray(pv.read(out / frame["volume"]).cell_data["stress"])[:, 0]
        step = frame["index"] + 1
        if step < 6:
            assert np.allclose(sxx, 70000.0 * 0.03 * step / 40.0, rtol=1e-9)
        else:
            assert np.abs(sxx).max() < 1e-6 * 315.0


def test_notched_beam_cracks_from_its_notch(tmp_path):
    """The crack grows from the notch tip (z = 5) up the mid-span section as the press goes
    down: every cracked tetrahedron lies within two cubes of x = 50, above the notch its tip
    climbs, and no other crack starts."""
    s = run("notched_beam", tmp_path)
    f = s["effects"]["fracture"]
    assert f["initial_tetrahedra"] == 12 and f["events"] > 0
    assert f["cracked_tetrahedra"] == f["initial_tetrahedra"] + f["events"]
    steps = [k for k, _ in f["history"]]
    assert steps == sorted(steps)
    # exact invariants checked after the seeding and after every evaluation that cracked
    # (check = true; a violation would have stopped the run)
    assert f["invariant_checks"] == len(f["history"]) + 1 > 5
    assert min_det_f(tmp_path / "notched_beam", s) > 0
    # the cracked tetrahedra are the split ones: several copies of one parent holding material
    # (slivers a crack vertex's rounding cuts off a neighbour do not count)
    vol = pv.read(tmp_path / "notched_beam" / s["frames"][-1]["volume"])
    parent = np.asarray(vol.cell_data["parent"])
    real = np.asarray(vol.cell_data["material_fraction"]) > 1e-9
    split = np.flatnonzero(real & (np.bincount(parent[real], minlength=len(parent))[parent] > 1))
    cells = np.asarray(vol.cells_dict[pv.CellType.TETRA])[split]
    cut = np.asarray(vol.points)[cells].mean(axis=1)
    assert len(np.unique(parent[split])) == f["cracked_tetrahedra"]
    assert np.all(np.abs(cut[:, 0] - 50.0) < 2 * 100.0 / 21)
    assert cut[:, 2].max() > 10.0                     # past half the height


def test_blade_incision_gapes_in_a_hanging_block(tmp_path):
    """A blade draws an incision into a block hanging under gravity, strip by strip in the
    deformed configuration: the lips at the entry face open wide (the lower part hangs from
    what is left), blade.pvd holds the swept triangles, and the run reports the blade's work."""
    s = run("blade_incision", tmp_path)
    b = s["effects"]["blade"]
    assert b["blades"] == 1 and b["steps"] == 10 and b["triangles_swept"] > 20
    assert "fracture" not in s["effects"] and "blade" in s["effects"]["built"]
    up = np.array(s["probes"]["upper-lip"]["history"])
    low = np.array(s["probes"]["lower-lip"]["history"])
    gap = up[:, 3] - low[:, 3]
    assert gap[-1] > 0.03 and gap[-1] > 10 * gap[0]        # gaping, wider and wider
    vol = np.array(s["volume"]["pieces"])
    assert (vol > 1e-9 * vol.sum()).sum() == 1                # still hanging in one piece
    out = tmp_path / "blade_incision"
    strips = [pv.read(out / f"blade_{k:04d}.vtp") for k in range(len(s["frames"]))]
    assert sum(st.n_cells for st in strips) == b["triangles_swept"]
    assert (out / "blade.pvd").is_file()


