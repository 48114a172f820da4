"""Tests of the TOML scene format (cutfem.scene.schema)."""

from __future__ import annotations

import copy
import re
import textwrap
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cutfem.errors import SceneError
from cutfem.scene import (
    BoxMeshSpec,
    GravityLoad,
    SceneSpec,
    SpringLoad,
    load_scene,
    scene_to_dict,
    validate_scene_dict,
)
from cutfem.scene.schema import OUTPUT_FIELDS

FULL_SCENE = """
[mesh]
box = { size = [200.0, 20.0, 10.0], cells = [40, 4, 2], pattern = "bcc" }

[material]
model = "st-venant-kirchhoff"
E = 70000.0
nu = 0.3
density = 2.7e-9

[discretization]
order = 2
integration = "fragment"

[[cut]]
plane = { point = [100.0, 10.0, 5.0], normal = [1.0, 0.0, 0.0] }

[[cut]]
surface = "crack.obj"
time = 0.5

[[cut]]
triangles = { points = [[0, 0, 0], [1, 0, 0], [0, 1, 0]], triangles = [[0, 1, 2]] }

[[boundary]]
region = { side = "x-" }

[[boundary]]
region = { box = { min = [190, 0, 0], max = [200, 20, 10] }, tolerance = 1e-3 }
displacement = [0.0, 1.0, 0.0]
components = ["y"]

[[load]]
kind = "gravity"
acceleration = [0.0, -9810.0, 0.0]

[[load]]
kind = "traction"
region = { plane = { point = [0, 20, 0], normal = [0, 1, 0] } }
traction = [0, -1, 0]

[[load]]
kind = "point"
point = [50, 10, 5]
force = [0, 0, -3]

[[load]]
kind = "spring"
a = [10, 10, 5]
b = [20, 10, 5]
stiffness = 1e3

[solver]
linear = "direct"
load_steps = 4

[time]
dt = 0.01
t_end = 1.0
scheme = "newmark"

[[probe]]
name = "left-tip"
point = [99.0, 10.0, 5.0]

[output]
every = 5
fields = ["displacement", "velocity", "stress"]
p2_output = true
"""

MINIMAL = {"mesh": {"box": {"size": [1, 1, 1], "cells": [2, 2, 2]}},
           "material": {"E": 1000.0, "nu": 0.25}}


def _write_surface(path):
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")


@pytest.fixture
def scene_dir(tmp_path):
    _write_surface(tmp_path / "crack.obj")
    (tmp_path / "scene.toml").write_text(FULL_SCENE)
    return tmp_path


def _scene(**sections):
    d = copy.deepcopy(MINIMAL)
    d.update(sections)
    return d


def _error(d, tmp_path=None) -> str:
    with pytest.raises(SceneError) as info:
        validate_scene_dict(d, source="scene.toml", base_dir=tmp_path)
    return str(info.value)


def test_full_scene_loads_with_defaults(scene_dir):
    spec = load_scene(scene_dir / "scene.toml")
    assert isinstance(spec, SceneSpec) and spec.dynamic
    assert spec.mesh.box == BoxMeshSpec(size=(200.0, 20.0, 10.0), cells=(40, 4, 2),
                                        pattern="bcc")
    assert spec.material.model == "svk"
    assert spec.material.mu == pytest.approx(70000.0 / 2.6)
    assert spec.material.lam == pytest.approx(70000.0 * 0.3 / (1.3 * 0.4))
    assert spec.discretization.min_fraction == 1e-3
    assert spec.cut[0].plane.size is None and spec.cut[0].carve is False
    assert spec.cut[1].surface == (scene_dir / "crack.obj").resolve()
    assert spec.cut[1].time == 0.5
    assert spec.boundary[0].displacement == (0.0, 0.0, 0.0)
    assert spec.boundary[0].components == ("x", "y", "z")
    assert spec.boundary[1].region.tolerance == 1e-3
    assert [load.kind for load in spec.load] == ["gravity", "traction", "point", "spring"]
    assert isinstance(spec.load[3], SpringLoad) and spec.load[3].rest_length is None
    assert spec.solver.linear == "direct" and spec.solver.max_newton == 25
    assert spec.time.scheme == "newmark"
    assert spec.output.every == 5 and spec.output.surface is True
    with pytest.raises(AttributeError):
        spec.solver.rtol = 1.0  # frozen


