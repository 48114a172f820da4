"""Resource limits are input errors (issue 18 item 8): estimates checked before allocating.

* the 1e15-cell scene of the issue and a scene whose estimate is just over the machine's memory
  exit 2 with the estimate in a one-line message, allocating nothing (the child's peak resident
  memory is that of the imports) under an address-space limit that would stop a real attempt;
* with ``CUTFEM_MEMORY_LIMIT`` between the estimates of two nearby meshes, the larger is refused
  and the smaller runs; each layer's own check refuses just over its estimate and passes just
  under it (box mesh, mesh file, embedded mesh, cut, problem, direct solve);
* the Python API raises :class:`cutfem.ResourceError` (a CutfemError and a MemoryError), and a
  ``MemoryError`` that still happens becomes one naming what was being built;
* the estimates are within a factor 2 of peaks measured in fresh processes.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import cutfem
from cutfem.box_meshes import box_mesh_counts, box_mesh_footprint
from cutfem.cutting.distribution import soup_insertions
from cutfem.cutting.footprint import cut_footprint, uncut_footprint
from cutfem.cutting.soup import as_triangle_soup
from cutfem.errors import CutfemError, InputError, ResourceError
from cutfem.examples import plane_square
from cutfem.fem import LinearElastic, Problem
from cutfem.fem.footprint import (
    dof_count,
    linear_solve_footprint,
    problem_footprint,
    stiffness_nonzeros,
)
from cutfem.fem.linsolve import solve_linear
from cutfem.mesh_input import validation_footprint
from cutfem.resources import (
    LIMIT_VARIABLE,
    Footprint,
    building,
    cgroup_room,
    format_bytes,
    format_count,
    memory_limit,
    parse_size,
    require,
)
from cutfem.scene import Scene
from cutfem.scene.footprint import peak_stage, scene_footprint

ROOT = Path(__file__).resolve().parents[1]
GiB = 2**30

SCENE = """\
[mesh.box]
size = [1.0, 1.0, 1.0]
cells = {cells}

[material]
E = 200e9
nu = 0.3
density = 7850.0

[[boundary]]
region = {{side = "x-"}}

