"""The scene layer only translates: fem owns the physics, one vocabulary for both.

A scene run and a Python run take the same path (load steps, springs with a rest length, P2
transfer after a cut), and the scene schema's vocabulary (material names, Lame conversion,
fragment floor, region grammar, closedness of a carve surface) is fem's.
"""

from __future__ import annotations

import ast
import copy
import inspect
from pathlib import Path

import numpy as np
import pytest

import cutfem
from cutfem import Scene
from cutfem.cutting.soup import check_closed
from cutfem.errors import RegionError, SceneError, SurfaceError
from cutfem.fem import (
    DEFAULT_MIN_FRACTION,
    REGION_KINDS,
    SIDES,
    LinearElastic,
    NeoHookean,
    Problem,
    as_region,
    lame_from_E_nu,
    make_material,
    transfer_dofs,
)
from cutfem.fem import loads as fem_loads
from cutfem.fem.materials import MATERIALS
from cutfem.scene import schema, validate_scene_dict
from cutfem.scene.build import mean_edge_length, region_for

SCENE_DIR = Path(cutfem.__file__).parent / "scene"

BAR = {
    "mesh": {"box": {"size": [4.0, 1.0, 1.0], "cells": [4, 1, 1], "pattern": "6tet"}},
    "material": {"model": "neo-hookean", "E": 1000.0, "nu": 0.3},
    "boundary": [{"region": {"side": "x-"}}],
    "load": [{"kind": "traction", "region": {"side": "x+"}, "traction": [20.0, 5.0, 0.0]}],
    "solver": {"linear": "direct", "load_steps": 3},
}