def test_minimal_scene_defaults():
    spec = validate_scene_dict(MINIMAL)
    assert spec.material.model == "linear" and spec.material.density is None
    assert spec.discretization.order == 1 and spec.discretization.integration == "element"
    assert spec.cut == () and spec.load == () and spec.time is None
    assert spec.output.fields == tuple(f for f in OUTPUT_FIELDS
                                       if f not in ("velocity", "error_estimate"))
    assert spec.solver.free_pieces == "error"


def test_dump_roundtrip(scene_dir):
    spec = load_scene(scene_dir / "scene.toml")
    dumped = scene_to_dict(spec)
    assert "lam" not in dumped["material"] and dumped["material"]["E"] == 70000.0
    assert validate_scene_dict(dumped) == spec
    import json

    json.dumps(dumped, allow_nan=False)
    lame = validate_scene_dict(_scene(material={"lam": 2.0, "mu": 1.0}))
    assert lame.material.E == pytest.approx(1.0 * (6 + 2) / 3)
    assert validate_scene_dict(scene_to_dict(lame)) == lame


def test_python_built_scene_accepts_numpy():
    d = _scene(load=[{"kind": "gravity", "acceleration": np.array([0.0, 0.0, -9.81])}])
    d["material"]["density"] = np.float64(1.0)
    d["mesh"]["box"]["cells"] = np.array([1, 2, 3])
    spec = validate_scene_dict(d)
    assert spec.load[0] == GravityLoad(acceleration=(0.0, 0.0, -9.81))
    assert spec.mesh.box.cells == (1, 2, 3)


