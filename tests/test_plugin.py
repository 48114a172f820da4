"""The scikit-fem plug-in surface (issue 18 item 7): user forms assembled with ``skfem.asm``.

* the integral of 1 over the fragment basis is the material volume of a carved (and cut) mesh,
  with the ``min_fraction`` floor exactly where a copy's fraction is below it, and the surface
  basis integrates the divergence theorem on the carved surface;
* Poisson with a manufactured solution on a carved cube, written as plain scikit-fem forms:
  Dirichlet data on the two box faces the carve leaves whole (mesh faces: strong, with
  ``condense``), the exact flux as a Neumann load on the rest of the material surface (the
  carved plane and the other box faces) through the surface basis; optimal rates for P1
  (energy 1, L2 2) and P2 (energy 2, L2 3);
* linear elasticity assembled by ``skfem.asm`` on the fragment basis equals cutfem's own
  fragment solve to 1e-10 on a cut and carved beam, P1 and P2 (steel, SI units), and the
  assembled operators agree to rounding where copies lie below the floor.
"""

from __future__ import annotations

import numpy as np
import pytest
import skfem
from skfem import BilinearForm, ElementTetP2, ElementVector, Functional, LinearForm, asm
from skfem.helpers import dot, grad
from skfem.models.elasticity import lame_parameters, linear_elasticity

import cutfem
from cutfem.fem import LinearElastic, Problem, SurfaceBasis, cell_basis, surface_basis


def corner_carve():
    """A closed tetrahedron whose one oblique face ``x + 0.5 y + 0.25 z = 1.45`` crosses the
    unit cube (removing the corner near (1, 1, 1)); its other faces lie outside the cube."""
    v = np.array([[-2, -2, -2], [2.95, -2, -2], [-2, 7.9, -2], [-2, -2, 17.8]])
    return v, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def carved_cube(n):
    return cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (n, n, n))).carve(corner_carve())


ONE = Functional(lambda w: 1.0 + 0.0 * w.x[0])


def test_fragment_basis_integrates_the_material_volume():
    emb = carved_cube(4)
    frac = emb.material_fraction
    assert np.any(frac < 1) and np.all(frac > 0)            # the carve made fragments
    for order in (1, 2):
        basis = cell_basis(emb, order, min_fraction=0.0)
        assert isinstance(basis, skfem.CellBasis)
        assert ONE.assemble(basis) == pytest.approx(emb.material_volume.sum(), rel=1e-13)
        whole = cell_basis(emb, order, integration="element")
        assert ONE.assemble(whole) == pytest.approx(emb.parent_volume[emb.element_parent]
                                                    .sum(), rel=1e-13)
    # the exact volume of the carved cube: 1 minus the cut-off corner region
    ref = carved_volume_by_sampling()
    assert emb.material_volume.sum() == pytest.approx(ref, abs=2e-3)


def carved_volume_by_sampling(n=200):
    """Midpoint-rule volume of {x in [0,1]^3 : x + 0.5 y + 0.25 z <= 1.45} (independent)."""
    g = (np.arange(n) + 0.5) / n
    y, z = np.meshgrid(g, g, indexing="ij")
    x_max = np.clip(1.45 - 0.5 * y - 0.25 * z, 0.0, 1.0)
    return float(x_max.mean())


def test_min_fraction_floor_in_the_basis():
    emb = cut_and_carved_beam(0.5 + 2.0**-12)
    vol = emb.parent_volume[emb.element_parent]
    assert np.any(emb.material_fraction < 1e-3)               # slivers below the floor
    for mf in (1e-3, 1e-2):
        expect = np.maximum(emb.material_volume, mf * vol).sum()
        assert ONE.assemble(cell_basis(emb, 2, min_fraction=mf)) == pytest.approx(expect,
                                                                                  rel=1e-13)


def test_surface_basis_area_normal_and_region():
    emb = carved_cube(4)
    sb = surface_basis(emb, 2)
    assert isinstance(sb, SurfaceBasis)
    assert ONE.assemble(sb) == pytest.approx(sb.area, rel=1e-13)
    assert sb.area == pytest.approx(emb.material_surface().area(), rel=1e-13)
    # divergence theorem: the integral of x . n over the closed surface is 3 V
    div = Functional(lambda w: dot(w.x, w.n)).assemble(sb)
    assert div == pytest.approx(3 * emb.material_volume.sum(), rel=1e-12)
    # the face x = 0 is whole: area 1, normal -e_x
    face = surface_basis(emb, 1, region="x-")
    assert ONE.assemble(face) == pytest.approx(1.0, rel=1e-13)
    assert Functional(lambda w: w.n[0]).assemble(face) == pytest.approx(-1.0, rel=1e-13)
    # the carved plane: its normal is (1, 0.5, 0.25)/|.|
    nrm = np.array([1.0, 0.5, 0.25]) / np.linalg.norm([1.0, 0.5, 0.25])
    cut = surface_basis(emb, 1, region={"plane": {"point": [1.45, 0, 0],
                                                  "normal": [1.0, 0.5, 0.25]}})
    for i in range(3):
        assert Functional(lambda w, i=i: w.n[i]).assemble(cut) == pytest.approx(
            nrm[i] * cut.area, rel=1e-12)


