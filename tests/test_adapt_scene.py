"""The ``[adapt]`` scene section and the error estimate on demand (issue 20).

* a scene with ``[adapt]`` takes the same path as a Python run of
  :func:`cutfem.fem.solve_adaptive` (same levels, same final displacement to rounding), writes
  ``adapt.levels`` and ``error_estimate`` to ``summary.json`` and the ``error_estimate`` cell field
  to the VTU;
* without ``[adapt]`` the estimate is built only when ``output.fields`` asks for it, and then it
  is :func:`cutfem.fem.estimate_error` of the solution;
* bad ``[adapt]`` input is a SceneError naming the key (exit 2 on the command line).
"""

from __future__ import annotations

import json

import meshio
import numpy as np
import pytest

import cutfem
from cutfem.cli import main
from cutfem.fem import LinearElastic, Problem, estimate_error, solve_adaptive
from cutfem.local_layers import LocalLayeredMesh
from cutfem.refine import LayeredMesh
from cutfem.scene import Scene, validate_scene_dict

CRACK = [[40.0, 10.0, -5.0], [105.0, 10.0, -5.0], [105.0, 10.0, 15.0], [40.0, 10.0, 15.0]]
UPPER = {"box": {"min": [100, 10, -1], "max": [100, 20, 11]}}
LOWER = {"box": {"min": [100, 0, -1], "max": [100, 10, 11]}}


def build_dcb(emb):
    """The Python problem of :func:`dcb_scene`: clamped at x-, opened by tractions at the end."""
    pb = Problem(emb, LinearElastic.from_E_nu(70000.0, 0.0), order=2, integration="fragment")
    pb.add_dirichlet("x-")
    pb.add_traction(UPPER, (0, 1.0, 0))
    pb.add_traction(LOWER, (0, -1.0, 0))
    return pb


def dcb_scene(adapt: dict | None = None):
    scene = {"mesh": {"box": {"size": [100, 20, 10], "cells": [10, 2, 1]}},
             "material": {"E": 70000.0, "nu": 0.0},
             "discretization": {"order": 2, "integration": "fragment"},
             "cut": [{"triangles": {"points": CRACK, "triangles": [[0, 1, 2], [0, 2, 3]]}}],
             "boundary": [{"region": {"side": "x-"}}],
             "load": [{"kind": "traction", "region": UPPER, "traction": [0, 1.0, 0]},
                      {"kind": "traction", "region": LOWER, "traction": [0, -1.0, 0]}],
             "solver": {"linear": "direct"},
             "probe": [{"name": "tip", "point": [100.0, 20.0, 5.0]}]}
    if adapt is not None:
        scene["adapt"] = adapt
    return scene


def test_adapt_scene_equals_the_python_run(tmp_path):
    out = tmp_path / "run"
    Scene(dcb_scene({"max_levels": 2, "refinement": "layers"})).run(out, progress="quiet")
    s = json.loads((out / "summary.json").read_text())
    lv = s["adapt"]["levels"]
    assert [x["level"] for x in lv] == [0, 1, 2] and lv[-1]["marked"] is None
    assert np.all(np.diff([x["dofs"] for x in lv]) > 0)
    assert np.all(np.diff([x["relative"] for x in lv]) < 0)
    assert s["error_estimate"]["energy_error"] == lv[-1]["energy_error"]
    assert s["counts"]["dofs"] == lv[-1]["dofs"]
    assert s["effects"]["counts"]["refinement"] == 2
    vtu = meshio.read(out / s["frames"][-1]["volume"])
    est = vtu.cell_data["error_estimate"][0]
    assert len(est) == s["counts"]["elements"]
    assert np.sqrt(np.sum(est**2)) == pytest.approx(lv[-1]["energy_error"], rel=1e-12)

    crack = (np.array(CRACK), np.array([[0, 1, 2], [0, 2, 3]]))
    levels = solve_adaptive(LayeredMesh.box((100, 20, 10), (10, 2, 1)), [crack], build_dcb,
                            max_levels=2, solve={"solver": "direct"})
    assert [x.n_dofs for x in levels] == [x["dofs"] for x in lv]
    last = levels[-1]
    el, bary = last.emb.locate([[100.0, 20.0, 5.0]])
    tip = (last.problem.disc.point_operator(el, bary) @ last.result.u)
    np.testing.assert_allclose(s["probes"]["tip"]["displacement"], tip, rtol=1e-10)