@pytest.mark.parametrize("sections, expected", [
    # unknown keys, with a suggestion
    ({"materail": {}}, r"materail: unknown key; did you mean 'material'\?"),
    ({"solver": {"rtoll": 1e-6}}, r"solver\.rtoll: unknown key; did you mean 'rtol'\?"),
    ({"load": [{"kind": "gravity", "acceleration": [0, 0, 1], "accel": 1}]},
     r"load\[0\]\.accel: unknown key"),
    # wrong types and counts
    ({"load": [{"kind": "point", "point": [0, 0, 0], "force": [1, 2, 3]},
               {"kind": "gravity", "acceleration": [0, -9.81]}]},
     r"load\[1\]\.acceleration: expected 3 numbers, got 2"),
    ({"discretization": {"order": 3}}, r"discretization\.order: expected one of \[1, 2\], got 3"),
    ({"discretization": {"order": 1.0}}, r"discretization\.order: expected an integer"),
    ({"solver": {"load_steps": True}}, r"solver\.load_steps: expected an integer, got a bool"),
    ({"output": {"fields": "stress"}}, r"output\.fields: expected a list of field names"),
    ({"material": {"model": "neohooke", "E": 1.0, "nu": 0.3}},
     r"material\.model: expected one of .* did you mean 'neo-hookean'\?"),
    ({"boundary": [{"region": {"side": "x"}}]}, r"boundary\[0\]\.region\.side: expected one of"),
    ({"boundary": {"region": {"side": "x-"}}}, r"boundary: expected an array of tables"),
    ({"load": [{"kind": "magnet"}]}, r"load\[0\]\.kind: expected one of 'gravity'"),
    ({"solver": {"linear": "AMG"}}, r"solver\.linear: .* got 'AMG'; did you mean 'amg'\?"),
    # missing required values
    ({"load": [{"kind": "spring", "a": [0, 0, 0], "b": [1, 0, 0]}]},
     r"load\[0\]\.stiffness: missing required key"),
    ({"load": [{"acceleration": [0, 0, 1]}]}, r"load\[0\]\.kind: missing required key"),
    ({"material": {"E": 1.0}}, r"material\.nu: missing required key \(given E\)"),
    ({"mesh": {}}, r"mesh: expected exactly one of box, file; got none"),
    ({"time": {"dt": 0.1}, "material": {"E": 1, "nu": 0.2, "density": 1}},
     r"time\.t_end: missing required key"),
    # ranges
    ({"material": {"E": 1.0, "nu": 0.5}}, r"material\.nu: expected a number \(> -1, < 0\.5\)"),
    ({"material": {"E": -1.0, "nu": 0.2}}, r"material\.E: expected a number \(> 0\)"),
    ({"mesh": {"box": {"size": [1, 0, 1], "cells": [1, 1, 1]}}},
     r"mesh\.box\.size: expected 3 positive numbers"),
    ({"mesh": {"box": {"size": [1, 1, 1], "cells": [1, 0, 1]}}},
     r"mesh\.box\.cells\[1\]: expected an integer \(>= 1\), got 0"),
    ({"cut": [{"plane": {"point": [0, 0, 0], "normal": [0, 0, 0]}}]},
     r"cut\[0\]\.plane\.normal: expected a non-zero vector"),
    # impossible combinations
    ({"cut": [{"plane": {"point": [0, 0, 0], "normal": [1, 0, 0]}, "time": 1.0}]},
     r"cut\[0\]\.time: a cut time needs a \[time\] section"),
    ({"material": {"E": 1.0, "nu": 0.3, "lam": 1.0, "mu": 1.0}},
     r"material: give either E and nu or lam and mu, not both"),
    ({"material": {}}, r"material: missing elastic constants"),
    ({"time": {"dt": 0.1, "t_end": 1.0}}, r"material\.density: missing: dynamics"),
    ({"load": [{"kind": "gravity", "acceleration": [0, 0, -1]}]},
     r"material\.density: missing: the gravity load load\[0\] needs a density"),
    ({"mesh": {"box": {"size": [1, 1, 1], "cells": [1, 1, 1]}, "file": "m.vtu"}},
     r"mesh: expected exactly one of box, file; got box and file"),
    ({"cut": [{"plane": {"point": [0, 0, 0], "normal": [1, 0, 0]}, "carve": True}]},
     r"cut\[0\]\.carve: a plane is not a closed surface"),
    ({"cut": [{"triangles": {"points": [[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                             "triangles": [[0, 1, 3]]}}]},
     r"cut\[0\]\.triangles\.triangles\[0\]: index 3 out of range"),
    ({"discretization": {"min_fraction": 0.1}},
     r"discretization\.min_fraction: only applies to integration = \"fragment\""),
    ({"output": {"p2_output": True}}, r"output\.p2_output: needs discretization\.order = 2"),
    ({"output": {"fields": ["velocity"]}}, r"output\.fields: velocity is only available"),
    ({"probe": [{"name": "a", "point": [0, 0, 0]}, {"name": "a", "point": [1, 0, 0]}]},
     r"probe\[1\]\.name: duplicate probe name 'a'"),
    ({"boundary": [{"region": {"box": {"min": [1, 0, 0], "max": [0, 1, 1]}}}]},
     r"boundary\[0\]\.region\.box: expected min <= max"),
    ({"boundary": [{"region": {"side": "x-"}, "components": ["x", "x"]}]},
     r"boundary\[0\]\.components: expected distinct components"),
])
def test_errors_name_the_key_path(sections, expected):
    message = _error(_scene(**sections))
    assert message.startswith("scene.toml: ")
    assert re.search(expected, message), message


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "+nan"])
def test_non_finite_numbers_rejected(tmp_path, value):
    path = tmp_path / "scene.toml"
    path.write_text(textwrap.dedent(f"""
        [mesh]
        box = {{ size = [1, 1, 1], cells = [1, 1, 1] }}
        [material]
        E = 1.0
        nu = 0.3
        [[load]]
        kind = "point"
        point = [0, 0, 0]
        force = [0, {value}, 0]
    """))
    assert tomllib.loads(path.read_text())["load"][0]["force"][1] != 0  # tomllib parses it
    with pytest.raises(SceneError, match=r"load\[0\]\.force\[1\]: expected a finite number"):
        load_scene(path)


def test_missing_files_resolved_relative_to_scene(tmp_path):
    sub = tmp_path / "scenes"
    sub.mkdir()
    (sub / "scene.toml").write_text(
        '[mesh]\nfile = "part.msh"\n[material]\nE = 1.0\nnu = 0.3\n')
    with pytest.raises(SceneError, match=r"mesh\.file: file 'part\.msh' not found") as info:
        load_scene(sub / "scene.toml")
    assert str(sub / "part.msh") in str(info.value)
    (sub / "part.msh").write_text("")
    assert load_scene(sub / "scene.toml").mesh.file == (sub / "part.msh").resolve()
    d = _scene(cut=[{"surface": "nope.stl"}])
    assert "cut[0].surface: file 'nope.stl' not found" in _error(d, tmp_path)