# ---------------------------------------------------------------------------- Poisson
K1, K2, K3 = 1.3, 0.7, 0.9


def exact(x):
    return np.sin(K1 * x[0] + 0.2) * np.cosh(K2 * x[1]) * np.cos(K3 * x[2])


def exact_grad(x):
    a, b, c = K1 * x[0] + 0.2, K2 * x[1], K3 * x[2]
    return np.array([K1 * np.cos(a) * np.cosh(b) * np.cos(c),
                     K2 * np.sin(a) * np.sinh(b) * np.cos(c),
                     -K3 * np.sin(a) * np.cosh(b) * np.sin(c)])


@BilinearForm
def laplace(u, v, w):
    return dot(grad(u), grad(v))


@LinearForm
def source(v, w):                                   # -laplace(exact)
    return (K1**2 - K2**2 + K3**2) * exact(w.x) * v


@LinearForm
def flux(v, w):
    return dot(exact_grad(w.x), w.n) * v


def energy_and_l2_errors(emb, order, x):
    """Energy (H1 seminorm) and L2 errors of the discrete solution ``x`` against ``exact``,
    integrated over the material with a rule exact for the squared error (no floor)."""
    meas = cell_basis(emb, order, degree=2 * order + 2, min_fraction=0.0)
    uh = meas.interpolate(x)
    e_h1 = Functional(lambda w: dot(grad(w["uh"]) - exact_grad(w.x),
                                    grad(w["uh"]) - exact_grad(w.x)))
    e_l2 = Functional(lambda w: (w["uh"] - exact(w.x)) ** 2)
    return np.sqrt(e_h1.assemble(meas, uh=uh)), np.sqrt(e_l2.assemble(meas, uh=uh))


def poisson_errors(n, order):
    """Energy and L2 errors of the carved-cube Poisson problem on ``n^3`` cubes."""
    emb = carved_cube(n)
    basis = cell_basis(emb, order)
    neumann = surface_basis(emb, order, region={"box": {"min": [1e-9, 1e-9, -1],
                                                        "max": [2, 2, 2]}})
    A = asm(laplace, basis)
    b = asm(source, basis) + asm(flux, neumann)
    D = basis.get_dofs(lambda x: (x[0] < 1e-12) | (x[1] < 1e-12))
    x = np.zeros(basis.N)
    x[D] = exact(basis.doflocs[:, D])
    x = skfem.solve(*skfem.condense(A, b, x=x, D=D))
    return energy_and_l2_errors(emb, order, x)


