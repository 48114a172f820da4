"""Docs that cannot rot: every fenced snippet of README.md and docs/*.md is run as written.

* ``toml``: a complete scene (it has ``[mesh]`` and ``[material]``) is validated and run; a
  study file (it has ``[[vary]]``) is validated with every variant's scene; a fragment (a few
  sections) is validated inside a small base scene.
* ``sh`` / ``bash``: every ``cutfem ...`` line is run by the ``cutfem`` command (in-process) in
  a fresh directory holding the fixture files the docs name (``scene.toml``, ``bad.toml``,
  ``bar.toml``, ``meshes/bracket.msh``, ``crack.stl``, ``outline.stl``, ``docs/examples/``, an
  output directory ``DIR``); it must exit 0. Other commands (installs, benchmarks) must be
  opted out.
* ``python``: executed in such a directory; the Python snippets of one file share one
  namespace in order (a snippet may continue the one before it), so a snippet's test runs the
  file's earlier Python snippets first.
* ``text`` blocks with ``$ `` prompts are transcripts: each ``$ cutfem ...`` is run and its
  output must be the lines that follow; ``$ echo $?`` the exit status.
* Other ``text`` blocks are not run; a fence without a language is an error.

A snippet opts out only with a visible line right above its fence, ``*Not run by the docs test:
REASON.*``; ``<!-- docs-test: slow -->`` marks one as slow (``pytest -m slow``). The defaults
of the tables of docs/scene.md are compared with the schema's, and every ``cutfem.x.y`` name in
backticks must exist.
"""

from __future__ import annotations

import contextlib
import copy
import importlib
import io
import re
import shlex
import shutil
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import cutfem
from cutfem.cli import main
from cutfem.scene import SCENE_SCHEMA, Scene, validate_scene_dict
from cutfem.scene.validator import Tables, Tagged
from cutfem.study.schema import validate_study_dict