def test_bad_toml_and_missing_file(tmp_path):
    (tmp_path / "bad.toml").write_text("[mesh\n")
    with pytest.raises(SceneError, match="bad.toml: invalid TOML"):
        load_scene(tmp_path / "bad.toml")
    with pytest.raises(SceneError, match="cannot read"):
        load_scene(tmp_path / "absent.toml")


def test_strings_are_never_evaluated(tmp_path, monkeypatch):
    import builtins
    import os

    calls = []
    monkeypatch.setattr(os, "system", lambda cmd: calls.append(cmd))
    monkeypatch.setattr(builtins, "eval", lambda *a: calls.append(a))
    evil = "__import__('os').system('touch pwned')"
    path = tmp_path / "scene.toml"
    path.write_text(f'[mesh]\nbox = {{ size = [1, 1, 1], cells = [1, 1, 1] }}\n'
                    f'[material]\nE = "{evil}"\nnu = 0.3\n')
    with pytest.raises(SceneError, match=r"material\.E: expected a number, got a string"):
        load_scene(path)
    with pytest.raises(SceneError, match=r"boundary\[0\]\.region\.side: expected one of"):
        validate_scene_dict(_scene(boundary=[{"region": {"side": evil}}]))
    assert calls == [] and not (tmp_path / "pwned").exists()


def test_all_errors_are_collected():
    d = _scene(solver={"rtol": "x", "max_newton": 0})
    with pytest.raises(SceneError) as info:
        validate_scene_dict(d)
    assert len(info.value.errors) == 2 and "1 more" in str(info.value)


def _tables(node, path=""):
    """Every (path, table) of a scene dict, including tables inside arrays of tables."""
    if isinstance(node, dict):
        yield path, node
        for key, value in node.items():
            yield from _tables(value, f"{path}.{key}" if path else key)
    elif isinstance(node, list):
        for i, value in enumerate(node):
            if isinstance(value, dict):
                yield from _tables(value, f"{path}[{i}]")


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data(), key=st.from_regex(r"[A-Za-z][A-Za-z0-9_-]{0,12}", fullmatch=True),
       value=st.one_of(st.integers(), st.text(max_size=5), st.booleans(),
                       st.lists(st.floats(allow_nan=False), max_size=3)))
def test_unknown_keys_anywhere_rejected(scene_dir, data, key, value):
    scene = tomllib.loads(FULL_SCENE)
    tables = list(_tables(scene))
    path, table = data.draw(st.sampled_from(tables))
    key = "zz" + key  # no key of the schema starts with "zz"
    table[key] = value
    with pytest.raises(SceneError) as info:
        validate_scene_dict(scene, source="scene.toml", base_dir=scene_dir)
    full = f"{path}.{key}" if path else key
    assert f"scene.toml: {full}: unknown key" in str(info.value)


def _schema_keys(t, path=""):
    """Every (path, key) of the schema."""
    from cutfem.scene.schema import Table, Tables, Tagged

    if isinstance(t, Tables):
        t = t.table
    if isinstance(t, Tagged):
        for variant in t.variants.values():
            yield from _schema_keys(variant, path)
        return
    if isinstance(t, Table):
        for name, key in t.keys.items():
            yield path, name
            yield from _schema_keys(key.type, f"{path}.{name}" if path else name)


def _doc_blocks():
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "scene.md").read_text()
    return text, re.findall(r"```toml\n(.*?)```", text, flags=re.S)


def test_docs_cover_every_key():
    from cutfem.scene.schema import SCENE_SCHEMA

    text, _ = _doc_blocks()
    missing = sorted(f"{p}.{k}" for p, k in _schema_keys(SCENE_SCHEMA)
                     if f"`{k}`" not in text and f"`[{k}]`" not in text
                     and f"`[[{k}]]`" not in text)
    assert not missing, f"keys not documented in docs/scene.md: {missing}"


def test_docs_examples_are_valid():
    _, blocks = _doc_blocks()
    assert len(blocks) > 10
    for block in blocks:
        tomllib.loads(block)
    spec = validate_scene_dict(tomllib.loads(blocks[-1]))  # the complete example
    assert spec.dynamic and len(spec.cut) == 2 and spec.output.p2_output
