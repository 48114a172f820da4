"""Parameter studies (docs/study.md): the study file, variants, the table, failures, the cache.

Physics check: a bar clamped at x = 0 with nu = 0 under a uniform end traction t is in uniaxial
stress, which P1 elements represent exactly: the end moves by u = t L / E, and the strain energy
is U = t^2 A L / (2 E). The tests vary E and t and compare every row with these values.
Everything here runs serially (no Dask); tests/test_study_dask.py starts the one local cluster.
"""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import cutfem
from cutfem.cli import main
from cutfem.errors import StudyError
from cutfem.study import load_study, read_results, run_study, validate_study_dict
from cutfem.study.quantities import SECTIONS, is_timing
from cutfem.study.variants import parse_key_path, scene_hash, set_value

L, A = 4.0, 1.0

BAR = {
    "mesh": {"box": {"size": [L, 1.0, 1.0], "cells": [4, 1, 1]}},
    "material": {"E": 1000.0, "nu": 0.0},
    "boundary": [{"region": {"side": "x-"}}],
    "load": [{"kind": "traction", "region": {"side": "x+"}, "traction": [2.0, 0.0, 0.0]}],
    "solver": {"linear": "direct"},
    "probe": [{"name": "tip", "point": [L, 0.5, 0.5]}],
}


def study_dict(**over) -> dict:
    d = {"scene": BAR,
         "vary": [{"key": "material.E", "values": [500.0, 1000.0, 4000.0]}],
         "collect": {"quantities": ["probes.tip.displacement[0]", "energy.strain",
                                    "counts.pieces", "timings.total"], "plots": False},
         "run": {"scheduler": "serial"}}
    d.update(over)
    return d


