"""The house rules of the package, read from its source (docs/DESIGN section 1, issue 18).

The test walks the AST of every module of ``cutfem`` (and of ``validation/``, installed as
``cutfem.validation``) and fails on

* an upward import: a module importing from a layer above its own (function-level imports
  count). Layers, bottom up: errors, progress, io | geometry and the mesh-type modules |
  cutting (the embedded mesh included) and the built-in examples | fem | scene and render |
  study | the package root | validation | cli (the command runs everything, the report too);
* an import cycle between modules (function-level imports count);
* a read of another module's underscore name: ``from m import _x`` from a cutfem module, or
  ``obj._x`` where ``obj`` is not ``self``/``cls`` and ``_x`` is not defined in the reading
  module (as a function, class, class attribute or an attribute it assigns); dunder names and
  the namedtuple API (``_replace``, ``_asdict``...) are public;
* an import of the top-level name ``validation`` (it is installed as ``cutfem.validation``);
* a module without a docstring, or a file of ``cutfem/`` over 500 lines.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"cutfem": ROOT / "cutfem", "cutfem.validation": ROOT / "validation"}

#: Layer of each module, by longest matching name prefix (a new top-level module must be added).
LAYERS = {
    "cutfem.errors": 0, "cutfem.resources": 0, "cutfem.progress": 0, "cutfem.version": 0,
    "cutfem.io": 0,
    "cutfem.geometry": 1, "cutfem.mesh_input": 1, "cutfem.box_meshes": 1, "cutfem.refine": 1,
    "cutfem.local_layers": 1,
    "cutfem.cutting": 2, "cutfem.examples": 2,
    "cutfem.fem": 3,
    "cutfem.scene": 4, "cutfem.render": 4,
    "cutfem.study": 5,
    "cutfem": 6,
    "cutfem.validation": 7,
    "cutfem.cli": 8, "cutfem.__main__": 8,
}
LAYER_NAMES = {0: "errors/io", 1: "geometry/mesh", 2: "cutting", 3: "fem", 4: "scene",
               5: "study", 6: "package root", 7: "validation", 8: "cli"}

#: Files allowed over the line limit, with the reason.
LONG_FILES: dict[str, str] = {}
MAX_LINES = 500

#: Known violations being removed by work in progress ("path: what" -> reason). Each must still
#: occur (test_pending_violations_still_exist): remove the entry with the fix.
PENDING: dict[str, str] = {}

NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_make", "_field_defaults"}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg, folder in PACKAGES.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            name = ".".join([pkg, *parts])
            if pkg == "cutfem" and name.startswith("cutfem.validation"):
                continue
            out[name] = path
    return out


MODULES = _modules()
TREES = {name: ast.parse(path.read_text(encoding="utf-8"), str(path))
         for name, path in MODULES.items()}


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _layer(name: str) -> int:
    best = max((p for p in LAYERS if name == p or name.startswith(p + ".")), key=len,
               default=None)
    if best is None:
        raise AssertionError(f"{name}: not in the layer table of tests/test_layers.py")
    return LAYERS[best]


def _resolve(module: str, node: ast.ImportFrom) -> str | None:
    """Absolute name of the module an ``ImportFrom`` reads from (None if not ours)."""
    if node.level == 0:
        base = node.module or ""
    else:
        pkg = module if _is_package(module) else module.rpartition(".")[0]
        for _ in range(node.level - 1):
            pkg = pkg.rpartition(".")[0]
        base = f"{pkg}.{node.module}" if node.module else pkg
    return base if base in MODULES else None


def _imports(module: str):
    """(target module, imported names, line) of every import of ``module`` into the package."""
    for node in ast.walk(TREES[module]):
        if isinstance(node, ast.Import):
            for alias in node.names:
                name = alias.name
                while name and name not in MODULES:
                    name = name.rpartition(".")[0]
                if name:
                    yield name, [], node.lineno
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, node)
            if base is None:
                continue
            plain = []
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in MODULES:
                    yield sub, [], node.lineno          # a submodule, imported by name
                else:
                    plain.append(alias.name)
            if plain:
                yield base, plain, node.lineno


def _graph() -> dict[str, set[str]]:
    return {m: {t for t, _, _ in _imports(m) if t != m} for m in MODULES}


def test_nothing_imports_the_top_level_name_validation():
    bad = []
    for module, tree in TREES.items():
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            bad += [f"{MODULES[module].relative_to(ROOT)}:{node.lineno}: {n}" for n in names
                    if n == "validation" or n.startswith("validation.")]
    assert bad == [], "\n".join(bad)


def test_every_module_has_a_layer():
    for name in MODULES:
        _layer(name)


def test_no_module_imports_from_a_layer_above_its_own():
    bad = []
    for module in MODULES:
        for target, _, line in _imports(module):
            if _layer(target) > _layer(module):
                bad.append(f"{MODULES[module].relative_to(ROOT)}:{line}: {module} "
                           f"({LAYER_NAMES[_layer(module)]}) imports {target} "
                           f"({LAYER_NAMES[_layer(target)]})")
    assert bad == [], "\n".join(bad)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, on, stack, out = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle():
    assert _cycles(_graph()) == []


def test_the_cycle_finder_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _defined_here(tree: ast.Module) -> set[str]:
    """Underscore names a module defines: functions, classes, class attributes, and every
    attribute it assigns (``x._y = ...``, on any object: the module owns that name)."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        if isinstance(node, (ast.Assign, ast.AnnAssign, ast.AugAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                for sub in ast.walk(t):
                    if isinstance(sub, ast.Attribute):
                        names.add(sub.attr)
                    elif isinstance(sub, ast.Name):
                        names.add(sub.id)
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            for stmt in node.body:
                if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name):
                    names.add(stmt.target.id)
    return {n for n in names if _private(n)}


