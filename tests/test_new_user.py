"""What a new user meets (issue 22): every failure names where, every documented name is true.

One test per item of the issue; each runs through the public entry points (the ``cutfem``
command and :class:`cutfem.Scene`), so that it reads as the user's session it stands for.
"""

from __future__ import annotations

import json
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

import cutfem
from cutfem import Scene
from cutfem.cli import main

BAR = """
[mesh]
box = {size = [4, 1, 1], cells = [4, 1, 1]}

[material]
E = 1000.0
nu = 0.3
density = 1.0

[[cut]]
plane = {point = [2.5, 0.5, 0.5], normal = [1, 0, 0]}

[[boundary]]
region = {side = "x-"}

[[load]]
kind = "gravity"
acceleration = [0, 0, -9.81]
"""

OCTAHEDRON = ("triangles = { points = [[3.8, 2, 2], [0.2, 2, 2], [2, 3.8, 2], [2, 0.2, 2], "
              "[2, 2, 3.8], [2, 2, 0.2]], triangles = [[0, 2, 4], [2, 1, 4], [1, 3, 4], "
              "[3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]] }")

CARVE = f"""
[mesh]
box = {{size = [4, 4, 4], cells = [4, 4, 4]}}

[material]
E = 1000.0
nu = 0.3
density = 1.0

[[cut]]
{OCTAHEDRON}
carve = true

[[boundary]]
region = {{side = "z-"}}

[[load]]
kind = "gravity"
acceleration = [0, 0, -9.81]
"""