def write_study(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# --------------------------------------------------------------------------- the study file


def errors_of(d, **kw) -> list[str]:
    with pytest.raises(StudyError) as e:
        validate_study_dict(d, source="s.toml", **kw)
    return e.value.errors


def test_unknown_keys_name_the_key_path_with_a_suggestion():
    errs = errors_of(study_dict(colect={}))
    assert "s.toml: colect: unknown key; did you mean 'collect'?" in errs
    d = study_dict()
    d["vary"][0]["valeus"] = [1.0]
    errs = errors_of(d)
    assert "s.toml: vary[0].valeus: unknown key; did you mean 'values'?" in errs


def test_key_paths_are_checked_against_the_scene_schema_and_the_base_scene():
    def first(key):
        return errors_of(study_dict(vary=[{"key": key, "values": [1.0]}]))[0]

    assert first("material.EE") == ("s.toml: vary[0].key: 'material.EE': unknown key 'EE' in "
                                    "material; did you mean 'E'?")
    assert "index [1] out of range: load has 1 entry in the base scene" in first(
        "load[1].traction")
    assert "not a key path" in first("material..E")
    assert "is not a table" in first("material.E.x")


def test_a_bad_value_names_the_axis_and_the_value():
    errs = errors_of(study_dict(vary=[{"key": "material.E", "values": [1.0, -1.0]}]))
    assert errs == ["s.toml: vary[0].values[1]: material.E: expected a number (> 0), got -1.0"]
    errs = errors_of(study_dict(vary=[{"key": "material.E",
                                       "range": {"start": -1, "stop": 1, "num": 3}}]))
    assert errs[0].startswith("s.toml: vary[0].range (value 0: -1): material.E:")


def test_an_error_that_only_a_combination_makes_names_the_variant():
    scene = {**BAR, "discretization": {"integration": "fragment"}}
    errs = errors_of(study_dict(scene=scene, vary=[
        {"key": "discretization.integration", "values": ["fragment", "element"]},
        {"key": "discretization.min_fraction", "values": [0.01]}]))
    assert len(errs) == 1 and errs[0].startswith(
        "s.toml: variant 1 (discretization.integration = 'element', "
        "discretization.min_fraction = 0.01): discretization.min_fraction: only applies to")


def test_collect_and_run_are_checked_before_anything_runs():
    def first(**over):
        return errors_of(study_dict(**over))[0]

    assert "unknown key 'peices' in counts; did you mean 'pieces'?" in first(
        collect={"quantities": ["counts.peices"]})
    assert "no probe named 'top'" in first(collect={"quantities": ["probes.top.displacement"]})
    assert "did you mean 'timings'?" in first(collect={"quantities": ["timing.total"]})
    assert "did you mean 'local'?" in first(run={"scheduler": "locl"})
    assert "expected at least one [[vary]] axis" in first(vary=[])
    assert "zip needs axes of one length" in first(
        combine="zip", vary=[{"key": "material.E", "values": [1.0, 2.0]},
                             {"key": "material.nu", "values": [0.1]}])


def test_a_perturbed_mesh_needs_a_seed():
    scene = {**BAR, "mesh": {"box": {"size": [L, 1, 1], "cells": [4, 1, 1], "perturb": 0.1}}}
    errs = errors_of(study_dict(scene=scene))
    assert all("mesh.box.seed: a perturbed mesh in a study needs a seed" in e for e in errs)
    scene["mesh"]["box"]["seed"] = 3
    validate_study_dict(study_dict(scene=scene))


def test_an_inline_scene_is_validated_with_the_scene_rules():
    scene = {**BAR, "solver": {"rtoll": 1e-9}}
    errs = errors_of(study_dict(scene=scene))
    assert errs == ["s.toml [scene]: solver.rtoll: unknown key; did you mean 'rtol'?"]


def test_ranges_grid_and_zip():
    d = study_dict(vary=[{"key": "mesh.box.cells[0]", "range": {"start": 2, "stop": 8,
                                                               "num": 4}},
                         {"key": "material.E", "range": {"start": 1.0, "stop": 100.0,
                                                         "num": 3, "spacing": "log"}}])
    s = validate_study_dict(d)
    assert s.vary[0].values == (2, 4, 6, 8) and all(type(v) is int for v in s.vary[0].values)
    assert s.vary[1].values == (1.0, 10.0, 100.0)
    assert [tuple(v.parameters.values()) for v in s.variants][:4] == [
        (2, 1.0), (2, 10.0), (2, 100.0), (4, 1.0)]                   # last axis fastest
    assert len(s.variants) == 12
    assert s.variants[3].scene.mesh.box.cells == (4, 1, 1)
    z = validate_study_dict(study_dict(combine="zip", vary=[
        {"key": "material.E", "values": [1.0, 2.0]},
        {"key": "load[0].traction", "values": [[1, 0, 0], [2, 0, 0]], "name": "t"}]))
    assert [v.parameters for v in z.variants] == [
        {"material.E": 1.0, "t": [1, 0, 0]}, {"material.E": 2.0, "t": [2, 0, 0]}]


def test_set_value_copies_and_creates_missing_tables():
    out = set_value(BAR, parse_key_path("discretization.order"), 2)
    assert out["discretization"] == {"order": 2} and "discretization" not in BAR
    out = set_value(BAR, parse_key_path("load[0].traction[0]"), 5.0)
    assert out["load"][0]["traction"] == [5.0, 0.0, 0.0]
    assert BAR["load"][0]["traction"] == [2.0, 0.0, 0.0]


def test_the_hash_is_the_computation_not_the_file_location(tmp_path):
    from cutfem.scene import validate_scene_dict

    s1 = validate_scene_dict(BAR)
    assert scene_hash(s1) == scene_hash(validate_scene_dict(json.loads(json.dumps(BAR))))
    s2 = validate_scene_dict(set_value(BAR, ("material", "E"), 1000.0 + 1e-12))
    assert scene_hash(s1) != scene_hash(s2)
    # defaults filled in: writing a default explicitly is the same scene
    s3 = validate_scene_dict(set_value(BAR, ("solver", "rtol"), 1e-8))
    assert scene_hash(s1) == scene_hash(s3)
    # files by content: the same bytes elsewhere give the same hash, other bytes another
    mesh = cutfem.box_mesh((1, 1, 1), (1, 1, 1))
    import meshio

    for d in ("a", "b"):
        (tmp_path / d).mkdir()
        meshio.write(tmp_path / d / "m.vtu", meshio.Mesh(mesh.p.T, [("tetra", mesh.t.T)]))
    scenes = [validate_scene_dict({**BAR, "mesh": {"file": str(tmp_path / d / "m.vtu")}})
              for d in ("a", "b")]
    assert scene_hash(scenes[0]) == scene_hash(scenes[1])
    meshio.write(tmp_path / "b" / "m.vtu", meshio.Mesh(mesh.p.T * 2, [("tetra", mesh.t.T)]))
    assert scene_hash(scenes[0]) != scene_hash(scenes[1])


def test_every_known_quantity_key_is_in_a_real_summary():
    s = cutfem.Scene(BAR).run(progress="quiet").summary
    for section, keys in SECTIONS.items():
        if section == "energy":
            continue
        assert section in s, section
        for k in keys or ():
            assert k in s[section], f"{section}.{k}"


# --------------------------------------------------------------------------- running


def test_serial_study_table_matches_the_uniaxial_bar(tmp_path):
    axes = [{"key": "material.E", "values": [500.0, 1000.0, 4000.0]},
            {"key": "load[0].traction[0]", "name": "t", "values": [1.0, 3.0]}]
    d = study_dict(vary=axes)
    d["collect"] = {"quantities": ["probes.tip.displacement[0]", "energy.strain",
                                   "counts.pieces"]}
    r = run_study(d, out=tmp_path / "s")
    assert (r.computed, r.cached, r.failed) == (6, 0, 0)
    assert [(row["material.E"], row["t"]) for row in r.rows] == [
        (500.0, 1.0), (500.0, 3.0), (1000.0, 1.0), (1000.0, 3.0), (4000.0, 1.0), (4000.0, 3.0)]
    for row in r.rows:
        E, t = row["material.E"], row["t"]
        assert row["status"] == "ok" and row["error"] == ""
        assert math.isclose(row["probes.tip.displacement[0]"], t * L / E, rel_tol=1e-10)
        assert math.isclose(row["energy.strain"], t**2 * A * L / (2 * E), rel_tol=1e-10)
        assert row["counts.pieces"] == 1
    # the CSV holds the same numbers, exactly
    lines = (tmp_path / "s" / "results.csv").read_text().splitlines()
    head = lines[0].split(",")
    assert head == r.columns
    col = head.index("energy.strain")
    assert [float(x.split(",")[col]) for x in lines[1:]] == [row["energy.strain"]
                                                             for row in r.rows]
    assert read_results(tmp_path / "s")[2]["values"] == {"material.E": 1000.0, "t": 1.0}
    plots = sorted(p.name for p in (tmp_path / "s" / "plots").glob("*.png"))
    assert plots == sorted(f"{q}__{p}.png" for q in ("probes.tip.displacement_0_",
                                                     "energy.strain", "counts.pieces")
                           for p in ("material.E", "t"))
    # a rerun (here without plots) takes everything from the cache, with the same table
    again = run_study(study_dict(vary=axes), out=tmp_path / "s")
    assert (again.computed, again.cached) == (0, 6)
    assert same_table(r.rows, again.rows)


def same_table(a: list[dict], b: list[dict]) -> bool:
    """Rows equal in every column but the timings (floats compared exactly)."""
    keys = [k for k in a[0] if not is_timing(k)]
    return len(a) == len(b) and all(x[k] == y[k] for x, y in zip(a, b, strict=True)
                                    for k in keys)


SPLIT = """
[mesh]
box = {{ size = [4.0, 1.0, 1.0], cells = [4, 1, 1] }}

[material]
E = 1000.0
nu = 0.0

[[cut]]
plane = {{ point = [2.5, 0.5, 0.5], normal = [1.0, 0.0, 0.0], size = 0.3 }}

[[boundary]]
region = {{ side = "x-" }}

[[load]]
kind = "traction"
region = {{ side = "x+" }}
traction = [1.0, 0.0, 0.0]

[solver]
linear = "direct"
"""

SPLIT_STUDY = """
scene = "split.toml"

[[vary]]
key = "cut[0].plane.size"
name = "half_size"
values = [0.2, 0.3, 2.0, 0.4]      # 2.0 cuts the bar through: its end piece is free

[collect]
quantities = ["counts.pieces", "energy.strain", "probes.tip.displacement"]
plots = false
{outputs}
"""


def split_study(tmp_path: Path, outputs: bool = False) -> Path:
    (tmp_path / "split.toml").write_text(SPLIT.format() + """
[[probe]]
name = "tip"
point = [4.0, 0.5, 0.5]
""")
    return write_study(tmp_path, SPLIT_STUDY.format(
        outputs="outputs = true" if outputs else ""))


def test_a_failing_variant_is_recorded_and_the_others_finish(tmp_path, capsys):
    path = split_study(tmp_path, outputs=True)
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out), "--serial"]) == 0
    cap = capsys.readouterr()
    assert cap.out.count("\n") == 1 and "4 variant(s), 1 failed" in cap.out
    rows = read_results(out)
    assert [r["status"] for r in rows] == ["ok", "ok", "failed", "ok"]
    bad = rows[2]
    assert bad["error"].startswith("SingularSystemError: ") and "piece 1" in bad["error"]
    assert bad["counts.pieces"] is None and bad["energy.strain"] is None
    assert all(r["counts.pieces"] == 1 for r in rows if r["status"] == "ok")
    # a crack that ends inside every tetrahedron it crosses leaves each with one copy, which
    # integrates the whole tetrahedron: the bar is as stiff as the uncut one (1^2 A L / 2E)
    for i in (0, 1, 3):
        assert math.isclose(rows[i]["energy.strain"], A * L / 2000.0, rel_tol=1e-10)
    with open(out / "results.csv", newline="") as f:
        table = list(csv.reader(f))
    assert table[3][table[0].index("status")] == "failed"
    # the variants' usual outputs were kept (ok ones), the failed one has its record only
    ok = out / "variants" / rows[0]["hash"]
    assert (ok / "volume.pvd").is_file() and (ok / "summary.json").is_file()
    failed = out / "variants" / bad["hash"]
    assert json.loads((failed / "variant.json").read_text())["status"] == "failed"
    assert not (failed / "volume.pvd").exists()
    # the failure is cached (it is a property of the input): a rerun computes nothing
    assert main(["study", str(path), "--out", str(out), "--serial"]) == 0
    assert "0 run on" in capsys.readouterr().out