def bar_problem(material=None, order=1) -> Problem:
    """The Python twin of BAR."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((4.0, 1.0, 1.0), (4, 1, 1), "6tet"))
    prob = Problem(emb, material or NeoHookean.from_E_nu(1000.0, 0.3), order=order)
    prob.add_dirichlet({"side": "x-", "tol": 1e-6 * mean_edge_length(emb.base_mesh) / 4.0})
    prob.add_traction({"side": "x+", "tol": 1e-6 * mean_edge_length(emb.base_mesh) / 4.0},
                      (20.0, 5.0, 0.0))
    return prob


# ------------------------------------------------------------------ one path for both


def test_load_steps_iterator_is_the_loop_of_solve():
    res = bar_problem().solve(load_steps=3, solver="direct")
    steps = bar_problem().load_steps(3, solver="direct")
    seen = list(steps)
    assert [s.index for s in seen] == [1, 2, 3] and seen[-1].last and not seen[0].last
    assert [s.load_factor for s in seen] == [1 / 3, 2 / 3, 1.0]
    assert not any(s.linear for s in seen)
    np.testing.assert_array_equal(seen[-1].u, res.u)                 # bit for bit
    assert [s.stats.residuals for s in seen] == [st.residuals for st in res.steps]
    assert steps.timings.total >= steps.timings.assembly > 0


def test_linear_problem_yields_one_step():
    prob = bar_problem(LinearElastic.from_E_nu(1000.0, 0.3))
    steps = prob.load_steps(5, solver="direct")
    (step,) = list(steps)
    assert step.linear and step.load_factor == 1.0 and steps.count == 1
    np.testing.assert_array_equal(step.u, prob.solve(load_steps=5, solver="direct").u)


def test_scene_static_run_equals_the_python_solve():
    res = Scene(copy.deepcopy(BAR)).run(progress="quiet")
    py = bar_problem().solve(load_steps=3, solver="direct")
    np.testing.assert_array_equal(res.u, py.u)
    assert [n["residuals"] for n in res.summary["newton"]] == [st.residuals for st in py.steps]


def test_convergence_error_names_the_load_step():
    with pytest.raises(cutfem.ConvergenceError, match=r"^load step 1/2: Newton") as err:
        bar_problem().solve(load_steps=2, solver="direct", max_iterations=1)
    assert len(err.value.history) == 2


def test_rest_length_spring_is_a_public_fem_call_and_the_scene_uses_it():
    a, b, k, L = [3.5, 0.5, 0.5], [1.0, 0.5, 0.5], 50.0, 2.0
    d = copy.deepcopy(BAR)
    d["load"].append({"kind": "spring", "a": a, "b": b, "stiffness": k, "rest_length": L})
    res = Scene(d).run(progress="quiet")
    prob = bar_problem()
    prob.add_spring([a], [b], k, rest_length=L)
    assert not prob.is_linear
    py = prob.solve(load_steps=3, solver="direct")
    np.testing.assert_array_equal(res.u, py.u)
    # the spring is stretched from 2.5 to about L = 2: it pulls the tip towards x = 1
    free = bar_problem().solve(load_steps=3, solver="direct")
    tip = np.flatnonzero(np.isclose(prob.emb.mesh.p[0], 4.0))
    assert np.all(py.displacement[tip, 0] < free.displacement[tip, 0])


def test_rest_length_spring_energy_gradient_and_tangent():
    """The term against its formula and finite differences."""
    prob = Problem(cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (1, 1, 1))),
                   LinearElastic.from_E_nu(1.0, 0.3))
    a, b = np.array([[0.2, 0.3, 0.4]]), np.array([[0.9, 0.8, 0.1]])
    prob.add_spring(a, b, 3.0, rest_length=0.5)
    (term,) = prob.terms
    assert isinstance(term, fem_loads.RestLengthSpringTerm)
    u = np.random.default_rng(1).normal(scale=0.05, size=prob.n_dofs)
    D = prob.disc.point_operator(*cutfem.locate(prob.emb, a)) - prob.disc.point_operator(
        *cutfem.locate(prob.emb, b))
    r = (a - b).ravel() + D @ u
    assert term.energy(u) == pytest.approx(0.5 * 3.0 * (np.linalg.norm(r) - 0.5) ** 2,
                                           rel=1e-14)
    du = np.random.default_rng(2).normal(size=prob.n_dofs)
    h = 1e-6
    fd = (term.energy(u + h * du) - term.energy(u - h * du)) / (2 * h)
    assert term.gradient(u) @ du == pytest.approx(fd, rel=1e-7)
    fd_g = (term.gradient(u + h * du) - term.gradient(u - h * du)) / (2 * h)
    np.testing.assert_allclose(term.tangent(u) @ du, fd_g, atol=1e-7 * np.abs(fd_g).max())


def test_zero_rest_length_stays_a_linear_spring():
    prob = bar_problem(LinearElastic.from_E_nu(1000.0, 0.3))
    prob.add_spring([[3.5, 0.5, 0.5]], [[1.0, 0.5, 0.5]], 50.0)
    assert prob.is_linear and isinstance(prob.terms[-1], fem_loads.SpringTerm)


def test_every_effect_compiles_through_one_signature():
    """No special case for tractions: every effect is ``compile(disc, emb, material)``."""
    for cls in (fem_loads.Gravity, fem_loads.Traction, fem_loads.PointLoad, fem_loads.Spring):
        assert list(inspect.signature(cls.compile).parameters) == [
            "self", "disc", "emb", "material"], cls
    src = inspect.getsource(Problem.terms.fget)
    assert "isinstance" not in src
    prob = bar_problem()
    direct = prob.effects[0].compile(prob.disc, prob.emb, prob.material)
    np.testing.assert_array_equal(direct.f, prob.terms[0].f)


def _p2_problem(emb):
    return Problem(emb, LinearElastic.from_E_nu(1.0, 0.3), order=2)


def test_p2_transfer_after_a_cut_keeps_a_quadratic_field_exactly():
    """Every edge of a copy joins nodes split from the ends of one old edge, so the P2
    interpolant of a quadratic field is carried over exactly."""
    old = cutfem.EmbeddedMesh(cutfem.box_mesh((2.0, 1.0, 1.0), (2, 1, 1)))
    plane = (np.array([[1.3, -1, -1], [1.3, 3, -1], [1.3, -1, 3]], float), np.array([[0, 1, 2]]))
    new = old.cut(plane)
    p_old, p_new = _p2_problem(old), _p2_problem(new)
    A = np.array([[0.1, -0.2, 0.3], [0.05, 0.4, -0.1], [0.2, 0.0, 0.7]])
    c = np.array([0.01, -0.02, 0.03])
    field = lambda x: x @ A.T + c + (x[:, :1] * x[:, 1:2]) * A[0]          # noqa: E731
    u_old = field(p_old.disc.doflocs).ravel()
    u_new = p_old.transfer(u_old, p_new)
    np.testing.assert_allclose(u_new, field(p_new.disc.doflocs).ravel(), atol=1e-14)
    np.testing.assert_array_equal(u_new, transfer_dofs(old, new, u_old, 2))
    # P1: every new node takes the value of its origin
    u1 = np.arange(3 * old.n_nodes, dtype=float)
    np.testing.assert_array_equal(transfer_dofs(old, new, u1, 1).reshape(-1, 3),
                                  u1.reshape(-1, 3)[new.node_origin])
    with pytest.raises(cutfem.CutfemError, match="expected"):
        transfer_dofs(old, new, u1[:-3], 1)
    with pytest.raises(cutfem.CutfemError, match="not cut from"):
        transfer_dofs(cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (1, 1, 1))), new,
                      np.zeros(3 * 8), 1)


# ------------------------------------------------------------------ one vocabulary


def test_material_names_are_fems_table():
    accepted = set(schema.MODELS) | {alias for alias, _ in schema.MODEL_ALIASES}
    assert accepted == set(MATERIALS)
    assert accepted >= {"linear", "stvk", "svk", "st-venant-kirchhoff",
                        "saint-venant-kirchhoff", "neo-hookean", "neohookean"}
    for name in sorted(MATERIALS):
        spec = validate_scene_dict({"mesh": {"box": {"size": [1, 1, 1], "cells": [1, 1, 1]}},
                                    "material": {"model": name, "E": 2.0, "nu": 0.25}})
        assert spec.material.model in schema.MODELS
        assert type(make_material(spec.material.model, E=2.0, nu=0.25)) is MATERIALS[name]


def test_lame_conversion_is_fems():
    s = validate_scene_dict({"mesh": {"box": {"size": [1, 1, 1], "cells": [1, 1, 1]}},
                             "material": {"E": 70000.0, "nu": 0.33}})
    assert (s.material.lam, s.material.mu) == lame_from_E_nu(70000.0, 0.33)
    s = validate_scene_dict({"mesh": {"box": {"size": [1, 1, 1], "cells": [1, 1, 1]}},
                             "material": {"lam": 3.0, "mu": 2.0}})
    m = LinearElastic(lam=3.0, mu=2.0)
    assert (s.material.E, s.material.nu) == (m.E, m.nu)


def test_fragment_floor_default_is_fems():
    s = validate_scene_dict({"mesh": {"box": {"size": [1, 1, 1], "cells": [1, 1, 1]}},
                             "material": {"E": 1.0, "nu": 0.3},
                             "discretization": {"integration": "fragment"}})
    assert s.discretization.min_fraction == DEFAULT_MIN_FRACTION
    assert inspect.signature(Problem).parameters["min_fraction"].default == DEFAULT_MIN_FRACTION


OCTA_POINTS = [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]
OCTA = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]


@pytest.mark.parametrize("tris, closed", [
    (OCTA, True),
    ([OCTA[0][::-1]] + OCTA[1:], False),           # closed, one triangle flipped
    (OCTA[:-1], False),                            # a hole
])
def test_one_closedness_check(tris, closed):
    """The schema and the carve decide closedness by the same (directed) edge count."""
    pts = np.array(OCTA_POINTS, float) * 0.4 + 0.5
    d = {"mesh": {"box": {"size": [1, 1, 1], "cells": [2, 2, 2]}},
         "material": {"E": 1.0, "nu": 0.3},
         "cut": [{"triangles": {"points": pts.tolist(), "triangles": tris}, "carve": True}]}
    try:
        check_closed(pts, np.array(tris))
        carve_ok = True
    except SurfaceError:
        carve_ok = False
    if closed:
        validate_scene_dict(d)
    else:
        with pytest.raises(SceneError, match=r"cut\[0\]\.carve: the triangles: the surface "
                                             r"is not closed"):
            validate_scene_dict(d)
    assert carve_ok == closed


def test_one_region_grammar():
    assert schema.REGION.one_of == (REGION_KINDS,)
    assert set(schema.REGION.keys) == set(REGION_KINDS) | {"tolerance"}
    assert schema.REGION.keys["side"].type.choices == SIDES
    mesh = cutfem.box_mesh((2.0, 1.0, 1.0), (2, 1, 1))
    bounds = (mesh.p.min(axis=1), mesh.p.max(axis=1))
    h = mean_edge_length(mesh)
    for form in ({"side": "y+"}, {"box": {"min": [0, 0, 0], "max": [1, 1, 1]}},
                 {"plane": {"point": [1, 0, 0], "normal": [1, 0, 0]}}):
        spec = validate_scene_dict({"mesh": {"box": {"size": [2, 1, 1], "cells": [2, 1, 1]}},
                                    "material": {"E": 1.0, "nu": 0.3},
                                    "boundary": [{"region": {**form, "tolerance": 0.01}}]})
        reg = region_for(spec.boundary[0].region, h, bounds)
        twin = as_region({**form, "tol": 0.01 * h / 2.0})
        assert reg == twin                         # the same region, tolerance converted
        x = mesh.p.T
        np.testing.assert_array_equal(reg.contains(x, bounds), twin.contains(x, bounds))
        assert reg.contains(x, bounds).any()


def test_fem_raises_its_own_errors_and_the_scene_adds_the_key_path():
    prob = bar_problem()
    with pytest.raises(RegionError) as err:
        prob.add_dirichlet({"box": {"min": [9, 9, 9], "max": [10, 10, 10]}})
    assert not isinstance(err.value, SceneError)
    with pytest.raises(RegionError):
        as_region({"side": "w-"}).contains(np.zeros((1, 3)), (np.zeros(3), np.ones(3)))
    d = copy.deepcopy(BAR)
    d["boundary"] = [{"region": {"box": {"min": [9, 9, 9], "max": [10, 10, 10]}}}]
    with pytest.raises(SceneError, match=r"^<dict>: boundary\[0\]\.region: "):
        Scene(d).run(progress="quiet")
    fem_dir = SCENE_DIR.parent / "fem"
    for path in fem_dir.glob("*.py"):
        assert "SceneError" not in path.read_text(), path.name


# ------------------------------------------------------------------ the files


def test_scene_modules_are_small_documented_and_use_no_private_names():
    for path in sorted(SCENE_DIR.glob("*.py")):
        text = path.read_text()
        assert len(text.splitlines()) <= 500, path.name
        tree = ast.parse(text)
        assert ast.get_docstring(tree), f"{path.name} has no module docstring"
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                private = [a.name for a in node.names
                           if a.name.startswith("_") and not a.name.startswith("__")]
                assert not private, f"{path.name} imports {private}"
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                    and not node.attr.startswith("__")):
                owner = node.value
                assert isinstance(owner, ast.Name) and owner.id in ("self", "cls"), \
                    f"{path.name}:{node.lineno} reads {node.attr}"
    names = {p.name for p in SCENE_DIR.glob("*.py")}
    assert "effects.py" not in names and not (SCENE_DIR.parent / "fem" / "effects.py").exists()
    assert not hasattr(cutfem.scene, "PointLoad") and hasattr(cutfem.scene, "PointLoadSpec")