def _private_reads(module: str) -> list[str]:
    tree = TREES[module]
    own = _defined_here(tree)
    where = MODULES[module].relative_to(ROOT)
    bad = []
    for target, names, line in _imports(module):
        for n in names:
            if _private(n):
                bad.append(f"{where}:{line}: from {target} import {n}")
    for node in ast.walk(tree):
        if not isinstance(node, ast.Attribute) or not _private(node.attr):
            continue
        if node.attr in NAMEDTUPLE_API or node.attr in own:
            continue
        if isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"):
            continue
        bad.append(f"{where}:{node.lineno}: reads {ast.unparse(node)}")
    return bad


def _without_line(entry: str) -> str:
    path, _, rest = entry.split(":", 2)
    return f"{path}:{rest}"


def test_no_module_reads_another_modules_underscore_names():
    bad = [b for m in MODULES for b in _private_reads(m) if _without_line(b) not in PENDING]
    assert bad == [], "\n".join(bad)


def test_pending_violations_still_exist():
    found = {_without_line(b) for m in MODULES for b in _private_reads(m)}
    assert sorted(set(PENDING) - found) == [], "fixed: remove them from PENDING"
    for rel in LONG_FILES:
        assert len((ROOT / rel).read_text().splitlines()) > MAX_LINES, f"{rel}: now short"


def test_the_underscore_check_sees_a_foreign_read_and_allows_an_own_one():
    tree = ast.parse("class A:\n    def f(self, o):\n        o._mine = 1\n        return o._mine"
                     "\n\ndef g(emb):\n    return emb._base, emb.__dict__, self_._x\n")
    TREES["cutfem.fake"], MODULES["cutfem.fake"] = tree, ROOT / "cutfem" / "fake.py"
    try:
        got = _private_reads("cutfem.fake")
    finally:
        del TREES["cutfem.fake"], MODULES["cutfem.fake"]
    assert [g.split(": ", 1)[1] for g in got] == ["reads emb._base", "reads self_._x"]


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_says_what_it_is_for_and_is_short(name):
    path = MODULES[name]
    rel = path.relative_to(ROOT).as_posix()
    doc = ast.get_docstring(TREES[name])
    if not (path.name == "__init__.py" and not path.read_text().strip()):
        assert doc and len(doc.split()) >= 4, f"{rel}: no module docstring"
    lines = len(path.read_text(encoding="utf-8").splitlines())
    if rel.startswith("cutfem/") and rel not in LONG_FILES:
        assert lines <= MAX_LINES, f"{rel}: {lines} lines (the limit is {MAX_LINES})"