def observed(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


def check_rates(order, sizes):
    errs = np.array([poisson_errors(n, order) for n in sizes])
    rates = observed(errs)                                # rows: halvings; cols: energy, L2
    assert np.all(np.diff(errs, axis=0) < 0)
    assert rates[-1, 0] == pytest.approx(order, abs=0.2), rates
    assert rates[-1, 1] == pytest.approx(order + 1, abs=0.2), rates
    return rates


def test_poisson_p1_optimal_rates():
    check_rates(1, (3, 6, 12))


def test_poisson_p2_optimal_rates():
    check_rates(2, (2, 4, 8))


@pytest.mark.slow
def test_poisson_rates_finer():
    r1 = check_rates(1, (3, 6, 12, 24))
    r2 = check_rates(2, (3, 6, 12))
    assert np.all(np.abs(r1[-2:, 0] - 1) < 0.1) and np.all(np.abs(r1[-2:, 1] - 2) < 0.1)
    assert np.all(np.abs(r2[-2:, 0] - 2) < 0.2) and np.all(np.abs(r2[-2:, 1] - 3) < 0.1)


# ---------------------------------------------------------------------------- elasticity
def cut_and_carved_beam(y_crack: float, d_carve: float = 4.3):
    """Beam [0,4]x[0,1]^2 (8 x 2 x 2 cubes) with a partial crack ``y = y_crack`` from x = 1.7 to
    the end and the corner beyond the plane ``x + 0.5 y + 0.25 z = d_carve`` carved off."""
    mesh = cutfem.box_mesh((4.0, 1.0, 1.0), (8, 2, 2))
    y = y_crack
    crack = (np.array([[1.7, y, -1], [5, y, -1], [5, y, 2], [1.7, y, 2]]),
             np.array([[0, 1, 2], [0, 2, 3]]))
    d = d_carve
    v = np.array([[-1, -1, -1], [d + 0.75, -1, -1], [-1, 2 * d + 2.5, -1],
                  [-1, -1, 4 * d + 6]])
    carve = v, np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return cutfem.EmbeddedMesh(mesh).cut(crack).carve(carve)


E_STEEL, NU_STEEL, RHO_STEEL = 2.1e11, 0.3, 7850.0            # SI
GRAVITY, TRACTION = (0.0, -9.81, 0.0), (0.0, 2.0e5, -1.0e5)
TOP = {"box": {"min": [2.5, 1.0, 0.0], "max": [4.0, 1.0, 1.0]}}


def cutfem_problem(emb, order):
    prob = Problem(emb, LinearElastic.from_E_nu(E_STEEL, NU_STEEL, density=RHO_STEEL),
                   order=order, integration="fragment")
    prob.add_dirichlet("x-")
    prob.add_gravity(GRAVITY)
    prob.add_traction(TOP, TRACTION)
    return prob


def skfem_system(emb, order):
    """Stiffness, load and clamped DOFs by plain scikit-fem forms on the plug-in bases."""
    elem = ElementVector(skfem.ElementTetP1() if order == 1 else ElementTetP2())
    stiff = cell_basis(emb, elem, degree=2)             # floor 1e-3, as Problem's default
    load = cell_basis(emb, elem, min_fraction=0.0)      # loads on the true material
    top = surface_basis(emb, elem, region=TOP)
    K = asm(linear_elasticity(*lame_parameters(E_STEEL, NU_STEEL)), stiff)
    g, t = (np.array(a)[:, None, None] for a in (GRAVITY, TRACTION))
    f = asm(LinearForm(lambda v, w: RHO_STEEL * dot(g, v)), load)
    f = f + asm(LinearForm(lambda v, w: dot(t, v)), top)
    return K, f, stiff.get_dofs(lambda x: x[0] < 1e-12).all()


@pytest.mark.parametrize("order", [1, 2])
def test_elasticity_by_skfem_equals_cutfem_fragment_solve(order):
    emb = cut_and_carved_beam(0.25)
    assert emb.n_pieces == 1 and np.any(emb.material_fraction < 0.1)
    res = cutfem_problem(emb, order).solve(solver="direct")
    K, f, D = skfem_system(emb, order)
    u = skfem.solve(*skfem.condense(K, f, D=D))
    assert u.shape == res.u.shape and np.abs(res.u).max() > 0
    assert np.abs(u - res.u).max() <= 1e-10 * np.abs(res.u).max()


@pytest.mark.parametrize("order", [1, 2])
def test_elasticity_operators_equal_with_the_floor(order):
    """With copies below the 1e-3 floor the assembled operators still agree to rounding (the
    solutions then differ by the condition number times rounding, so the operators are
    compared)."""
    emb = cut_and_carved_beam(0.5 + 2.0**-12)
    assert np.any(emb.material_fraction < 1e-3)
    prob = cutfem_problem(emb, order)
    _, g, Kc = prob.evaluate(np.zeros(prob.n_dofs))
    K, f, D = skfem_system(emb, order)
    assert abs(K - Kc).max() <= 1e-13 * abs(Kc).max()
    assert np.abs(f + g).max() <= 1e-13 * np.abs(g).max()          # g = -f at u = 0
    np.testing.assert_array_equal(np.sort(D), prob.constraints()[0])


def nitsche_errors(n, order, gamma=10.0):
    """Energy and L2 errors with ``u = exact`` on the whole material surface by Nitsche."""
    emb = carved_cube(n)
    basis = cell_basis(emb, order)
    surf = surface_basis(emb, order)

    @BilinearForm
    def nitsche(u, v, w):
        return -dot(grad(u), w.n) * v - dot(grad(v), w.n) * u + gamma / w.h * u * v

    @LinearForm
    def nitsche_data(v, w):
        return (-dot(grad(v), w.n) + gamma / w.h * v) * exact(w.x)

    x = skfem.solve(asm(laplace, basis) + asm(nitsche, surf),
                    asm(source, basis) + asm(nitsche_data, surf))
    return energy_and_l2_errors(emb, order, x)


@pytest.mark.slow
@pytest.mark.parametrize("order", [1, 2])
def test_poisson_nitsche_on_this_carve(order):
    rates = observed([nitsche_errors(n, order) for n in (3, 6, 12)])
    assert rates[-1, 0] == pytest.approx(order, abs=0.2), rates
    assert rates[-1, 1] == pytest.approx(order + 1, abs=0.2), rates


def test_docs_plugin_snippets_run():
    """The Python blocks of docs/plugin.md, each on its own as written, and their claims."""
    import contextlib
    import io
    import re
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "plugin.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 2
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        exec(compile(blocks[0], "docs/plugin.md", "exec"), {})      # noqa: S102 (our docs)
    errors = [float(x) for x in re.findall(r"L2 error (\S+)", printed.getvalue())]
    assert len(errors) == 2 and all(3e-5 < e < 7e-5 for e in errors)   # "about 5e-5"
    ns: dict = {}
    with contextlib.redirect_stdout(io.StringIO()):
        exec(compile(blocks[1], "docs/plugin.md", "exec"), ns)      # noqa: S102
    assert np.abs(ns["u"] - ns["res"].u).max() <= 1e-10 * np.abs(ns["res"].u).max()