def test_a_killed_study_reruns_only_the_missing_variants(tmp_path):
    values = [round(1000.0 + 100 * i, 1) for i in range(8)]
    d = study_dict(vary=[{"key": "material.E", "values": values}])
    d["scene"] = {**BAR, "mesh": {"box": {"size": [L, 1.0, 1.0], "cells": [12, 3, 3]}}}
    d["collect"]["plots"] = False
    path = write_study(tmp_path, "")
    path.write_text(_toml(d))
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen([sys.executable, "-m", "cutfem.cli", "study", str(path), "--out",
                             str(out), "--serial", "--quiet"], env=env)
    def finished() -> int:            # complete records (not the hidden folders being built)
        return sum(not p.parent.name.startswith(".")
                   for p in (out / "variants").glob("*/variant.json"))

    try:
        deadline = time.monotonic() + 300
        while finished() < 3 and time.monotonic() < deadline:
            assert proc.poll() is None, "the study finished before it could be killed"
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    done = finished()
    assert 3 <= done < len(values)
    assert not (out / "results.csv").exists()
    r = run_study(path, out=out, scheduler="serial")
    assert (r.computed, r.cached) == (len(values) - done, done)
    for row in r.rows:                     # cached and recomputed rows alike: u = t L / E
        assert math.isclose(row["probes.tip.displacement[0]"], 2.0 * L / row["material.E"],
                            rel_tol=1e-9)