[[load]]
kind = "gravity"
acceleration = [0.0, -9.81, 0.0]
"""

#: Runs ``cutfem`` in a child that reports its own peak resident memory and CPU time (a child
#: of pytest cannot be told apart from earlier ones by ``RUSAGE_CHILDREN``), under an address
#: space limit: if a check failed to refuse, the child fails fast instead of filling the machine.
CHILD = """\
import json, resource, sys
from cutfem.cli import main
rc = main(sys.argv[2:])
hwm = [int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmHWM")]
ru = resource.getrusage(resource.RUSAGE_SELF)
json.dump({"hwm": hwm[0] if hwm else 0, "cpu": ru.ru_utime + ru.ru_stime}, open(sys.argv[1], "w"))
sys.exit(rc)
"""


def _write_scene(tmp_path: Path, cells, name: str = "scene.toml") -> Path:
    path = tmp_path / name
    path.write_text(SCENE.format(cells=list(cells)), encoding="utf-8")
    return path


def _cutfem(tmp_path: Path, args: list[str], limit: str | None = None,
            address_space: int = 3 * GiB):
    env = {k: v for k, v in os.environ.items() if k != LIMIT_VARIABLE}
    env["PYTHONPATH"] = str(ROOT)
    if limit is not None:
        env[LIMIT_VARIABLE] = limit
    stats = tmp_path / "child.json"

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    r = subprocess.run([sys.executable, "-c", CHILD, str(stats), *args], env=env,
                       capture_output=True, text=True, preexec_fn=cap, timeout=600)
    return r, json.loads(stats.read_text()) if stats.exists() else {}


def _scene_estimate(path: Path) -> int:
    scene = Scene.from_toml(path)
    box = scene.spec.mesh.box
    return peak_stage(scene_footprint(scene.spec, *box_mesh_counts(box.cells, box.pattern)))[0]


def _mem_total() -> int:
    for line in Path("/proc/meminfo").read_text().splitlines():
        if line.startswith("MemTotal:"):
            return int(line.split()[1]) * 1024
    pytest.skip("no /proc/meminfo")


# ----------------------------------------------------------------------------- the command line
def test_oversized_scene_exits_2_with_the_estimate(tmp_path):
    scene = _write_scene(tmp_path, [100000, 100000, 100000])
    r, stats = _cutfem(tmp_path, ["run", str(scene), "--out", str(tmp_path / "out")])
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    estimate = format_bytes(_scene_estimate(scene))
    assert lines[0].startswith("cutfem: error: ")
    assert f"needs about {estimate}" in lines[0] and "EiB" in estimate
    assert "box mesh of 1e15 cells" in lines[0] and "available" in lines[0]
    assert "internal error" not in r.stderr and "please report" not in r.stderr
    # nothing was allocated: the peak is the interpreter and its imports
    assert stats["hwm"] < 400 * 2**20, stats
    assert not (tmp_path / "out").exists()


def test_scene_just_over_the_machine_memory_exits_2(tmp_path):
    total = _mem_total()
    n = 8
    while _scene_estimate(_write_scene(tmp_path, [n, n, n])) <= total:
        n = int(n * 1.05) + 1
    scene = _write_scene(tmp_path, [n, n, n])
    estimate = _scene_estimate(scene)
    assert total < estimate < 1.2 * total             # just over the machine's memory
    r, stats = _cutfem(tmp_path, ["run", str(scene), "--out", str(tmp_path / "out")])
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert f"needs about {format_bytes(estimate)}" in r.stderr
    assert stats["hwm"] < 400 * 2**20, stats


def test_limit_between_two_meshes_refuses_the_larger_runs_the_smaller(tmp_path):
    small = _write_scene(tmp_path, [8, 8, 8], "small.toml")
    large = _write_scene(tmp_path, [8, 8, 9], "large.toml")
    e_small, e_large = _scene_estimate(small), _scene_estimate(large)
    limit = int((e_small * e_large) ** 0.5)
    assert 1.0 < limit / e_small < 1.05 and 1.0 < e_large / limit < 1.05
    r, _ = _cutfem(tmp_path, ["run", str(large), "--out", str(tmp_path / "large")], str(limit))
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip()
    assert "\n" not in line
    assert f"needs about {format_bytes(e_large)}" in line
    assert f"{format_bytes(limit)} available ({LIMIT_VARIABLE})" in line
    r, _ = _cutfem(tmp_path, ["run", str(small), "--out", str(tmp_path / "small"), "--quiet"],
                   str(limit))
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "small" / "summary.json").read_text())
    assert summary["counts"]["elements"] == 6 * 8**3


def test_memory_error_on_the_command_line_is_a_resource_error(tmp_path, monkeypatch, capsys):
    from cutfem import cli

    def out_of_memory(self, out=None, progress=None):
        raise MemoryError("Unable to allocate 7.11 PiB for an array with shape (100001,)")

    monkeypatch.setattr(Scene, "run", out_of_memory)
    assert cli.main(["run", str(_write_scene(tmp_path, [1, 1, 1])), "--out",
                     str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "internal error" not in err
    assert err.startswith("cutfem: error: out of memory while building cutfem run")
    assert "7.11 PiB" in err and "available" in err


# ----------------------------------------------------------------------------- the Python API
def test_python_api_raises_resource_error():
    with pytest.raises(ResourceError) as info:
        cutfem.box_mesh(cells=(100000, 100000, 100000))
    err = info.value
    assert isinstance(err, CutfemError) and isinstance(err, MemoryError)
    assert err.needed == box_mesh_footprint((100000,) * 3).peak
    assert err.available is not None and err.needed > err.available
    assert "box mesh of 1e15 cells (6e15 tetrahedra, 6tet) needs about" in str(err)
    with pytest.raises(ResourceError):
        Scene({"mesh": {"box": {"size": [1, 1, 1], "cells": [100000, 100000, 100000]}},
               "material": {"E": 1.0, "nu": 0.3},
               "boundary": [{"region": {"side": "x-"}}]}).run(progress="quiet")
    with pytest.raises(ResourceError, match="box mesh of 1e14 cells"):
        cutfem.box_mesh(size=(1, 1), cells=(10**7, 10**7))


def _just(monkeypatch, nbytes: float, over: bool) -> None:
    """Set the limit 2 % below (``over``: the estimate is just over it) or above ``nbytes``."""
    monkeypatch.setenv(LIMIT_VARIABLE, str(int(nbytes * (0.98 if over else 1.02))))


def test_each_layer_refuses_just_over_its_estimate(tmp_path, monkeypatch):
    cells = (6, 6, 6)
    fp = box_mesh_footprint(cells)
    _just(monkeypatch, fp.peak, over=True)
    with pytest.raises(ResourceError, match="box mesh of 216 cells"):
        cutfem.box_mesh(cells=cells)
    _just(monkeypatch, fp.peak, over=False)
    mesh = cutfem.box_mesh(cells=cells)
    m = mesh.t.shape[1]

    path = tmp_path / "m.vtu"
    import meshio

    meshio.write(path, meshio.Mesh(mesh.p.T, [("tetra", mesh.t.T)]))
    check = validation_footprint(mesh.p.shape[1], m).peak
    _just(monkeypatch, check, over=True)
    with pytest.raises(ResourceError, match=f"m.vtu: mesh of {m} tetrahedra"):
        cutfem.read_mesh(path)
    _just(monkeypatch, check, over=False)
    assert cutfem.read_mesh(path).t.shape[1] == m

    _just(monkeypatch, uncut_footprint(m).peak, over=True)
    with pytest.raises(ResourceError, match=f"embedded mesh of {m} tetrahedra"):
        cutfem.EmbeddedMesh(mesh)
    _just(monkeypatch, uncut_footprint(m).peak, over=False)
    emb = cutfem.EmbeddedMesh(mesh)

    surface = as_triangle_soup(plane_square((0.51, 0.49, 0.5), (0.3, 0.5, 0.81), 2.0))
    pairs = sum(len(v) for v in soup_insertions(emb, *surface).values())
    _just(monkeypatch, cut_footprint(pairs, m).peak, over=True)
    with pytest.raises(ResourceError, match=f"cut of .* elements \\({pairs} inserted pieces"):
        emb.cut(surface)
    _just(monkeypatch, cut_footprint(pairs, m).peak, over=False)
    assert emb.cut(surface).n_elements > m

    material = LinearElastic.from_E_nu(200e9, 0.3)
    setup = problem_footprint(emb.n_nodes, m, 2).peak
    _just(monkeypatch, setup, over=True)
    with pytest.raises(ResourceError, match=f"problem of {m} elements \\(P2"):
        Problem(emb, material, order=2)
    _just(monkeypatch, setup, over=False)
    prob = Problem(emb, material, order=2)

    monkeypatch.delenv(LIMIT_VARIABLE)
    K = prob.tangent(np.zeros(prob.n_dofs)) + 1e12 * _identity(prob.n_dofs)
    b = np.ones(prob.n_dofs)
    direct = linear_solve_footprint(K.shape[0], K.nnz, "direct").peak
    _just(monkeypatch, direct, over=True)
    with pytest.raises(ResourceError, match=f"direct solve of {prob.n_dofs} unknowns"):
        solve_linear(K, b, method="direct")
    _just(monkeypatch, direct, over=False)
    x, _ = solve_linear(K, b, method="direct")
    assert np.linalg.norm(K @ x - b) <= 1e-8 * np.linalg.norm(b)


def _identity(n: int):
    import scipy.sparse as sp

    return sp.identity(n, format="csr")


def test_memory_error_becomes_a_resource_error_naming_what():
    with pytest.raises(ResourceError) as info:
        with building("a test array of 1 EiB"):
            np.empty(2**60, dtype=np.uint8)
    msg = str(info.value)
    assert msg.startswith("out of memory while building a test array of 1 EiB (")
    assert "EiB" in msg and "available" in msg
    assert info.value.what == "a test array of 1 EiB"


# ----------------------------------------------------------------------------- the helpers
@pytest.mark.parametrize(("text", "value"), [
    ("123", 123), ("512K", 512 * 1024), ("1.5G", 3 * 2**29), ("2GiB", 2 * GiB),
    ("3m", 3 * 2**20), (" 4 T ", 4 * 2**40), ("1e6", 10**6), ("0", 0)])
def test_parse_size(text, value):
    assert parse_size(text) == value


@pytest.mark.parametrize("text", ["", "abc", "-1G", "1X", "1.5.2G", "G", "inf"])
def test_parse_size_rejects(text):
    with pytest.raises(InputError, match=LIMIT_VARIABLE):
        parse_size(text)


def test_bad_limit_variable_is_an_input_error(monkeypatch):
    monkeypatch.setenv(LIMIT_VARIABLE, "lots")
    with pytest.raises(InputError, match="CUTFEM_MEMORY_LIMIT: expected a number of bytes"):
        require(1, "anything")


def test_formats():
    assert format_bytes(512) == "512 B"
    assert format_bytes(1536) == "1.5 KiB"
    assert format_bytes(7.11 * 2**50) == "7.11 PiB"
    assert format_bytes(300 * 2**30) == "300 GiB"
    assert format_bytes(2**70) == "1 ZiB"
    assert [format_count(n) for n in (216, 999999, 10**15, 6.4e7)] == [
        "216", "999999", "1e15", "6.4e7"]


def test_limit_is_the_smallest_source(monkeypatch):
    monkeypatch.delenv(LIMIT_VARIABLE, raising=False)
    machine, source = memory_limit()
    assert machine is not None and source in ("available", "cgroup limit")
    monkeypatch.setenv(LIMIT_VARIABLE, "1M")
    assert memory_limit() == (2**20, LIMIT_VARIABLE)
    monkeypatch.setenv(LIMIT_VARIABLE, str(100 * machine))       # above: the machine's counts
    assert memory_limit()[0] <= machine * 1.5 and memory_limit()[1] != LIMIT_VARIABLE
    require(2**19, "half a MiB")
    monkeypatch.setenv(LIMIT_VARIABLE, "1M")
    with pytest.raises(ResourceError, match=r"^x needs about 1.5 MiB; 1 MiB available "
                                            r"\(CUTFEM_MEMORY_LIMIT\)$"):
        require(1.5 * 2**20, "x")


def _tree(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(text)


def test_cgroup_v2_and_v1_limits(tmp_path):
    _tree(tmp_path, {"v2/proc": "0::/user/job\n",
                     "v2/fs/user/job/memory.max": "max\n",
                     "v2/fs/user/job/memory.current": "100\n",
                     "v2/fs/user/memory.max": str(8 * GiB) + "\n",
                     "v2/fs/user/memory.current": str(3 * GiB) + "\n",
                     "v2/fs/user/memory.stat": f"anon 5\ninactive_file {GiB}\n"})
    assert cgroup_room(tmp_path / "v2/proc", tmp_path / "v2/fs") == 6 * GiB
    big = str(9223372036854771712)                                # v1's "no limit"
    _tree(tmp_path, {"v1/proc": "4:memory:/job\n3:cpu:/x\n",
                     "v1/fs/memory/job/memory.limit_in_bytes": str(2 * GiB),
                     "v1/fs/memory/job/memory.usage_in_bytes": str(GiB // 2),
                     "v1/fs/memory/memory.limit_in_bytes": big,
                     "v1/fs/memory/memory.usage_in_bytes": str(10 * GiB)})
    assert cgroup_room(tmp_path / "v1/proc", tmp_path / "v1/fs") == 3 * GiB // 2
    _tree(tmp_path, {"none/proc": "4:memory:/job\n",
                     "none/fs/memory/memory.limit_in_bytes": big})
    assert cgroup_room(tmp_path / "none/proc", tmp_path / "none/fs") is None
    assert cgroup_room(tmp_path / "missing", tmp_path) is None


def test_footprint_chaining():
    a, b = Footprint(10, 4), Footprint(8, 3)
    assert a.then(b) == Footprint(12, 7)
    assert b.then(a) == Footprint(13, 7)
    assert a + b == Footprint(18, 7)
    stages = [("one", a), ("two", b)]
    assert peak_stage(stages) == (12, "two")


# ----------------------------------------------------------------------------- the counts
@pytest.mark.parametrize("cells", [(3, 4, 5), (1, 1, 1), (6, 2, 3)])
@pytest.mark.parametrize("pattern", ["5tet", "6tet", "bcc"])
def test_box_mesh_counts_are_exact(cells, pattern):
    mesh = cutfem.box_mesh(cells=cells, pattern=pattern)
    assert box_mesh_counts(cells, pattern) == (mesh.p.shape[1], mesh.t.shape[1])


@pytest.mark.parametrize("pattern", ["2tri", "2tri-alt", "4tri"])
def test_box_mesh_counts_2d_are_exact(pattern):
    mesh = cutfem.box_mesh(size=(2.0, 1.0), cells=(7, 3), pattern=pattern)
    assert box_mesh_counts((7, 3), pattern) == (mesh.p.shape[1], mesh.t.shape[1])


@pytest.mark.parametrize("cells", [(6, 6, 6), (12, 3, 3), (8, 8, 2)])
@pytest.mark.parametrize("order", [1, 2])
def test_dof_and_nonzero_estimates_are_within_ten_percent(cells, order):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh(cells=cells))
    prob = Problem(emb, LinearElastic.from_E_nu(1.0, 0.3), order=order)
    nnz = prob.tangent(np.zeros(prob.n_dofs)).nnz
    dofs = dof_count(emb.n_nodes, emb.n_elements, order)
    est = stiffness_nonzeros(emb.n_nodes, emb.n_elements, order)
    if order == 1:
        assert dofs == prob.n_dofs
    assert abs(dofs / prob.n_dofs - 1) <= 0.1
    assert abs(est / nnz - 1) <= 0.1


# ----------------------------------------------------------------------------- against peaks
BENCH_CASES = [
    ["mesh", {"cells": [16, 16, 16], "pattern": "6tet"}],
    ["problem", {"cells": [12, 12, 12], "order": 1, "solver": "amg"}],
    ["problem", {"cells": [10, 10, 10], "order": 1, "solver": "direct"}],
    ["cut", {"cells": [8, 8, 8]}],
]


@pytest.mark.skipif(not os.access("/proc/self/clear_refs", os.W_OK),
                    reason="the peak resident memory cannot be reset here")
@pytest.mark.parametrize("case", BENCH_CASES, ids=lambda c: f"{c[0]}-{c[1]['cells'][0]}")
def test_estimates_within_a_factor_2_of_measured_peaks(case):
    out = subprocess.run([sys.executable, str(ROOT / "validation/bench/bench_memory.py"),
                          "--case", json.dumps(case)], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, check=True)
    rows = json.loads(out.stdout.strip().splitlines()[-1])
    assert rows and all(r["method"] == "rss" for r in rows)
    for r in rows:
        assert r["measured_mb"] > 0.5, r
        assert 0.5 <= r["ratio"] <= 2.0, r


def test_machine_figures_are_read_once_a_window(monkeypatch):
    """The cgroup files and MemAvailable are read at most once per
    MACHINE_FIGURES_SECONDS (a blade step checks its estimate every few milliseconds); with a
    window of 0 every call reads them, and the variable is read at every call either way."""
    import cutfem.resources as resources

    reads = []
    monkeypatch.setattr(resources, "cgroup_room", lambda: reads.append(1) or 3 * 2**30)
    monkeypatch.setattr(resources, "meminfo_available", lambda: 5 * 2**30)
    monkeypatch.setattr(resources, "_machine_figures", [-float("inf"), None])
    monkeypatch.delenv(LIMIT_VARIABLE, raising=False)
    monkeypatch.setattr(resources, "MACHINE_FIGURES_SECONDS", 3600.0)
    assert [memory_limit() for _ in range(5)] == [(3 * 2**30, "cgroup limit")] * 5
    assert len(reads) == 1
    monkeypatch.setenv(LIMIT_VARIABLE, "1M")
    assert memory_limit() == (2**20, LIMIT_VARIABLE) and len(reads) == 1
    monkeypatch.setattr(resources, "MACHINE_FIGURES_SECONDS", 0.0)
    for _ in range(3):
        memory_limit()
    assert len(reads) == 4
