"""Elasticity on 2D meshes: plane stress, plane strain, membranes; patch tests, cut plates,
cantilevers against beam theory and against 3D, loads, supports, AMG, dynamics."""

import numpy as np
import pytest

import cutfem
from cutfem.fem import LinearElastic, NeoHookean, Problem, StVenantKirchhoff
from cutfem.fem.dynamics import Dynamics
from cutfem.fem.planar import planar

CLASSES = [LinearElastic, StVenantKirchhoff, NeoHookean]
G_SMALL = 1e-3 * np.array([[1.0, 0.4], [0.3, -0.5]])


@pytest.fixture(scope="module")
def plate():
    """A distorted 2 x 1 plate with a crack from the left edge and a carved notch."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((2.0, 1.0), (6, 3), "2tri-alt", perturb=0.15,
                                              seed=4))
    return emb.cut(np.array([[-0.1, 0.45], [0.9, 0.6]]))


@pytest.mark.parametrize("integration", ["element", "fragment"])
@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("cls", CLASSES)
@pytest.mark.parametrize("model", ["plane-stress", "plane-strain"])
def test_patch_on_the_boundary_of_an_uncut_plate(cls, order, integration, model):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((2.0, 1.0), (4, 3), perturb=0.15, seed=1))
    prob = Problem(emb, planar(cls.from_E_nu(70e3, 0.33), model), order=order,
                   integration=integration, thickness=2.0)
    c = np.array([1e-3, -2e-3])
    prob.add_dirichlet(["x-", "x+", "y-", "y+"], value=c, gradient=G_SMALL)
    res = prob.solve(solver="direct", rtol=1e-12)
    exact = c + prob.disc.doflocs @ G_SMALL.T
    assert np.abs(res.u.reshape(-1, 2) - exact).max() < 1e-12
    assert res.displacement.shape == (emb.n_nodes, 2)


@pytest.mark.parametrize("order", [1, 2])
def test_cut_patch_uniaxial_stress_with_longitudinal_cuts(order):
    """A bar stretched along x with cuts along x (traction-free in the exact field): the exact
    field u = s/E (x, -nu y) is reproduced to round-off, with the strain energy and reaction.
    Fragment integration only: integrating every copy over its whole triangle counts the cut
    band twice (REFERENCES.md 2.0), so element integration is not exact here."""
    integration = "fragment"
    E, nu, s0, t = 210e9, 0.3, 1e8, 0.01                             # steel, SI
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 0.25), (8, 4), "2tri-alt"))
    emb = emb.cut(np.array([[0.2, 0.13], [0.7, 0.13]])).cut(np.array([[-1, 0.071], [2, 0.071]]))
    assert emb.n_pieces == 2
    prob = Problem(emb, planar(LinearElastic.from_E_nu(E, nu), "plane-stress"), order=order,
                   integration=integration, thickness=t)
    G = s0 / E * np.array([[1.0, 0.0], [0.0, -nu]])
    prob.add_dirichlet("x-", gradient=G)
    prob.add_dirichlet("x+", gradient=G)
    res = prob.solve(solver="direct")
    exact = prob.disc.doflocs @ G.T
    scale = s0 / E
    assert np.abs(res.u.reshape(-1, 2) - exact).max() < 1e-9 * scale
    assert res.energy == pytest.approx(s0**2 / (2 * E) * 0.25 * t, rel=1e-9)
    right = np.flatnonzero(np.isclose(prob.disc.doflocs[:, 0], 1.0))
    assert res.reactions[2 * right].sum() == pytest.approx(s0 * 0.25 * t, rel=1e-9)


def test_plane_strain_is_plane_stress_with_the_effective_constants(plate):
    E, nu = 70e3, 0.33
    strain = Problem(plate, planar(LinearElastic.from_E_nu(E, nu), "plane-strain"), order=2)
    stress = Problem(plate, planar(LinearElastic.from_E_nu(E / (1 - nu**2), nu / (1 - nu)),
                                   "plane-stress"), order=2)
    for prob in (strain, stress):
        prob.add_dirichlet("x-")
        prob.add_traction("x+", (10.0, -5.0))
    a, b = strain.solve(solver="direct"), stress.solve(solver="direct")
    assert np.allclose(a.u, b.u, rtol=1e-10, atol=1e-14 * np.abs(a.u).max())


def beam_tip(order: int, n: int, E: float, nu: float, model: str = "plane-stress",
             cut: bool = False) -> float:
    L, h, b, P = 200.0, 20.0, 10.0, 100.0
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((L, h), (10 * n, 2 * n)))
    if cut:         # a cut along the neutral axis over the free half: shear lag, not a crack
        emb = emb.cut(np.array([[L / 2, h / 2], [L + 1, h / 2]]))
    prob = Problem(emb, planar(LinearElastic.from_E_nu(E, nu), model), order=order,
                   thickness=b, integration="fragment")
    prob.add_dirichlet("x-")
    prob.add_traction("x+", (0.0, -P / (b * h)))
    res = prob.solve()
    return -prob.surface_average(res.u, "x+", component=1)


def test_cantilever_converges_to_timoshenko_with_nu_zero():
    """Beam B of REFERENCES.md section 1.1, nu = 0: PL^3/(3EI) + PL/(kGA) = 0.574857 mm."""
    E = 70e3
    ref = 100 * 200**3 / (3 * E * 10 * 20**3 / 12) + 100 * 200 / (5 / 6 * E / 2 * 200)
    errors = [abs(beam_tip(2, n, E, 0.0) / ref - 1) for n in (1, 2)]
    assert errors[1] < 1e-4 and errors[1] < errors[0] / 8
    p1 = [abs(beam_tip(1, n, E, 0.0) / ref - 1) for n in (2, 4)]
    assert p1[1] < p1[0] / 2.5                                      # P1 at its O(h^2) rate


def test_2d_cantilever_equals_the_3d_one_with_nu_zero():
    """With nu = 0 the 3D beam is exactly the plane-stress one: same tip deflection."""
    E, L, h, b, P = 70e3, 200.0, 20.0, 10.0, 100.0
    tip2 = beam_tip(2, 1, E, 0.0)
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((L, h, b), (10, 2, 1)))
    prob = Problem(emb, LinearElastic.from_E_nu(E, 0.0), order=2)
    prob.add_dirichlet("x-", components=(0, 1))
    prob.add_dirichlet({"plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}}, components=(2,))
    prob.add_traction("x+", (0.0, -P / (b * h), 0.0))
    res = prob.solve()
    tip3 = -prob.surface_average(res.u, "x+", component=1)
    # the same discretisation in the (x, y) plane: the 6-tet prism of each square holds the
    # 2D triangles' space exactly, and nu = 0 decouples z; both are P2 on 10 x 2 cells
    assert tip3 == pytest.approx(tip2, rel=2e-3)


def test_gravity_and_traction_totals(plate):
    rho, g, t = 7850.0, 9.81, 0.02
    prob = Problem(plate, planar(LinearElastic.from_E_nu(210e9, 0.3, density=rho),
                                 "plane-stress"), order=2, thickness=t)
    prob.add_gravity((0.0, -g))
    prob.add_traction("x+", (3.0, 4.0))
    f = prob.load_vector().reshape(-1, 2)
    area = float(plate.material_volume.sum())
    assert f[:, 1].sum() == pytest.approx(-rho * g * t * area + 4.0 * 1.0 * t, rel=1e-12)
    assert f[:, 0].sum() == pytest.approx(3.0 * 1.0 * t, rel=1e-12)


def test_unsupported_piece_is_named_and_springs_support_it():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((2.0, 1.0), (4, 2))).cut(
        np.array([[1.1, -1.0], [1.1, 2.0]]))
    assert emb.n_pieces == 2
    prob = Problem(emb, planar(LinearElastic.from_E_nu(1e6, 0.3), "plane-stress"))
    prob.add_dirichlet("x-")
    free_piece = emb.pieces[emb.locate([[1.5, 0.5]])[0][0]]
    with pytest.raises(cutfem.SingularSystemError) as err:
        prob.solve()
    assert err.value.pieces == [int(free_piece)]
    prob.add_spring([[1.0, 0.5]], [[1.2, 0.5]], 1e3)                 # translations only
    with pytest.raises(cutfem.SingularSystemError):
        prob.solve()
    k, F = 1e3, 1.0
    prob.add_spring([[1.0, 0.2], [1.0, 0.8]], [[1.2, 0.2], [1.2, 0.8]], k)
    prob.add_point_load([[2.0, 0.5]], [[F, 0.0]])
    res = prob.solve(solver="direct")
    # zero-rest-length springs: the three close their 0.2 gap but for F / (3 k), and the
    # support takes the whole load
    xa = emb.locate([[1.0, 0.5]])
    xb = emb.locate([[1.2, 0.5]])
    gap = 0.2 + (prob.disc.point_operator(*xb) @ res.u - prob.disc.point_operator(*xa)
                 @ res.u)[0]
    assert gap == pytest.approx(F / (3 * k), rel=1e-2)
    assert res.reactions.reshape(-1, 2)[:, 0].sum() == pytest.approx(-F, rel=1e-9)


def test_amg_with_three_rigid_modes_equals_the_direct_solve():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((4.0, 1.0), (64, 16)))
    emb = emb.cut(np.array([[2.0, -0.1], [2.0, 0.6]]))
    sol = {}
    for solver in ("direct", "amg"):
        prob = Problem(emb, planar(LinearElastic.from_E_nu(1e3, 0.3), "plane-stress"))
        prob.add_dirichlet("x-")
        prob.add_gravity((0.0, -1.0))
        sol[solver] = prob.solve(solver=solver, linear_rtol=1e-12)
    assert prob.null_space(np.arange(prob.n_dofs)).shape == (prob.n_dofs, 3)
    assert sol["amg"].linear_iterations[0] < 60
    assert np.allclose(sol["amg"].u, sol["direct"].u, rtol=1e-8,
                       atol=1e-9 * np.abs(sol["direct"].u).max())


@pytest.mark.parametrize("cls", [StVenantKirchhoff, NeoHookean])
def test_nonlinear_uniaxial_plane_stress_against_the_closed_form(cls):
    """A strip stretched by 20 % with free lateral faces: the plane-stress force from the
    material's homogeneous state (lateral and out-of-plane stresses zero)."""
    E, nu, t = 10.0, 0.3, 0.1
    mat = planar(cls.from_E_nu(E, nu), "plane-stress")
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 0.5), (4, 2)))
    prob = Problem(emb, mat, order=1, thickness=t)
    prob.add_dirichlet("x-", components=(0,))
    prob.add_dirichlet({"box": {"min": [0, 0], "max": [0, 0]}}, components=(1,))
    prob.add_dirichlet("x+", value=(0.2, 0.0), components=(0,))
    res = prob.solve(load_steps=4, rtol=1e-12, solver="direct")
    x = prob.disc.doflocs
    uy = res.u.reshape(-1, 2)[:, 1]
    stretch_y = 1 + (uy[np.isclose(x[:, 1], 0.5)].mean() - uy[np.isclose(x[:, 1], 0)].mean()) / 0.5
    P = mat.stress(np.array([[1.2, 0.0], [0.0, stretch_y]]))
    assert abs(P[1, 1]) < 1e-8 * E                                   # free lateral faces
    right = np.flatnonzero(np.isclose(prob.disc.doflocs[:, 0], 1.0))
    assert res.reactions[2 * right].sum() == pytest.approx(P[0, 0] * 0.5 * t, rel=1e-8)


