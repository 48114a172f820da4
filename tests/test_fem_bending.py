"""The bending term of a membrane sheet (cutfem.fem.bending) against the Kirchhoff plate.

An aluminium strip (mm, MPa) bent isometrically into a cylinder of radius R stores the plate's
bending energy D/2 (1/R)^2 per unit area, D = E t^3 / (12 (1 - nu^2)), over the area the term
covers (the bending nodes' areas); that area tends to the strip's as the mesh is refined."""

from __future__ import annotations

import numpy as np
import pytest

import cutfem
from cutfem.errors import CutfemError
from cutfem.fem import Problem, StVenantKirchhoff
from cutfem.fem.bending import bending_nodes, stiffness_and_areas
from cutfem.fem.planar import planar

E, NU, T = 70e3, 0.3, 0.5                         # aluminium, 0.5 mm sheet
D = E * T**3 / (12 * (1 - NU**2))
LX, LY = 100.0, 20.0


def strip(n: int, cut=None):
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((LX, LY), (n, max(2, n // 4))))
    if cut is not None:
        emb = emb.cut(cut)
    prob = Problem(emb, planar(StVenantKirchhoff.from_E_nu(E, NU), "membrane"), order=1,
                   thickness=T)
    prob.add_bending()
    return emb, prob


def displacement(emb, x: np.ndarray) -> np.ndarray:
    X = emb.mesh.p.T
    return (x - np.column_stack([X, np.zeros(len(X))])).ravel()


def cylinder(X: np.ndarray, R: float) -> np.ndarray:
    """The isometric map of the flat strip onto a cylinder of radius R (axis along y)."""
    return np.column_stack([R * np.sin(X[:, 0] / R), X[:, 1], R * (1 - np.cos(X[:, 0] / R))])


def bending_energy(prob, u) -> float:
    (term,) = [t for t in prob.terms if t.name == "bending"]
    return term.energy(u)


def covered_area(emb) -> float:
    X, tris = emb.mesh.p.T, emb.mesh.t.T
    _, M = stiffness_and_areas(X, tris)
    return float(M[bending_nodes(tris, emb.material_fraction, len(X))].sum())


def test_cylindrical_bending_energy_is_the_plates_at_second_order():
    R = 60.0
    errors, areas = [], []
    for n in (8, 16, 32):
        emb, prob = strip(n)
        e = bending_energy(prob, displacement(emb, cylinder(emb.mesh.p.T, R)))
        errors.append(abs(e / (0.5 * D / R**2 * covered_area(emb)) - 1))
        areas.append(covered_area(emb) / (LX * LY))
    assert errors[-1] < 1e-3
    assert errors[0] / errors[1] > 3.5 and errors[1] / errors[2] > 3.5      # O(h^2)
    # the covered area misses a strip about an element wide along the border: O(h)
    missing = 1 - np.array(areas)
    assert np.all(missing > 0)
    assert missing[:-1] / missing[1:] == pytest.approx([2.0, 2.0], rel=0.15)


def test_energy_scales_with_the_curvature_squared_and_vanishes_on_affine_maps():
    emb, prob = strip(16)
    X = emb.mesh.p.T
    e60 = bending_energy(prob, displacement(emb, cylinder(X, 60.0)))
    e120 = bending_energy(prob, displacement(emb, cylinder(X, 120.0)))
    assert e60 / e120 == pytest.approx(4.0, rel=2e-2)
    rng = np.random.default_rng(1)
    A, b = rng.normal(size=(3, 2)), rng.normal(size=3)              # any affine map, rotations
    assert abs(bending_energy(prob, displacement(emb, X @ A.T + b))) < 1e-9 * e60
    assert abs(bending_energy(prob, np.zeros(3 * len(X)))) < 1e-12 * e60


def test_gradient_and_tangent_of_the_problem_include_the_term():
    emb, prob = strip(8)
    u = displacement(emb, cylinder(emb.mesh.p.T, 80.0))
    (term,) = [t for t in prob.terms if t.name == "bending"]
    rng = np.random.default_rng(2)
    v = rng.normal(size=u.size)
    h = 1e-3
    fd = (term.energy(u + h * v) - term.energy(u - h * v)) / (2 * h)
    assert fd == pytest.approx(term.gradient(u) @ v, rel=1e-7)
    K_with = prob.tangent(u)
    K_without = prob.elastic.tangent(u)
    assert abs((K_with - K_without) @ v - term.Q @ v).max() < 1e-9 * abs(term.Q @ v).max()


def test_a_cut_is_a_hinge():
    """Folding one side of a cut rigidly about it costs no bending energy; uncut it does."""
    a = 53.1
    line = np.array([[a, -1.0], [a, LY + 1.0]])
    theta = 0.4
    for cut in (line, None):
        emb, prob = strip(16, cut)
        X = emb.mesh.p.T
        x = np.column_stack([X, np.zeros(len(X))])
        if cut is not None:
            right = np.zeros(len(X), dtype=bool)
            on_right = np.array([X[emb.mesh.t[:, k]].mean(axis=0)[0] > a
                                 for k in range(emb.n_elements)])
            # copies are labelled by piece; the right piece is the one of a whole right element
            whole = (emb.material_fraction == 1.0) & on_right
            right_piece = emb.pieces[np.flatnonzero(whole)[0]]
            right[emb.mesh.t[:, emb.pieces == right_piece].ravel()] = True
        else:
            right = X[:, 0] > a
        c, s = np.cos(theta), np.sin(theta)
        dx = X[right, 0] - a
        x[right, 0], x[right, 2] = a + c * dx, s * dx
        e = bending_energy(prob, displacement(emb, x))
        if cut is not None:
            assert emb.n_pieces == 2
            assert abs(e) < 1e-9 * D * LY
        else:
            # a kink of angle theta smeared over about an element h: D theta^2 / h per length
            assert e > 0.1 * D * theta**2 * LY / (LX / 16)


def test_bending_is_refused_off_p1_membranes():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((LX, LY), (4, 2)))
    plate = Problem(emb, planar(StVenantKirchhoff.from_E_nu(E, NU), "plane-stress"), order=1,
                    thickness=T)
    plate.add_bending()
    with pytest.raises(CutfemError, match="membrane"):
        _ = plate.terms


def test_a_ribbon_narrower_than_an_element_bends_freely():
    """Two cuts 0.2 mm apart across elements 5 mm tall free a ribbon made of cut copies only:
    the term does not extrapolate the ribbon to whole elements (documented behaviour)."""
    cuts = (np.array([[-1.0, 9.9], [LX + 1, 9.9], [-1.0, 10.1], [LX + 1, 10.1]]),
            np.array([[0, 1], [2, 3]]))
    emb, prob = strip(16, cuts)
    assert emb.n_pieces == 3
    X = emb.mesh.p.T
    mid = np.array([X[emb.mesh.t[:, k]].mean(axis=0)[1] for k in range(emb.n_elements)])
    ribbon = emb.pieces[np.flatnonzero(np.isclose(mid, 10.0, atol=2.5))]
    # the ribbon's piece: the one whose material area is 0.2 * LX
    areas = np.bincount(emb.pieces, weights=emb.material_volume)
    (rp,) = np.flatnonzero(np.isclose(areas, 0.2 * LX, rtol=1e-9))
    assert rp in ribbon
    x = np.column_stack([X, np.zeros(len(X))])
    nodes = np.unique(emb.mesh.t[:, emb.pieces == rp])
    x[nodes] = cylinder(X[nodes], 60.0)
    e = bending_energy(prob, displacement(emb, x))
    whole, wprob = strip(16)
    e_whole = bending_energy(wprob, displacement(whole, cylinder(whole.mesh.p.T, 60.0)))
    assert e_whole > 0 and abs(e) < 1e-9 * e_whole