def _toml(d, prefix="") -> str:
    """A small TOML writer for the test studies (tables, arrays of tables, values)."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines, tables = [], []
    for k, v in d.items():
        if isinstance(v, dict) and k in ("scene", "collect", "run"):
            tables.append((k, v))
        elif isinstance(v, list) and v and isinstance(v[0], dict) and k == "vary":
            tables += [(f"[{k}]", x) for x in v]
        else:
            lines.append(f"{k} = {value(v)}")
    for k, v in tables:
        lines.append(f"[{k}]")
        lines += [f"{kk} = {value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def test_the_cli_reports_bad_studies_and_directories_in_one_line(tmp_path, capsys):
    bad = write_study(tmp_path, 'scene = "nothere.toml"\n[[vary]]\nkey = "material.E"\n'
                                'values = [1.0]\n[collect]\nquantities = ["counts.pieces"]\n')
    assert main(["study", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "scene: file 'nothere.toml' not found" in err
    other = tmp_path / "mine"
    other.mkdir()
    (other / "data.txt").write_text("keep me")
    good = split_study(tmp_path)
    assert main(["study", str(good), "--out", str(other), "--serial"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "was not written by cutfem study" in err
    assert (other / "data.txt").read_text() == "keep me"


def test_a_scheduler_that_is_not_there_fails_at_once(tmp_path, capsys):
    import socket

    with socket.socket() as s:                      # a port on which nothing listens
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    good = split_study(tmp_path)
    t0 = time.perf_counter()
    code = main(["study", str(good), "--out", str(tmp_path / "o"), "--scheduler",
                 f"tcp://127.0.0.1:{port}"])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1
    assert err.startswith(f"cutfem: error: scheduler tcp://127.0.0.1:{port}: cannot connect")
    assert elapsed < 10.0              # the default Dask connect timeout would be 30 s


def test_the_module_is_callable_and_the_docs_example_is_valid():
    here = Path(__file__).resolve().parents[1] / "docs" / "examples" / "study"
    s = load_study(here / "dcb_study.toml")
    assert len(s.variants) == 16 and s.parameters == ("a",)
    assert [v.labels["a"] for v in s.variants] == [20.0 + 4 * i for i in range(16)]
    fronts = [v.scene.cut[0].triangles.points[0][0] for v in s.variants]
    assert np.allclose(np.array(fronts), 100.0 - np.array([v.labels["a"] for v in s.variants]))
    assert callable(cutfem.study) and cutfem.study.run_study is run_study


def test_variants_with_the_same_scene_run_once(tmp_path, monkeypatch):
    import cutfem.study.runner as runner

    calls = []
    real = runner.run_variant
    monkeypatch.setattr(runner, "run_variant", lambda task: calls.append(task) or real(task))
    # 1000 and 1000.0 are the same scene; so is a default written out explicitly
    d = study_dict(vary=[{"key": "material.E", "values": [1000, 1000.0, 2000.0]}])
    r = run_study(d, out=tmp_path / "s")
    assert len(calls) == 2 and r.computed == 3
    assert r.rows[0]["hash"] == r.rows[1]["hash"] != r.rows[2]["hash"]
    assert r.rows[0]["energy.strain"] == r.rows[1]["energy.strain"]
