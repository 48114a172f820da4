"""The ``cutfem`` command: run, render, cut; exit status, one-line errors, atomic outputs."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cutfem.cli import main
from cutfem.progress import Progress, bars_allowed

SCENE = """
[mesh]
box = { size = [2.0, 1.0, 1.0], cells = [2, 1, 1] }

[material]
E = 1000.0
nu = 0.3

[[cut]]
triangles = { points = [[1.1, -1, -1], [1.1, 3, -1], [1.1, -1, 3]], triangles = [[0, 1, 2]] }

[[boundary]]
region = { side = "x-" }

[[boundary]]
region = { side = "x+" }
displacement = [0.0, 0.0, 0.05]

[solver]
linear = "direct"
"""


@pytest.fixture
def scene_file(tmp_path) -> Path:
    p = tmp_path / "scene.toml"
    p.write_text(SCENE)
    return p


def test_run_writes_outputs_and_one_line(tmp_path, scene_file, capsys):
    out = tmp_path / "results" / "a"
    assert main(["run", str(scene_file), "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""                                 # not a terminal: no bars
    assert cap.out.count("\n") == 1 and "2 piece(s)" in cap.out
    s = json.loads((out / "summary.json").read_text())
    assert s["counts"]["pieces"] == 2 and s["scene_file"] == str(scene_file.resolve())
    assert (out / "volume.pvd").is_file() and (out / "surface_0000.vtp").is_file()


def test_quiet_and_verbose(tmp_path, scene_file, capsys):
    assert main(["run", str(scene_file), "--out", str(tmp_path / "q"), "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == ""
    assert main(["run", str(scene_file), "--out", str(tmp_path / "v"), "--verbose"]) == 0
    err = capsys.readouterr().err
    assert "cut[0] (cut, 1 triangles)" in err and "effects" in err


BAD = {
    "unknown key": (SCENE.replace('linear = "direct"', 'linear = "direct"\nrtoll = 1e-3'),
                    "solver.rtoll: unknown key"),
    "wrong type": (SCENE.replace("E = 1000.0", 'E = "stiff"'), "material.E"),
    "empty region": (SCENE.replace('side = "x+"', 'box = { min = [5, 5, 5], max = [6, 6, 6] }'),
                     "boundary[1].region"),
    "missing cut file": (SCENE.replace(
        "triangles = { points = [[1.1, -1, -1], [1.1, 3, -1], [1.1, -1, 3]], "
        "triangles = [[0, 1, 2]] }", 'surface = "nowhere.stl"'), "cut[0].surface"),
    "nan coordinate": (SCENE.replace("[1.1, 3, -1]", "[1.1, nan, -1]"), "cut[0].triangles"),
    "bad surface file": (SCENE.replace(
        "triangles = { points = [[1.1, -1, -1], [1.1, 3, -1], [1.1, -1, 3]], "
        "triangles = [[0, 1, 2]] }", 'surface = "junk.obj"'), "cut[0].surface"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_malformed_scene_exits_2_with_one_line(tmp_path, capsys, case):
    text, key = BAD[case]
    (tmp_path / "junk.obj").write_text("this is not a mesh\n")
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith("cutfem: error: ") and key in lines[0]
    assert cap.out == ""
    assert not out.exists()
    assert sorted(q.name for q in tmp_path.iterdir()) == ["bad.toml", "junk.obj"]


def test_failed_run_keeps_previous_output(tmp_path, scene_file, capsys):
    out = tmp_path / "out"
    assert main(["run", str(scene_file), "--out", str(out), "--quiet"]) == 0
    before = {q.name: q.read_bytes() for q in out.iterdir()}
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD["empty region"][0])
    assert main(["run", str(bad), "--out", str(out)]) == 2
    assert {q.name: q.read_bytes() for q in out.iterdir()} == before
    assert len(capsys.readouterr().err.splitlines()) == 1


def test_render_piece_and_displacement(tmp_path, scene_file, capsys):
    out = tmp_path / "o"
    assert main(["run", str(scene_file), "--out", str(out), "--quiet"]) == 0
    from PIL import Image

    for color in ("piece", "displacement"):
        png = tmp_path / f"{color}.png"
        assert main(["render", str(out), "--out", str(png), "--color", color, "--width", "320",
                     "--height", "240"]) == 0
        img = np.asarray(Image.open(png).convert("RGB"), dtype=float)
        assert img.shape == (240, 320, 3)
        coloured = np.abs(img - 255).sum(axis=2) > 30           # not the white background
        assert 0.05 < coloured.mean() < 0.9
    cap = capsys.readouterr()
    assert cap.err == ""
    assert main(["render", str(tmp_path / "none"), "--out", str(tmp_path / "x.png")]) == 2


def test_cut_subcommand_still_works(tmp_path, capsys):
    import meshio

    import cutfem

    mesh = cutfem.box_mesh((1, 1, 1), (1, 1, 1))
    meshio.write(tmp_path / "m.vtu", meshio.Mesh(mesh.p.T, [("tetra", mesh.t.T)]))
    meshio.write(tmp_path / "s.obj", meshio.Mesh(
        np.array([[0.5, -1, -1], [0.5, 3, -1], [0.5, -1, 3]]), [("triangle", [[0, 1, 2]])]))
    assert main(["cut", str(tmp_path / "m.vtu"), str(tmp_path / "s.obj"),
                 "--out", str(tmp_path / "c")]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["pieces"] == 2


def test_progress_bars_only_on_terminals(monkeypatch):
    class TTY(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.delenv("CI", raising=False)
    assert not bars_allowed(io.StringIO())
    assert bars_allowed(TTY())
    assert not Progress("quiet", stream=TTY()).show_bars
    monkeypatch.setenv("CI", "true")
    assert not bars_allowed(TTY())
    monkeypatch.setenv("CI", "0")
    stream = TTY()
    p = Progress("normal", stream=stream)
    with p.bar(3, "steps") as bar:
        for _ in range(3):
            bar.update()
    assert "steps" in stream.getvalue()                          # a real tqdm bar was drawn


@pytest.mark.skipif(shutil.which("cutfem") is None, reason="console script not installed")
def test_console_script_subprocess(tmp_path, scene_file):
    out = tmp_path / "sub"
    r = subprocess.run(["cutfem", "run", str(scene_file), "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stderr == "" and "wrote" in r.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD["unknown key"][0])
    r = subprocess.run([sys.executable, "-m", "cutfem.cli", "run", str(bad), "--out",
                        str(tmp_path / "b")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1
    assert "Traceback" not in r.stderr
