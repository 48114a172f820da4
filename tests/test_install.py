"""What ``pip install .`` installs, and the report run from that install outside the repository.

The wheel is built from the source tree (``pip wheel``; build isolation fetches setuptools and
wheel) and must hold one top-level package, ``cutfem``, with the validation suite as
``cutfem.validation`` (its benchmark JSON files included, which the report's Benchmarks section
reads). It is then installed without dependencies into a fresh virtual environment that sees the
system site-packages (the dependencies are there), and ``cutfem report --quick`` runs from a
temporary folder: it must import cutfem from the virtual environment, succeed, and write a
report with no failed section.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(cmd, cwd, timeout=1800, env=None):
    return subprocess.run([str(c) for c in cmd], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    src = out / "src"                  # a copy: the build writes build/ and *.egg-info into it
    shutil.copytree(ROOT, src, symlinks=True, ignore=shutil.ignore_patterns(
        ".git", "build", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis", "out"))
    r = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", out, src], cwd=out)
    if r.returncode != 0 and "satisfies the requirement" in r.stderr:
        pytest.skip(f"cannot fetch the build requirements: {r.stderr.strip()[-300:]}")
    assert r.returncode == 0, r.stderr[-3000:]
    (whl,) = out.glob("cutfem-*.whl")
    return whl


def _top_level(names: list[str]) -> set[str]:
    return {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}


def test_top_level_picks_the_packages_of_a_listing():
    assert _top_level(["cutfem/a.py", "validation/b.py", "x-1.dist-info/RECORD"]) == {
        "cutfem", "validation"}


@pytest.mark.slow
def test_the_wheel_installs_cutfem_and_nothing_else(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert _top_level(names) == {"cutfem"}
    for part in ("cutfem/validation/__init__.py", "cutfem/validation/report.py",
                 "cutfem/validation/cases/cantilever.py", "cutfem/validation/bench/_results.py",
                 "cutfem/validation/bench/bench_cut.json", "cutfem/cutting/embedded.py"):
        assert part in names, part
    top = next(n for n in names if n.endswith(".dist-info/top_level.txt"))
    assert zipfile.ZipFile(wheel).read(top).decode().split() == ["cutfem"]


@pytest.mark.slow
def test_cutfem_report_quick_runs_from_the_install_outside_the_repository(wheel, tmp_path):
    venv = tmp_path / "venv"
    assert _run([sys.executable, "-m", "venv", "--system-site-packages", venv],
                cwd=tmp_path).returncode == 0
    py, cli = venv / "bin" / "python", venv / "bin" / "cutfem"
    r = _run([py, "-m", "pip", "install", "--no-deps", "--no-index", "--ignore-installed", "-q",
              wheel], cwd=tmp_path)       # the system site-packages hold an editable cutfem
    assert r.returncode == 0, r.stderr[-3000:]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = _run([py, "-c", "import cutfem, cutfem.validation.report as v; "
              "print(cutfem.__file__); print(v.__file__)"], cwd=tmp_path, env=env)
    assert r.returncode == 0, r.stderr
    site = str(venv.resolve())
    assert all(line.startswith(site) for line in r.stdout.split()), r.stdout
    r = _run([cli, "report", "--quick", "--quiet", "--out", tmp_path / "report"], cwd=tmp_path,
             env=env, timeout=3600)
    assert r.returncode == 0, r.stderr[-3000:]
    md = (tmp_path / "report" / "report.md").read_text()
    assert "failed:" not in md and "Not run:" not in md          # no section failed or skipped
    conditioning = md.split("## Conditioning", 1)[1].split("\n## ", 1)[0]
    assert "conforming, TetGen" in conditioning                  # the conforming remesh ran
    bench = md.split("## Benchmarks", 1)[1]
    assert f"Folder: {site}" in bench and "(bench_cut.json)" in bench   # the installed figures