HELD = """
[[boundary]]
region = {plane = {point = [0, 0, 2], normal = [0, 0, 1]}}
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def one_error_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("cutfem: error: "), err
    return lines[0]


# 1 ------------------------------------------------------------------ failed simulations


def test_a_piece_without_support_names_the_file_the_cut_and_the_remedy(tmp_path, capsys):
    scene = write(tmp_path, "bar.toml", BAR)
    code, out, err = run_cli(capsys, "run", scene, "--out", tmp_path / "o")
    line = one_error_line(err)
    assert code == 2 and out == ""
    assert f"{scene}: static problem is singular: piece 1 (6 free rigid modes)" in line
    assert "split off by cut[0]" in line and "held by no [[boundary]] entry" in line
    assert 'solver.free_pieces = "drop"' in line
    # the remedy it names works: the free end is dropped, the clamped one solved
    write(tmp_path, "drop.toml", BAR + '\n[solver]\nfree_pieces = "drop"\n')
    code, _, _ = run_cli(capsys, "run", tmp_path / "drop.toml", "--out", tmp_path / "d")
    s = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert code == 0 and s["counts"]["dropped_pieces"] == [1]


def test_newton_failures_name_the_file_the_step_and_the_keys(tmp_path, capsys):
    nh = BAR.replace("E = 1000.0", 'model = "neo-hookean"\nE = 1000.0').replace(
        "[[cut]]\nplane = {point = [2.5, 0.5, 0.5], normal = [1, 0, 0]}\n", "")
    scene = write(tmp_path, "nh.toml", nh + "\n[solver]\nmax_newton = 1\n")
    code, _, err = run_cli(capsys, "run", scene, "--out", tmp_path / "o")
    line = one_error_line(err)
    assert code == 2 and f"{scene}: load step 1/1: Newton did not converge" in line
    assert "solver.load_steps = 1" in line and "solver.max_newton = 1" in line
    dyn = write(tmp_path, "dyn.toml", nh + "\n[solver]\nmax_newton = 1\n\n[time]\ndt = 0.5\n"
                                           "t_end = 1.0\n")
    code, _, err = run_cli(capsys, "run", dyn, "--out", tmp_path / "o")
    line = one_error_line(err)
    assert code == 2 and f"{dyn}: time step 1 (t = 0.5): Newton did not converge" in line
    assert "time.dt = 0.5" in line and "solver.max_newton = 1" in line


# 2 ------------------------------------------------------------------ output paths


def test_output_path_mistakes_are_input_errors(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    Path("afile").write_text("a regular file\n")
    write(tmp_path, "ok.toml", BAR.replace("[[cut]]\nplane = {point = [2.5, 0.5, 0.5], "
                                           "normal = [1, 0, 0]}\n", ""))
    assert run_cli(capsys, "run", "ok.toml", "--out", "good", "--quiet")[0] == 0
    for argv in (["run", "ok.toml", "--out", "afile/sub"],
                 ["render", "good", "--out", "afile/x.png"],
                 ["cut", "--example", "fig4", "--out", "afile/sub"]):
        code, _, err = run_cli(capsys, *argv)
        line = one_error_line(err)
        assert code == 2, argv
        assert "afile/" in line and "is a file, not a directory" in line, line
        assert "internal error" not in line
    # --verbose, which the internal-error line suggests, exists on every subcommand
    code, out, _ = run_cli(capsys, "render", "good", "--out", "pic.png", "--verbose")
    assert code == 0 and Path("pic.png").is_file()
    import meshio

    box = cutfem.box_mesh((1, 1, 1), (1, 1, 1))
    meshio.write("box.vtu", meshio.Mesh(box.p.T, [("tetra", box.t.T)]))
    meshio.write("plane.obj", meshio.Mesh(np.array([[0.4, -1, -1], [0.4, 3, -1], [0.4, -1, 3]]),
                                          [("triangle", [[0, 1, 2]])]))
    code, out, _ = run_cli(capsys, "cut", "box.vtu", "plane.obj", "--out", "cut", "--verbose")
    assert code == 0 and json.loads(out)["pieces"] == 2


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"cutfem {cutfem.__version__}"


# 3 ------------------------------------------------------------------ regions after a carve


def test_a_boundary_that_holds_no_material_is_named(tmp_path, capsys):
    scene = write(tmp_path, "carve.toml", CARVE)
    code, _, err = run_cli(capsys, "run", scene, "--out", tmp_path / "o")
    line = one_error_line(err)
    assert code == 2 and "static problem is singular: piece 0" in line
    assert "boundary[0].region: the side 'z-' holds no material" in line
    assert "z = 0 here, while the material spans z = 0.2 to 3.8" in line
    # held elsewhere as well: the run is well posed and the idle entry is a warning
    held = write(tmp_path, "held.toml", CARVE + HELD)
    code, out, err = run_cli(capsys, "run", held, "--out", tmp_path / "h")
    assert code == 0 and out.startswith("cutfem: wrote")
    (warning,) = err.splitlines()
    assert warning.startswith(f"cutfem: warning: {held}: boundary[0].region: the side 'z-' "
                              "holds no material")
    s = json.loads((tmp_path / "h" / "summary.json").read_text())
    assert s["warnings"] == [warning.removeprefix("cutfem: warning: ")]
    assert "boundary[1]" not in err                         # the plane holds the material
    # --quiet: no warning on stderr, still in the summary
    code, out, err = run_cli(capsys, "run", held, "--out", tmp_path / "q", "--quiet")
    assert (code, out, err) == (0, "", "")


# 4 ------------------------------------------------------------------ cut_elements


def test_cut_elements_of_a_carve_count_the_tetrahedra_holding_the_surface():
    base = {"mesh": {"box": {"size": [4, 4, 4], "cells": [4, 4, 4], "pattern": "bcc"}},
            "material": {"E": 1.0, "nu": 0.3}}
    surf = {"points": [[3.8, 2, 2], [0.2, 2, 2], [2, 3.8, 2], [2, 0.2, 2], [2, 2, 3.8],
                       [2, 2, 0.2]],
            "triangles": [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5],
                          [3, 1, 5], [0, 3, 5]]}
    plain = Scene({**base, "cut": [{"triangles": surf}], "solver": {"free_pieces": "drop"},
                   "boundary": [{"region": {"side": "z-"}}]}).run(progress="quiet").summary
    carved = Scene({**base, "cut": [{"triangles": surf, "carve": True}],
                    "boundary": [{"region": {"box": {"min": [0, 0, 0], "max": [4, 4, 2]}}}]}
                   ).run(progress="quiet").summary
    assert plain["counts"]["original_elements"] == carved["counts"]["original_elements"] == 960
    assert carved["counts"]["cut_elements"] == plain["counts"]["cut_elements"]
    assert 0 < carved["counts"]["cut_elements"] < 960
    # and it is the number of tetrahedra the surface passes through (their parents differ
    # from the uncut mesh's one copy each)
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((4, 4, 4), (4, 4, 4), "bcc"))
    cut = emb.cut((np.array(surf["points"], float), np.array(surf["triangles"])))
    split = np.flatnonzero(np.bincount(cut.element_parent) > 1)
    assert set(split) <= set(cut.cut_tetrahedra())
    assert carved["counts"]["cut_elements"] == len(cut.cut_tetrahedra())


# 5 ------------------------------------------------------------------ probes


def test_a_probe_outside_the_mesh_is_found_before_the_solve(tmp_path, capsys):
    """With a probe outside *and* a singular problem, the probe is what is reported."""
    scene = write(tmp_path, "bar.toml", BAR + '\n[[probe]]\nname = "far"\npoint = [9, 0.5, 0.5]\n')
    code, _, err = run_cli(capsys, "run", scene, "--out", tmp_path / "o")
    line = one_error_line(err)
    assert code == 2 and f"{scene}: probe[0].point: [9.0, 0.5, 0.5] lies outside the mesh" \
        in line


# 6 ------------------------------------------------------------------ render


def test_render_prints_one_line_and_names_the_file_it_wrote(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write(tmp_path, "nosurf.toml", BAR.replace('"x-"}', '"x-"}\n\n[[boundary]]\nregion = '
                                               '{side = "x+"}') + "\n[output]\nsurface = false\n")
    assert run_cli(capsys, "run", "nosurf.toml", "--out", "o", "--quiet")[0] == 0
    from cutfem.render import render

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        path = render("o", "noext")
    assert [str(w.message) for w in caught] == []
    assert path == Path("noext.png") and path.is_file() and not Path("noext").exists()
    code, out, err = run_cli(capsys, "render", "o", "--out", "pic")
    assert (code, out, err) == (0, "cutfem: wrote pic.png\n", "")
    code, _, err = run_cli(capsys, "render", "o", "--out", "pic.gif")
    assert code == 2 and "unsupported picture format '.gif'" in one_error_line(err)


# 7 ------------------------------------------------------------------ timings


def _timings(scene: dict) -> dict:
    return Scene(scene).run(progress="quiet").summary["solve"]["solver_timings"]


def test_solver_timings_have_one_meaning():
    keys = {"assembly", "amg_setup", "factorization", "solve", "line_search", "setup", "total"}
    lin = {"mesh": {"box": {"size": [4, 1, 1], "cells": [8, 2, 2]}},
           "material": {"E": 1000.0, "nu": 0.3},
           "boundary": [{"region": {"side": "x-"}}],
           "load": [{"kind": "traction", "region": {"side": "x+"}, "traction": [1, 0, 0]}]}
    direct = _timings({**lin, "solver": {"linear": "direct"}})
    amg = _timings({**lin, "solver": {"linear": "amg"}})
    nh = _timings({**lin, "material": {"model": "neo-hookean", "E": 1000.0, "nu": 0.3},
                   "solver": {"linear": "direct", "load_steps": 2}})
    dyn = _timings({**lin, "material": {"E": 1000.0, "nu": 0.3, "density": 1.0},
                    "time": {"dt": 0.01, "t_end": 0.03}, "solver": {"linear": "amg"}})
    for t in (direct, amg, nh, dyn):
        assert set(t) == keys
        parts = sum(t[k] for k in keys - {"total"})
        assert t["setup"] > 0 and t["assembly"] > 0 and t["solve"] > 0
        assert t["total"] >= parts > 0
    assert direct["factorization"] > 0 and direct["amg_setup"] == 0.0
    assert nh["factorization"] > 0 and nh["amg_setup"] == 0.0
    assert amg["amg_setup"] > 0 and amg["factorization"] == 0.0
    assert dyn["amg_setup"] > 0 and dyn["factorization"] == 0.0
    doc = (Path(__file__).parents[1] / "docs" / "outputs.md").read_text()
    for k in keys:
        assert f"| `{k}` |" in doc, k


# 8 ------------------------------------------------------------------ --verbose


def test_verbose_lists_every_effect_built_and_every_step(tmp_path, capsys):
    dyn = BAR.replace("[[cut]]\nplane = {point = [2.5, 0.5, 0.5], normal = [1, 0, 0]}\n",
                      "[[cut]]\nplane = {point = [2.5, 0.5, 0.5], normal = [1, 0, 0]}\n"
                      "time = 0.02\n")
    dyn += '\n[time]\ndt = 0.01\nt_end = 0.03\n\n[[probe]]\nname = "tip"\npoint = [3.9, 0.5, 0.5]\n'
    scene = write(tmp_path, "dyn.toml", dyn)
    code, _, err = run_cli(capsys, "run", scene, "--out", tmp_path / "o", "--verbose")
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    built = s["effects"]["built"]
    assert code == 0 and {"mass", "newton", "progressive_cut", "probe", "gravity"} <= set(built)
    assert f"cutfem: effects built: {', '.join(built)}" in err.splitlines()
    assert "cutfem: built mass (lumped" in err and "cutfem: built probe (1 point(s))" in err
    assert "cutfem: cut[0] (progressive_cut, " in err
    lin = write(tmp_path, "lin.toml", BAR.replace(
        "[[cut]]\nplane = {point = [2.5, 0.5, 0.5], normal = [1, 0, 0]}\n", ""))
    code, _, err = run_cli(capsys, "run", lin, "--out", tmp_path / "l", "--verbose")
    assert code == 0
    assert any(line.startswith("cutfem: load step 1/1: linear solve, ")
               for line in err.splitlines()), err


# 9 ------------------------------------------------------------------ names


def test_the_material_names_of_the_docs_are_the_scenes(tmp_path):
    for name in ("linear", "stvk", "svk", "st-venant-kirchhoff", "saint-venant-kirchhoff",
                 "neo-hookean", "neohookean"):
        spec = cutfem.scene.validate_scene_dict({
            "mesh": {"box": {"size": [1, 1, 1], "cells": [1, 1, 1]}},
            "material": {"model": name, "E": 1.0, "nu": 0.3}})
        assert type(cutfem.make_material(spec.material.model, E=1.0, nu=0.3)) is \
            type(cutfem.make_material(name, E=1.0, nu=0.3))


def test_an_empty_field_list_is_an_error_not_all_fields():
    with pytest.raises(cutfem.SceneError, match=r"output\.fields: an empty list would write no "
                                                r"fields; leave the key out"):
        cutfem.scene.validate_scene_dict({
            "mesh": {"box": {"size": [1, 1, 1], "cells": [1, 1, 1]}},
            "material": {"E": 1.0, "nu": 0.3}, "output": {"fields": []}})


def test_the_inverted_tetrahedron_hint_names_what_exists(tmp_path, capsys):
    import meshio

    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    meshio.write(tmp_path / "inverted.vtu", meshio.Mesh(p, [("tetra", [[0, 2, 1, 3]])]))
    scene = write(tmp_path, "inv.toml", """
        [mesh]
        file = "inverted.vtu"

        [material]
        E = 1.0
        nu = 0.3

        [[boundary]]
        region = {side = "z-"}
        """)
    code, _, err = run_cli(capsys, "run", scene, "--out", tmp_path / "o")
    line = one_error_line(err)
    assert code == 2 and "mesh.file" in line and "mesh.orient = true" in line
    fixed = write(tmp_path, "fixed.toml", scene.read_text().replace(
        'file = "inverted.vtu"', 'file = "inverted.vtu"\norient = true'))
    assert run_cli(capsys, "run", fixed, "--out", tmp_path / "o", "--quiet")[0] == 0
    from cutfem.cli import build_parser

    args = build_parser().parse_args(["cut", "m.vtu", "s.obj", "--out", "d", "--orient"])
    assert args.orient is True
