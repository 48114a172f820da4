"""Numerical stability of the solve on the degeneracy-battery meshes (issue 7, item 2).

Stated bounds, each checked below:

* no NaN or inf in the solution, the linear solve converges, Newton converges;
* AMG-preconditioned CG takes at most ``ITERATION_FACTOR`` (2) times the iterations of the
  uncut mesh;
* ``element`` integration: cond(K) stays within ``KAPPA_FACTOR`` (10) of the uncut mesh;
* ``fragment`` integration: cond(K) <= ``KAPPA_FACTOR / min_fraction`` times the uncut value,
  and without the floor (``min_fraction = 0``) a cut 1e-15 from a face makes it explode, so the
  floor is what bounds it;
* with the lumped mass consistent with the stiffness quadrature the largest eigenvalue of
  ``M^-1 K`` (the stable explicit time step) stays within a factor 2 of the uncut mesh;
* a tiny free fragment: the static solve either stops with SingularSystemError naming the
  piece, or (``free_pieces="drop"``) fixes it at zero and leaves the rest of the solution equal
  to that of the uncut mesh; never a silent garbage displacement.

Extreme eigenvalues: Lanczos (``eigsh``), shift-invert for the smallest, cross-checked against
the Ritz values from the CG coefficients.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from conftest import merge, octahedron, square

import cutfem
from cutfem.fem import LinearElastic, NeoHookean, Problem
from cutfem.validation.remeshing import (
    cg_lanczos_extremes,
    extreme_eigenvalues,
    floored_lumped_mass,
)

ITERATION_FACTOR = 2
KAPPA_FACTOR = 10
MAT = LinearElastic.from_E_nu(1000.0, 0.3, density=1.0)


def exact_triangle(c, a, b, scale=8.0):
    c, a, b = (np.asarray(v, float) for v in (c, a, b))
    return np.array([c + scale * a, c + scale * b, c - scale * (a + b)]), np.array([[0, 1, 2]])


# cuts in the box [0, 2] x [0, 1] x [0, 1]; dyadic so that they are exactly where intended
CASES = {
    "vertex": exact_triangle([1.0, 0.5, 0.5], [1, -4, 0], [0, 1, -1]),
    "edge": exact_triangle([1.0, 0.5, 0.5], [1, 0, 0], [0, 1, -1]),
    "face": square(0, 1.0),
    "1e-15": square(0, 1.0 + 2.0 ** -50),
    "sliver": merge(square(0, 0.59375), square(0, 0.59375 + 2.0 ** -41)),
    "four-planes": merge(*[exact_triangle([1.0, 0.5, 0.5], a, b) for a, b in (
        ([0, 1, 0], [0, 0, 1]), ([1, 0, 0], [0, 0, 1]), ([1, 0, 0], [0, 1, 0]),
        ([1, -1, 0], [0, 1, -1]))]),
    "tiny-pocket": octahedron([0.8125, 0.3125, 0.4375], 2.0 ** -34),
}
CASES["oblique"] = (np.array([[1.01, -1, -1], [1.01 + 0.26, 2, -1], [1.01 + 0.4, 2, 2],
                              [1.01 + 0.14, -1, 2]]), np.array([[0, 1, 2], [0, 2, 3]]))
#: pieces without support (both ends clamped): the slab, the pocket (None: not counted)
FREE = {"sliver": 1, "tiny-pocket": 1, "four-planes": None}


@pytest.fixture(scope="module")
def fine():
    """The 3456-element mesh for iteration counts and the cut versions (cut once)."""
    mesh = cutfem.box_mesh((2, 1, 1), (16, 8, 8), "6tet")
    base = cutfem.EmbeddedMesh(mesh)
    return base, {name: base.cut(s) for name, s in CASES.items()}


@pytest.fixture(scope="module")
def coarse():
    """The 768-element mesh for eigenvalues and Newton."""
    mesh = cutfem.box_mesh((2, 1, 1), (8, 4, 4), "6tet")
    base = cutfem.EmbeddedMesh(mesh)
    return base, {name: base.cut(s) for name, s in CASES.items()}


def clamped(emb, material=MAT, integration="element", min_fraction=1e-3, g=1.0):
    prob = Problem(emb, material, order=1, integration=integration, min_fraction=min_fraction)
    prob.add_dirichlet("x-")
    prob.add_dirichlet("x+")
    prob.add_gravity((0.0, -g, 0.0))
    return prob


def free_system(prob, dropped=()):
    fixed, _ = prob.constraints()
    is_free = np.ones(prob.n_dofs, dtype=bool)
    is_free[fixed] = False
    if dropped:
        rep = prob.support(fixed)
        nodes = np.flatnonzero(np.isin(rep.dof_piece, list(dropped)))
        is_free[(3 * nodes[:, None] + np.arange(3)).ravel()] = False
    free = np.flatnonzero(is_free)
    _, g, K = prob.evaluate(np.zeros(prob.n_dofs))
    return free, sp.csr_matrix(K[free][:, free]), -g[free]


@pytest.mark.parametrize("integration", ["element", "fragment"])
def test_amg_solve_on_battery_meshes(fine, integration):
    base, cut = fine
    ref = clamped(base, integration=integration).solve(solver="amg")
    ref_its = max(ref.linear_iterations)
    for name, emb in cut.items():
        res = clamped(emb, integration=integration).solve(solver="amg", free_pieces="drop")
        assert res.converged, name
        assert np.all(np.isfinite(res.u)) and np.all(np.isfinite(res.residuals)), name
        assert res.residuals[-1] <= 1e-6 * res.residuals[0], name
        assert max(res.linear_iterations) <= ITERATION_FACTOR * ref_its, (name, res.
                                                                          linear_iterations)
        if FREE.get(name, 0) is not None:
            assert len(res.dropped_pieces) == FREE.get(name, 0), name
        # no garbage: the AMG solution is the direct solver's
        direct = clamped(emb, integration=integration).solve(solver="direct",
                                                              free_pieces="drop")
        scale = np.abs(direct.u).max()
        assert np.abs(res.u - direct.u).max() <= 1e-5 * scale, name


@pytest.mark.parametrize("name", ["face", "1e-15", "sliver", "tiny-pocket", "four-planes"])
@pytest.mark.parametrize("integration", ["element", "fragment"])
def test_newton_converges_on_battery_meshes(coarse, name, integration):
    _, cut = coarse
    prob = clamped(cut[name], NeoHookean.from_E_nu(1000.0, 0.3, density=1.0), integration,
                   g=200.0)
    res = prob.solve(load_steps=2, solver="auto", free_pieces="drop")
    assert res.converged and res.iterations >= 2
    assert np.all(np.isfinite(res.u)) and np.all(np.isfinite(res.residuals))


def kappa(emb, integration="element", min_fraction=1e-3):
    prob = clamped(emb, integration=integration, min_fraction=min_fraction)
    rep = prob.support(prob.constraints()[0])
    free, K, _ = free_system(prob, rep.unsupported)
    lmin, lmax = extreme_eigenvalues(K)
    return lmax / lmin


@pytest.fixture(scope="module")
def uncut_kappa(coarse):
    return kappa(coarse[0])


@pytest.mark.parametrize("name", sorted(CASES))
def test_condition_number_element_integration(coarse, uncut_kappa, name):
    base, cut = coarse
    ref = uncut_kappa
    if name == "four-planes":
        # its pieces are quarter-section cantilevers, physically far softer than the uncut
        # beam: the reference is the same mesh split only by the three axis planes, which lie
        # on mesh faces (no element copies, no fragments: a conforming split)
        ref = kappa(base.cut(merge(*[exact_triangle([1.0, 0.5, 0.5], a, b) for a, b in (
            ([0, 1, 0], [0, 0, 1]), ([1, 0, 0], [0, 0, 1]), ([1, 0, 0], [0, 1, 0]))])))
    assert kappa(cut[name]) <= KAPPA_FACTOR * ref


@pytest.mark.parametrize("name", sorted(CASES))
def test_no_stiff_elements_element_integration(coarse, name):
    # the largest eigenvalue (the stiffest element) does not grow: copies are whole elements
    def lam_max(emb):
        prob = clamped(emb)
        _, K, _ = free_system(prob, prob.support(prob.constraints()[0]).unsupported)
        return float(spla.eigsh(K, 1, which="LA", return_eigenvectors=False)[0])

    assert lam_max(coarse[1][name]) <= 1.5 * lam_max(coarse[0])


@pytest.mark.parametrize("min_fraction", [1e-2, 1e-3, 1e-4])
@pytest.mark.parametrize("name", ["1e-15", "oblique", "vertex", "four-planes"])
def test_condition_number_fragment_bounded_by_min_fraction(coarse, uncut_kappa, name,
                                                           min_fraction):
    k = kappa(coarse[1][name], "fragment", min_fraction)
    assert k <= KAPPA_FACTOR * uncut_kappa / min_fraction


def test_without_the_floor_fragments_wreck_conditioning(coarse, uncut_kappa):
    assert kappa(coarse[1]["1e-15"], "fragment", 0.0) > 1e20 * uncut_kappa


def lam_max_MK(emb, integration, min_fraction=1e-3):
    prob = clamped(emb, integration=integration, min_fraction=min_fraction)
    rep = prob.support(prob.constraints()[0])
    free, K, _ = free_system(prob, rep.unsupported)
    m = floored_lumped_mass(emb, min_fraction, whole=integration == "element")[free]
    s = sp.diags(1 / np.sqrt(m))
    return float(spla.eigsh(s @ K @ s, 1, which="LA", return_eigenvectors=False)[0])


@pytest.mark.parametrize("integration", ["element", "fragment"])
def test_stable_time_step_kept(coarse, integration):
    base, cut = coarse
    ref = lam_max_MK(base, integration)
    for name, emb in cut.items():
        assert lam_max_MK(emb, integration) <= 4 * ref, name     # dt within a factor 2


def test_cg_lanczos_estimate_agrees_with_eigsh(coarse):
    prob = clamped(coarse[1]["oblique"])
    _, K, b = free_system(prob)
    lo, hi = extreme_eigenvalues(K)
    clo, chi = cg_lanczos_extremes(K, b, iterations=600)
    assert abs(chi - hi) <= 1e-3 * hi
    assert lo * (1 - 1e-9) <= clo <= 1.1 * lo


def pocket_piece(emb):
    vol = np.bincount(emb.pieces, emb.material_volume)
    return int(np.argmin(vol))


@pytest.mark.parametrize("solver", ["direct", "amg"])
def test_tiny_free_fragment_error_or_drop(coarse, solver):
    base, cut = coarse
    emb = cut["tiny-pocket"]
    tiny = pocket_piece(emb)
    prob = clamped(emb)
    with pytest.raises(cutfem.SingularSystemError, match=f"piece {tiny}") as info:
        prob.solve(solver=solver)
    assert info.value.pieces == [tiny]
    res = prob.solve(solver=solver, free_pieces="drop")
    assert res.dropped_pieces == [tiny]
    d = res.displacement
    in_tiny = np.zeros(emb.n_nodes, dtype=bool)
    in_tiny[emb.copy_nodes[emb.pieces == tiny].ravel()] = True
    assert np.all(d[in_tiny] == 0)
    # element integration: the rest is exactly the uncut problem (node numbering kept by parent)
    ref = clamped(base).solve(solver=solver).displacement
    rest = np.flatnonzero(~in_tiny)
    assert np.allclose(d[rest], ref[emb.node_parent[rest]], rtol=0, atol=1e-6 * np.abs(ref).max())


def test_tiny_free_fragment_fragment_integration_no_garbage(coarse):
    _, cut = coarse
    emb = cut["tiny-pocket"]
    for mf in (1e-3, 0.0):
        prob = clamped(emb, integration="fragment", min_fraction=mf)
        with pytest.raises(cutfem.SingularSystemError):
            prob.solve()
        res = prob.solve(free_pieces="drop")
        assert np.all(np.isfinite(res.u)) and np.abs(res.u).max() < 1.0


def test_conforming_reference_mesh_is_split_along_the_cut():
    # the TetGen comparison mesh (validation/remeshing.py) separates exactly like the cut
    from cutfem.validation.remeshing import conforming_mesh, geometries, min_dihedral

    plane, tcut, _ = geometries(2, "6tet")
    for geom, pieces in ((plane, 2), (tcut, 1)):
        pts, tets = conforming_mesh(geom, "pYQ")
        emb = cutfem.EmbeddedMesh((pts, tets))
        assert emb.n_pieces == pieces
        assert abs(emb.material_volume.sum() - 1.0) < 1e-12
        assert 0 < min_dihedral(pts, tets) < 90
    reg = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1.0]])
    assert abs(min_dihedral(reg, np.array([[0, 1, 2, 3]])) - np.degrees(np.arccos(1 / 3))) < 1e-9