ROOT = Path(__file__).parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```([^\n`]*)\n(.*?)^```[ \t]*$", re.S | re.M)
SKIP = re.compile(r"^\*Not run by the docs test: (?P<reason>.+)\*$", re.S)
SLOW = "<!-- docs-test: slow -->"
RUN_LANGS = {"toml", "sh", "bash", "python"}
TEXT_LANGS = {"text"}


@dataclass(frozen=True)
class Snippet:
    """One fenced block of a markdown file."""

    path: Path
    line: int
    lang: str
    text: str
    skip: str | None = None          # the reason given by the opt-out marker
    slow: bool = False

    @property
    def id(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def snippets(path: Path, text: str | None = None) -> list[Snippet]:
    """The fenced blocks of a markdown file with their markers."""
    text = path.read_text() if text is None else text
    out = []
    for m in FENCE.finditer(text):
        before = text[:m.start()].rstrip("\n").split("\n\n")[-1].strip()
        skip = SKIP.match(before)
        out.append(Snippet(path, text[:m.start()].count("\n") + 1, m.group(1).strip(),
                           m.group(2), skip.group("reason").strip() if skip else None,
                           before.endswith(SLOW)))
    return out


ALL = [s for p in DOCS for s in snippets(p)]


def _runnable(s: Snippet) -> bool:
    return s.skip is None and (s.lang in RUN_LANGS or (s.lang == "text"
                                                       and s.text.startswith("$ ")))


def python_before(s: Snippet) -> list[Snippet]:
    """The Python snippets of the same file above ``s`` (which ``s`` may continue)."""
    return [o for o in ALL if o.path == s.path and o.line < s.line and o.lang == "python"
            and o.skip is None] if s.lang == "python" else []


def _param(s: Snippet):
    slow = s.slow or any(o.slow for o in python_before(s))
    return pytest.param(s, id=s.id, marks=[pytest.mark.slow] if slow else [])


# --------------------------------------------------------------------------- fixture files

SCENE = """\
[mesh]
box = { size = [4.0, 1.0, 1.0], cells = [4, 1, 1] }

[material]
E = 1000.0
nu = 0.3
density = 1.0

[[boundary]]
region = { side = "x-" }

[[load]]
kind = "traction"
region = { side = "x+" }
traction = [1.0, 0.0, 0.0]

[solver]
linear = "direct"
"""

BAR = """\
[mesh]
box = { size = [4.0, 1.0, 1.0], cells = [4, 1, 1] }

[material]
E = 1000.0
nu = 0.3
density = 1.0

[[cut]]
plane = { point = [2.5, 0.5, 0.5], normal = [1.0, 0.0, 0.0] }

[[boundary]]
region = { side = "x-" }

[[load]]
kind = "gravity"
acceleration = [0.0, 0.0, -9.81]
"""


def _box_surface(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """A closed, outward-oriented triangulated box."""
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    p = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], float)
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    t = [tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))]
    return p, np.array(t)


@pytest.fixture(scope="session")
def fixture_dir(tmp_path_factory) -> Path:
    """The files the documented commands and snippets name, and an output directory DIR."""
    import meshio

    d = tmp_path_factory.mktemp("docs-fixture")
    (d / "scene.toml").write_text(SCENE)
    (d / "bad.toml").write_text(SCENE.replace('linear = "direct"',
                                              'linear = "direct"\nrtoll = 1e-3'))
    (d / "bar.toml").write_text(BAR)
    (d / "meshes").mkdir()
    box = cutfem.box_mesh((200.0, 20.0, 10.0), (10, 2, 1))
    meshio.write(d / "meshes" / "bracket.msh", meshio.Mesh(box.p.T, [("tetra", box.t.T)]),
                 file_format="gmsh22", binary=False)
    crack = np.array([[100.0, -1.0, -1.0], [100.0, 30.0, -1.0], [100.0, -1.0, 30.0]])
    meshio.write(d / "crack.stl", meshio.Mesh(crack, [("triangle", [[0, 1, 2]])]))
    pts, tris = _box_surface((20.0, 2.0, 2.0), (180.0, 18.0, 8.0))
    meshio.write(d / "outline.stl", meshio.Mesh(pts, [("triangle", tris)]))
    shutil.copytree(ROOT / "docs" / "examples", d / "docs" / "examples")
    Scene.from_toml(d / "scene.toml").run(out=d / "DIR", progress="quiet")
    return d


@pytest.fixture
def workdir(fixture_dir, tmp_path, monkeypatch) -> Path:
    """A fresh copy of the fixture files, made the current directory."""
    w = tmp_path / "work"
    shutil.copytree(fixture_dir, w)
    monkeypatch.chdir(w)
    return w


# --------------------------------------------------------------------------- runners

#: The scene a TOML fragment is validated in (it has what every documented fragment needs).
BASE = {"mesh": {"box": {"size": [200.0, 20.0, 10.0], "cells": [40, 4, 2]}},
        "material": {"E": 70000.0, "nu": 0.3, "density": 2.7e-9},
        "time": {"dt": 0.1, "t_end": 1.0}}


def run_toml(text: str, where: Path) -> None:
    data = tomllib.loads(text)
    if "vary" in data:
        validate_study_dict(data, source="snippet", base_dir=where)
        return
    if "mesh" in data and "material" in data:
        Scene(validate_scene_dict(data, source="snippet", base_dir=where)).run(
            progress="quiet")
        return
    base = copy.deepcopy(BASE)
    if "adapt" in data:                                # adaptive refinement is static
        del base["time"]
    validate_scene_dict({**base, **data}, source="snippet", base_dir=where)


def cutfem_command(line: str) -> tuple[int, str]:
    """Run one ``cutfem ...`` command line; its status and its output (stdout then stderr)."""
    argv = shlex.split(line, comments=True)
    assert argv and argv[0] == "cutfem", f"not a cutfem command: {line!r}"
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv[1:])
        except SystemExit as exc:                         # --help, --version
            code = exc.code if isinstance(exc.code, int) else 1
    return code, out.getvalue() + err.getvalue()


def run_shell(text: str) -> None:
    for line in text.splitlines():
        if shlex.split(line, comments=True):
            code, output = cutfem_command(line)
            assert code == 0, f"{line!r} exited {code}: {output}"


def run_python(text: str, name: str, namespace: dict | None = None) -> None:
    exec(compile(text, name, "exec"), {"__name__": "__docs__"} if namespace is None
         else namespace)


def run_transcript(text: str) -> None:
    """``$ command`` lines, each followed by its expected output."""
    status = None
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        assert lines[i].startswith("$ "), f"a transcript line without a prompt: {lines[i]!r}"
        command = lines[i][2:].strip()
        expected = []
        i += 1
        while i < len(lines) and not lines[i].startswith("$ "):
            expected.append(lines[i])
            i += 1
        if command == "echo $?":
            assert expected == [str(status)], f"exit status {status}, documented {expected}"
            continue
        status, output = cutfem_command(command)
        assert output.splitlines() == expected, f"{command!r} printed:\n{output}"


def run_snippet(s: Snippet, where: Path) -> None:
    if s.lang == "toml":
        run_toml(s.text, where)
    elif s.lang in ("sh", "bash"):
        run_shell(s.text)
    elif s.lang == "python":
        run_python(s.text, s.id)
    elif s.lang == "text" and s.text.startswith("$ "):
        run_transcript(s.text)


# --------------------------------------------------------------------------- the tests


def test_every_fence_has_a_known_language():
    bad = [s.id for s in ALL if s.lang not in RUN_LANGS | TEXT_LANGS]
    assert not bad, f"fences without a known language (toml, sh, bash, python, text): {bad}"


def test_every_opt_out_gives_a_reason():
    for s in ALL:
        if s.skip is not None:
            assert len(s.skip.split()) >= 4, f"{s.id}: the opt-out needs a reason"


@pytest.mark.parametrize("snippet", [_param(s) for s in ALL if _runnable(s)])
def test_snippet_runs_as_written(snippet: Snippet, workdir):
    if snippet.lang == "python":
        namespace = {"__name__": "__docs__"}
        for earlier in python_before(snippet):
            run_python(earlier.text, earlier.id, namespace)
        run_python(snippet.text, snippet.id, namespace)
    else:
        run_snippet(snippet, workdir)


def test_the_docs_are_checked():
    """How much of the docs the test runs (a guard against a parser that finds nothing)."""
    run = [s for s in ALL if s.skip is None and s.lang in RUN_LANGS]
    assert len(run) >= 25
    assert {s.lang for s in run} >= {"toml", "sh", "python"}
    assert any(s.lang == "text" and s.text.startswith("$ ") for s in ALL)


BROKEN = '''
Some text.

```toml
[solver]
rtoll = 1e-3
```

```python
import cutfem
cutfem.no_such_function()
```

```sh
cutfem run missing.toml --out out
```

```text
$ cutfem run bad.toml --out results
cutfem: error: bad.toml: something else
```

*Not run by the docs test: because.*

```python
raise SystemExit("opted out, never run")
```
'''


def test_a_broken_snippet_fails(workdir):
    """Each kind of broken snippet makes the runner fail; a short opt-out reason is refused."""
    found = snippets(ROOT / "BROKEN.md", BROKEN)
    assert [s.lang for s in found] == ["toml", "python", "sh", "text", "python"]
    assert found[-1].skip == "because." and all(s.skip is None for s in found[:-1])
    for s in found[:-1]:
        with pytest.raises((AssertionError, cutfem.CutfemError, AttributeError)):
            run_snippet(s, workdir)


# --------------------------------------------------------------------------- defaults


def _schema_table(context: str):
    """The schema table a table of docs/scene.md documents, by its heading."""
    names = {"mesh": ("mesh",), "mesh.box": ("mesh", "box"), "material": ("material",),
             "discretization": ("discretization",), "cut": ("cut",), "region": None,
             "boundary": ("boundary",), "solver": ("solver",), "time": ("time",),
             "probe": ("probe",), "output": ("output",), "adapt": ("adapt",),
             "blade": ("blade",), "fracture": ("fracture",), "planar": ("planar",)}
    if context == "region":
        return cutfem.scene.schema.REGION
    t = SCENE_SCHEMA
    for key in names[context]:
        t = t.keys[key].type
        if isinstance(t, Tables):
            t = t.table
    assert not isinstance(t, Tagged)
    return t


#: Defaults that depend on another key, documented as "`value` with `that`".
CONDITIONAL = {("discretization", "min_fraction"): {"discretization": {"integration":
                                                                        "fragment"}},
               # documented for a [mesh] box (BASE's); a mesh file gets "bisect"
               ("adapt", "refinement"): {"adapt": {}}}
#: Defaults that depend on the box's dimension, documented as `3D value` (2D: `2D value`).
DIMENSIONAL = {("mesh.box", "pattern")}
BASE_2D = {"mesh": {"box": {"size": [2.0, 1.0], "cells": [4, 2]}}, "planar": {},
           "material": {"E": 70000.0, "nu": 0.3}}


def _doc_tables() -> list[tuple[str, list[list[str]]]]:
    """(context, rows) of every key/type/default/meaning table of docs/scene.md."""
    out, context, rows = [], None, None
    for line in (ROOT / "docs" / "scene.md").read_text().splitlines():
        heading = re.match(r"^## (?:`\[*([a-z]+)\]*`|(Regions))", line)
        if heading:
            context = heading.group(1) or "region"
        sub = re.match(r"^`([a-z]+\.[a-z]+)`:$", line)
        if sub:
            context = sub.group(1)
        if line.startswith("| key | type | default | meaning |"):
            rows = []
            out.append((context, rows))
        elif line.startswith("|") and rows is not None:
            if not set(line) <= set("|- "):
                rows.append([c.strip() for c in line.strip("|").split("|")])
        else:
            rows = None
    return out


def _documented_default(cell: str):
    if "**required**" in cell:
        return "required"
    m = re.match(r"^`([^`]+)`", cell)
    if m is None:
        return None
    return tomllib.loads(f"v = {m.group(1)}")["v"]


def _plain(v):
    return [_plain(x) for x in v] if isinstance(v, tuple | list) else v


def test_documented_defaults_are_the_schemas():
    tables = _doc_tables()
    assert len(tables) >= 11
    for context, rows in tables:
        schema = _schema_table(context)
        documented = {re.sub(r"[`\[\]]", "", r[0]): r[2] for r in rows}
        assert set(documented) == set(schema.keys), (context, set(documented) ^ set(schema.keys))
        for key, cell in documented.items():
            k = schema.keys[key]
            doc = _documented_default(cell)
            section = context.split(".")[0]
            if (context, key) in DIMENSIONAL:
                two = _documented_default(re.search(r"\(2D: (`[^`]+`)\)", cell).group(1))
                for base, want in ((BASE, doc), (BASE_2D, two)):
                    d = copy.deepcopy(base)
                    d.pop("time", None)
                    assert getattr(validate_scene_dict(d).mesh.box, key) == want, (context, key)
            elif (section, key) in CONDITIONAL:
                d = {**copy.deepcopy(BASE), **CONDITIONAL[section, key]}
                d.pop("time")
                spec = validate_scene_dict(d)
                assert doc == getattr(getattr(spec, section), key), (context, key)
            elif doc == "required":
                assert k.required, (context, key)
            else:
                assert not k.required and _plain(doc) == _plain(k.default), \
                    (context, key, doc, k.default)


def test_other_documented_defaults():
    from cutfem.cli import build_parser
    from cutfem.fem import DEFAULT_MIN_FRACTION, Problem

    cli = (ROOT / "docs" / "cli.md").read_text()
    render = build_parser().parse_args(["render", "DIR", "--out", "x.png"])
    assert f"(default `{render.frame}`)" in cli
    assert f"(default {render.width} x {render.height})" in cli
    assert f"`--color {render.color}` (default)" in cli
    solver = (ROOT / "docs" / "solver.md").read_text()
    m = re.search(r"`min_fraction` \(default ([0-9.e-]+)\)", solver)
    assert m and float(m.group(1)) == DEFAULT_MIN_FRACTION
    import inspect

    m = re.search(r"\(`rtol =\s+([0-9.e-]+)`", solver)
    assert m and float(m.group(1)) == inspect.signature(Problem.solve).parameters["rtol"].default


def test_every_cutfem_name_in_the_docs_exists():
    """``cutfem.x.y`` in backticks names a module or an attribute that exists."""
    missing = []
    for path in DOCS:
        for name in sorted(set(re.findall(r"`(cutfem(?:\.\w+)+)", path.read_text()))):
            if not _resolves(name):
                missing.append(f"{path.name}: {name}")
    assert not missing, missing


def _resolves(name: str) -> bool:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False
        return True
    return False