@pytest.mark.parametrize("refinement", [None, "bounded-layers"])
def test_adapt_scene_bounded_refinements(tmp_path, refinement):
    """A box mesh's default refinement (local layers) and the bounded layers keep the scene's
    angle bound on every level and equal the Python run with that bound and that mesh class; a
    mesh file defaults to bisection."""
    adapt = {"max_levels": 2, "min_dihedral": 20.0}
    if refinement is not None:
        adapt["refinement"] = refinement
    spec = validate_scene_dict(dcb_scene(adapt))
    assert spec.adapt.refinement == (refinement or "local-layers")
    res = Scene(spec).run(None, progress="quiet")
    lv = res.summary["adapt"]["levels"]
    assert len(lv) == 3 and min(x["min_dihedral"] for x in lv) >= 20.0

    crack = (np.array(CRACK), np.array([[0, 1, 2], [0, 2, 3]]))
    cls = LocalLayeredMesh if refinement is None else LayeredMesh
    plain = solve_adaptive(cls.box((100, 20, 10), (10, 2, 1)), [crack], build_dcb,
                           max_levels=2, solve={"solver": "direct"})
    levels = solve_adaptive(cls.box((100, 20, 10), (10, 2, 1)), [crack], build_dcb,
                            max_levels=2, min_dihedral=20.0, solve={"solver": "direct"})
    assert [x.n_dofs for x in levels] == [x["dofs"] for x in lv]
    assert levels[-1].n_dofs > plain[-1].n_dofs and plain[-1].min_dihedral < 20.0
    mesh = cutfem.box_mesh((1, 1, 1), (1, 1, 1))
    meshio.write(tmp_path / "m.vtu", meshio.Mesh(mesh.p.T, [("tetra", mesh.t.T)]))
    other = validate_scene_dict({**dcb_scene({}), "mesh": {"file": "m.vtu"}},
                                base_dir=tmp_path)
    assert other.adapt.refinement == "bisect"


def test_estimate_only_on_demand(tmp_path):
    plain = Scene(dcb_scene()).run(None, progress="quiet").summary
    assert "error_estimate" in plain["effects"]["not_built"] and "error_estimate" not in plain
    scene = dcb_scene()
    scene["output"] = {"fields": ["displacement", "error_estimate"]}
    res = Scene(scene).run(tmp_path / "r", progress="quiet")
    s = res.summary
    assert s["effects"]["counts"]["error_estimate"] == 1
    est = estimate_error(res.problem, res.u)
    assert s["error_estimate"]["energy_error"] == pytest.approx(est.eta, rel=1e-14)
    vtu = meshio.read(tmp_path / "r" / s["frames"][-1]["volume"])
    np.testing.assert_allclose(vtu.cell_data["error_estimate"][0], est.element, rtol=1e-14)
    assert isinstance(res.emb, cutfem.EmbeddedMesh)


@pytest.mark.parametrize("extra, key", [
    ({"adapt": {"fraction": 1.5}}, "adapt.fraction"),
    ({"adapt": {"strategy": "gradient"}}, "adapt.strategy"),
    ({"adapt": {"max_level": 2}}, "adapt.max_level"),
    ({"adapt": {"strategy": "fronts", "target_error": 0.1}}, "adapt.target_error"),
    ({"adapt": {}, "time": {"dt": 0.1, "t_end": 1.0}}, "adapt"),
    ({"adapt": {"refinement": "layers"}, "mesh": {"file": "m.vtu"}}, "adapt.refinement"),
    ({"adapt": {"refinement": "bounded-layers"}, "mesh": {"file": "m.vtu"}},
     "adapt.refinement"),
    ({"adapt": {"refinement": "local-layers"}, "mesh": {"file": "m.vtu"}},
     "adapt.refinement"),
    ({"adapt": {"min_dihedral": 0.0}}, "adapt.min_dihedral"),
    ({"adapt": {"min_dihedral": 45.0}}, "adapt.min_dihedral"),
])
def test_bad_adapt_input(tmp_path, extra, key):
    scene = {**dcb_scene(), **extra}
    if "time" in extra:
        scene["material"] = {**scene["material"], "density": 1.0}
    if "mesh" in extra:
        meshio.write(tmp_path / "m.vtu", meshio.Mesh(cutfem.box_mesh((1, 1, 1), (1, 1, 1)).p.T,
                                                     [("tetra", cutfem.box_mesh(
                                                         (1, 1, 1), (1, 1, 1)).t.T)]))
    with pytest.raises(cutfem.SceneError, match=key.replace(".", r"\.")):
        validate_scene_dict(scene, base_dir=tmp_path)


def test_bad_adapt_exits_2(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('[mesh]\nbox = { size = [1, 1, 1], cells = [1, 1, 1] }\n'
                    '[material]\nE = 1.0\nnu = 0.0\n[adapt]\nfraction = 0\n')
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "adapt.fraction" in err[0]