@pytest.mark.parametrize("order", [1, 2])
def test_free_fall_of_a_cut_off_piece_is_exact(order):
    """Newmark integrates a constant acceleration exactly: a piece cut free falls g t^2 / 2
    without strain (aluminium, mm-MPa-t)."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((100.0, 20.0), (10, 2))).cut(
        np.array([[61.3, -5.0], [57.1, 25.0]]))
    prob = Problem(emb, planar(LinearElastic.from_E_nu(70e3, 0.33, density=2.7e-9),
                               "plane-stress"), order=order, integration="fragment",
                   thickness=5.0)
    prob.add_dirichlet("x-")
    g = 9810.0
    prob.add_gravity((0.0, -g))
    dyn = Dynamics(prob)
    free = emb.pieces[emb.locate([[90.0, 10.0]])[0][0]]
    nodes = np.unique(emb.copy_nodes[emb.pieces == free])
    dt = 1e-4
    for _ in range(5):
        dyn.step(dt)
    u = dyn.state.u.reshape(-1, 2)
    T = 5 * dt
    assert np.allclose(u[nodes, 1], -0.5 * g * T**2, rtol=1e-9)
    assert np.allclose(u[nodes, 0], 0.0, atol=1e-12)
    assert dyn.mass.sum() / 2 == pytest.approx(2.7e-9 * 5.0 * 2000.0, rel=1e-12)


def test_membrane_sheet_swings_and_keeps_its_energy():
    """A square sheet (membrane, Neo-Hookean) pinned at one edge falls under gravity out of its
    plane: it moves in 3D, stays attached, and Newmark keeps the total energy."""
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1.0, 1.0), (6, 6)))
    mat = planar(NeoHookean.from_E_nu(2e4, 0.3, density=200.0), "membrane")
    prob = Problem(emb, mat, order=1, thickness=1e-3)
    prob.add_dirichlet("y+")
    prob.add_gravity((0.0, 0.0, -9.81))
    dyn = Dynamics(prob, lumped_gravity=False)       # the energy below has the same load
    energies, kinetic = [], []
    for _ in range(40):
        st = dyn.step(2e-3)
        kinetic.append(0.5 * float(dyn.mass @ st.v**2))
        energies.append(kinetic[-1] + prob.energy(st.u))         # + elastic - gravity work
    u = dyn.state.u.reshape(-1, 3)
    assert u[:, 2].min() < -5e-3                                  # it falls out of plane
    top = np.isclose(prob.disc.doflocs[:, 1], 1.0)
    assert np.all(u[top] == 0)
    assert np.ptp(energies) < 1e-4 * max(kinetic)
