"""Error estimate, refinement of the embedding mesh and the adaptive loop (issue 20).

* the Zienkiewicz-Zhu estimate vanishes where the finite-element stress is exact and continuous
  (homogeneous P1 state, pure bending of a split beam in P2) and its effectivity index against
  the exact energy error of the DCB (from the work of the load) lies in [0.5, 2];
* bisection and layered refinement are conforming (no hanging faces: the boundary area is the
  box's), nest (children tile their parents), keep the Kuhn mesh's 45 degrees, and the refined
  mesh cut again with the same surface has the same exact material and cut area;
* fronts: the boundary edges of a cut surface inside the mesh;
* on refined meshes cut copies keep the conditioning bounds of tests/test_conditioning.py;
* the adaptive loop on the DCB reduces the compliance error level by level with the
  effectivity in [0.5, 2].
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import dcb_energy_error, dcb_problem, triangle_areas

import cutfem
from cutfem.fem import LinearElastic, Problem, doerfler, estimate_error, solve_adaptive
from cutfem.local_layers import LocalLayeredMesh
from cutfem.refine import (
    LayeredMesh,
    bisect,
    front_segments,
    locate_in,
    mesh_min_dihedral,
    tet_front_distance,
)
from cutfem.validation.cases import _common as c
from cutfem.validation.cases import dcb
from cutfem.validation.remeshing import extreme_eigenvalues

MAT = LinearElastic.from_E_nu(70000.0, 0.0)


def volumes(mesh):
    P, T = mesh.p.T, mesh.t.T
    return np.abs(np.einsum("ij,ij->i", np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]),
                            P[T[:, 3]] - P[T[:, 0]])) / 6


def boundary_area(mesh):
    T = mesh.t.T
    f = np.sort(T[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]], axis=2).reshape(-1, 3)
    u, cnt = np.unique(f, axis=0, return_counts=True)
    assert cnt.max() <= 2
    P = mesh.p.T[u[cnt == 1]]
    return np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1).sum() / 2


# ---------------------------------------------------------------------------- estimate
def test_estimate_vanishes_for_a_homogeneous_p1_state():
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((2, 1, 1), (4, 2, 2), perturb=0.15, seed=1))
    emb = emb.cut(c.rect(0, 1.03, (-1, -1), (2, 2)))                   # a full transverse cut
    pb = Problem(emb, LinearElastic.from_E_nu(2.1e11, 0.3), order=1, integration="fragment")
    G = np.array([[1e-3, 2e-4, 0], [0, -3e-4, 1e-4], [5e-5, 0, 2e-4]])
    u = (pb.disc.doflocs @ G.T).ravel()                # homogeneous strain: exact, continuous
    est = estimate_error(pb, u)
    assert est.energy_norm > 0
    assert est.eta <= 1e-9 * est.energy_norm


def test_estimate_vanishes_for_pure_bending_of_a_split_beam_p2():
    """Split along the neutral plane: the bending field is exact in P2 on each half (the cut
    is traction-free in it), the stress linear and continuous in each half."""
    emb = c.build((c.L, c.H, c.B), (10, 3, 1),
                  c.rect(1, c.H / 2, (-5, -5), (c.L + 5, c.B + 5)))
    pb = c.problem(emb, MAT, 2, "fragment")
    pb.add_dirichlet("x-")
    t, grad = c.end_moment_traction()
    pb.add_traction("x+", t, gradient=grad)
    res = pb.solve(solver="direct")
    est = estimate_error(pb, res.u)
    assert est.eta <= 1e-6 * est.energy_norm


def test_estimate_effectivity_on_the_dcb():
    emb = c.build(dcb.SIZE, dcb.cells(3), dcb.CUT)
    pb = c.problem(emb, MAT, 2, "fragment")
    pb.add_dirichlet("x-")
    dcb.load(pb)
    res = pb.solve(solver="direct")
    est = estimate_error(pb, res.u)
    exact = dcb_energy_error(pb, res.u, est.energy_norm)
    assert 0.5 <= est.eta / exact <= 2.0
    assert est.element.shape == (emb.n_elements,)
    assert est.per_parent(emb).shape == (emb.base_mesh.t.shape[1],)
    # the largest contributions sit at the crack front x = 40, y = 10
    worst = np.argsort(est.per_parent(emb))[-4:]
    cen = emb.base_mesh.p[:, emb.base_mesh.t[:, worst]].mean(axis=1)
    assert np.all(np.hypot(cen[0] - 40, cen[1] - 10) < 12)


def test_doerfler_marking():
    eta2 = np.array([1.0, 5.0, 2.0, 2.0, 0.0])
    np.testing.assert_array_equal(doerfler(eta2, 0.5), [1])
    np.testing.assert_array_equal(doerfler(eta2, 0.6), [1, 2])
    np.testing.assert_array_equal(doerfler(eta2, 1.0), [0, 1, 2, 3])


# ---------------------------------------------------------------------------- refinement
def test_bisection_is_conforming_nested_and_keeps_kuhn_angles():
    mesh = cutfem.box_mesh((2.0, 1.0, 1.0), (4, 2, 2))
    v0, a0 = volumes(mesh), boundary_area(mesh)
    cur, anc = mesh, np.arange(mesh.t.shape[1])
    for step in range(3):
        marked = np.flatnonzero(cur.p[:, cur.t].mean(axis=1)[0] < 0.6 / (step + 1))
        cur, a = bisect(cur, marked, times=3)
        anc = anc[a]
        assert boundary_area(cur) == pytest.approx(a0, rel=1e-12)
        np.testing.assert_allclose(np.bincount(anc, volumes(cur), minlength=len(v0)), v0,
                                   rtol=1e-12)
        assert mesh_min_dihedral(cur) == pytest.approx(45.0, abs=1e-9)
    assert cur.t.shape[1] > 4 * mesh.t.shape[1]


def test_locate_in_finds_the_parent():
    mesh = cutfem.box_mesh((1, 1, 1), (3, 3, 3), perturb=0.1, seed=2)
    cen = mesh.p[:, mesh.t].mean(axis=1).T
    np.testing.assert_array_equal(locate_in(mesh, cen), np.arange(mesh.t.shape[1]))
    assert locate_in(mesh, np.array([[2.0, 0.5, 0.5]]))[0] == -1


def test_layered_refinement_is_conforming_and_keeps_the_layers():
    lay = LayeredMesh.box((4.0, 2.0, 1.0), (4, 2, 2))
    a0 = boundary_area(lay.mesh)
    assert a0 == pytest.approx(2 * (8 + 4 + 2))
    for _ in range(3):
        near = np.flatnonzero(np.linalg.norm(
            lay.mesh.p[:2, lay.mesh.t].mean(axis=1).T - [1.0, 1.0], axis=1) < 0.7)
        lay, anc = lay.refined(near)
        assert boundary_area(lay.mesh) == pytest.approx(a0, rel=1e-12)
        assert volumes(lay.mesh).sum() == pytest.approx(8.0, rel=1e-12)
        np.testing.assert_array_equal(np.unique(lay.mesh.p[2]), [0.0, 0.5, 1.0])
    tri = lay.triangles
    X = tri.p[:, tri.t]
    ang = []
    for i in range(3):
        u, v = X[:, (i + 1) % 3] - X[:, i], X[:, (i + 2) % 3] - X[:, i]
        ang.append(np.degrees(np.arccos(np.sum(u * v, 0) / np.linalg.norm(u, axis=0)
                                        / np.linalg.norm(v, axis=0))))
    assert np.min(ang) >= 20.0                      # red-green-blue keeps the angles bounded


def _towards_the_dcb_front(lay, levels, bound=None):
    """Refine the triangles under the tetrahedra nearest the DCB front (x = 40, y = 10)
    ``levels`` times, with or without the angle bound; the meshes of every level."""
    out = []
    for _ in range(levels):
        c2 = lay.mesh.p[:2, lay.mesh.t].mean(axis=1).T
        d = np.hypot(c2[:, 0] - 40.0, c2[:, 1] - 10.0)
        lay = lay.refined(np.flatnonzero(d <= np.quantile(d, 0.1)))[0]
        if bound is not None:
            lay = lay.bounded(bound)
        out.append(lay)
    return out


def test_bounded_layers_keep_the_angle_bound_on_every_level():
    """In-plane refinement alone makes needles whose angles halve with every level; with the
    bound the layers are halved (and flat prisms refined) so that no level drops below it,
    and the mesh stays a conforming layered partition of the box."""
    start = LayeredMesh.tensor(np.linspace(0, 100, 11), [0.0, 6.0, 13.0, 20.0], [0.0, 10.0])
    a0 = boundary_area(start.mesh)
    plain = [mesh_min_dihedral(x.mesh) for x in _towards_the_dcb_front(start, 7)]
    assert plain[-1] < 1.0 and np.all(np.diff(plain) <= 1e-12)           # needles
    for bound, n in ((3.5, 7), (10.0, 4)):
        levels = _towards_the_dcb_front(start, n, bound)
        angles = [mesh_min_dihedral(x.mesh) for x in levels]
        assert min(angles) >= bound
        assert len(levels[-1].z) > 2                                       # layers halved
        for lay in levels:
            assert boundary_area(lay.mesh) == pytest.approx(a0, rel=1e-12)
            assert volumes(lay.mesh).sum() == pytest.approx(20000.0, rel=1e-12)
            assert np.all(volumes(lay.mesh) > 0)
            np.testing.assert_array_equal(np.unique(lay.mesh.p[2]), lay.z)
        # the bound costs layers, not resolution: the smallest triangle is the plain route's
        assert np.min(triangle_areas(levels[-1].triangles)) == pytest.approx(
            np.min(triangle_areas(_towards_the_dcb_front(start, n)[-1].triangles)))


def test_bounded_layers_refine_flat_prisms():
    lay = LayeredMesh.tensor([0.0, 8.0, 16.0], [0.0, 8.0], np.linspace(0.0, 1.0, 5))
    assert mesh_min_dihedral(lay.mesh) < 5.0                               # flat tetrahedra
    fixed = lay.bounded(5.0)
    assert mesh_min_dihedral(fixed.mesh) >= 5.0
    np.testing.assert_array_equal(fixed.z, lay.z)                          # layers kept
    assert fixed.n_triangles > lay.n_triangles
    assert volumes(fixed.mesh).sum() == pytest.approx(128.0, rel=1e-12)


def test_fronts_of_the_dcb_crack():
    mesh = cutfem.box_mesh(dcb.SIZE, dcb.cells(2))
    segs = front_segments([dcb.CUT], (mesh.p.min(axis=1), mesh.p.max(axis=1)))
    np.testing.assert_allclose(segs, [[[40, 10, 10], [40, 10, 0]]])
    d = tet_front_distance(mesh, segs)
    assert d.min() == 0.0 and np.all(d >= 0)
    closed = (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]),
              np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]))
    assert len(front_segments([closed], (np.zeros(3), np.ones(3)))) == 0


def _refine(refine, lay, marked):
    if refine == "bisect":
        return bisect(lay.mesh, marked, 3)[0]
    if refine == "local":                           # twice in the plane: local z-steps
        fine, anc = LocalLayeredMesh(lay.triangles, lay.z).refined(marked)
        fine = fine.refined(np.flatnonzero(np.isin(anc, marked)))[0].bounded(12.0)
        assert fine.levels.max() > 0 and fine.levels.min() == 0
        return fine.mesh
    fine = lay.refined(marked)[0]
    return (fine.bounded(5.0) if refine == "bounded" else fine).mesh


@pytest.mark.parametrize("refine", ["bisect", "layered", "bounded", "local"])
def test_recut_after_refinement_is_exact(refine):
    lay = LayeredMesh.tensor(np.linspace(0, 100, 6), [0.0, 6.0, 13.0, 20.0], [0.0, 10.0])
    mesh = lay.mesh
    first = cutfem.EmbeddedMesh(mesh).cut(dcb.CUT)
    near = np.flatnonzero(tet_front_distance(mesh, front_segments(
        [dcb.CUT], (mesh.p.min(axis=1), mesh.p.max(axis=1)))) < 15)
    fine = _refine(refine, lay, near)
    again = cutfem.EmbeddedMesh(fine).cut(dcb.CUT)
    assert again.n_elements > first.n_elements
    for emb in (first, again):
        assert emb.material_volume.sum() == pytest.approx(20000.0, rel=1e-13)
        # box surface plus both faces of the crack inside (60 x 10)
        assert emb.material_surface().area() == pytest.approx(2 * (2000 + 1000 + 200)
                                                              + 2 * 600, rel=1e-12)


@pytest.mark.parametrize("refine", ["bisect", "layered", "bounded", "local"])
def test_conditioning_bounds_on_refined_meshes(refine):
    """As tests/test_conditioning.py: element integration within 10x of the uncut mesh,
    fragment integration within 10/min_fraction."""
    lay = LayeredMesh.box((2.0, 1.0, 1.0), (4, 2, 2))
    marked = np.flatnonzero(lay.mesh.p[0, lay.mesh.t].mean(axis=0) > 1.0)
    mesh = _refine(refine, lay, marked)
    cut = (np.array([[1.3, -1, -1], [1.3 + 0.26, 2, -1], [1.3 + 0.4, 2, 2], [1.3 + 0.14, -1, 2]]),
           np.array([[0, 1, 2], [0, 2, 3]]))

    def kappa(emb, integration):
        pb = Problem(emb, LinearElastic.from_E_nu(1000.0, 0.3), order=1,
                     integration=integration)
        pb.add_dirichlet("x-")
        pb.add_dirichlet("x+")
        fixed, _ = pb.constraints()
        free = np.setdiff1d(np.arange(pb.n_dofs), fixed)
        K = pb.tangent(np.zeros(pb.n_dofs))
        lmin, lmax = extreme_eigenvalues(sp.csr_matrix(K[free][:, free]))
        return lmax / lmin

    base = cutfem.EmbeddedMesh(mesh)
    ref = kappa(base, "element")
    emb = base.cut(cut)
    assert np.any(emb.material_fraction < 0.05)
    assert kappa(emb, "element") <= 10 * ref
    assert kappa(emb, "fragment") <= 10 * ref / 1e-3


# ---------------------------------------------------------------------------- adaptive loop
def test_adaptive_dcb_reduces_the_error_with_effectivity_in_bounds():
    lay = LayeredMesh.tensor(np.linspace(0, 100, 11), [0.0, 6.0, 13.0, 20.0], [0.0, 10.0])
    out = []

    def on_level(lev):
        pb, u = lev.problem, lev.result.u
        err = abs(dcb.compliance(pb, u) - dcb.REFERENCE) / dcb.REFERENCE
        exact = dcb_energy_error(pb, u, lev.estimate.energy_norm)
        out.append((lev.n_dofs, err, lev.estimate.eta / exact, lev.marked))

    levels = solve_adaptive(lay, [dcb.CUT], dcb_problem, max_levels=2,
                            solve={"solver": "direct"}, on_level=on_level)
    assert [lv.level for lv in levels] == [0, 1, 2]
    dofs, err, eff, marked = zip(*out, strict=True)
    assert np.all(np.diff(dofs) > 0) and np.all(np.diff(err) < 0)
    assert err[-1] < 0.5 * err[0]
    assert all(0.5 <= e <= 2.0 for e in eff)
    assert marked[-1] is None and all(len(m) for m in marked[:-1])
    assert levels[0].problem is None and levels[-1].problem is not None   # keep=False


def test_adaptive_dcb_with_bounded_angles():
    """The bounded route: every level's smallest dihedral angle at least the bound (the
    in-plane route's drops below it from the third level on), the error falls, effectivity
    in [0.5, 2]."""
    lay = LayeredMesh.tensor(np.linspace(0, 100, 11), [0.0, 6.0, 13.0, 20.0], [0.0, 10.0])
    out = []

    def on_level(lev):
        pb, u = lev.problem, lev.result.u
        exact = dcb_energy_error(pb, u, lev.estimate.energy_norm)
        out.append((abs(dcb.compliance(pb, u) / dcb.REFERENCE - 1), lev.estimate.eta / exact))

    levels = solve_adaptive(lay, [dcb.CUT], dcb_problem, max_levels=3, min_dihedral=10.0,
                            solve={"solver": "direct"}, on_level=on_level)
    angles = [lv.min_dihedral for lv in levels]
    assert len(levels) == 4 and min(angles) >= 10.0
    assert len(np.unique(levels[-1].background.p[2])) > 2                 # layers halved
    err, eff = zip(*out, strict=True)
    assert np.all(np.diff(err) < 0) and all(0.5 <= e <= 2.0 for e in eff)
    with pytest.raises(cutfem.CutfemError, match="min_dihedral"):
        solve_adaptive(lay, [dcb.CUT], dcb_problem, min_dihedral=45.0)


def test_adaptive_fronts_marks_the_band_around_the_front():
    mesh = cutfem.box_mesh(dcb.SIZE, dcb.cells(2))
    for factor in (0.05, 1.0):
        seen = []
        solve_adaptive(mesh, [dcb.CUT], dcb_problem, strategy="fronts", front_distance=factor,
                       max_levels=1, bisections=1, solve={"solver": "direct"},
                       on_level=lambda lev, seen=seen: seen.append(lev.marked))
        X = mesh.p[:, mesh.t]                                          # (3, 4, m)
        dist = np.hypot(X[0] - 40, X[1] - 10).min(axis=0)   # the front: x = 40, y = 10
        size = np.max([np.linalg.norm(X[:, i] - X[:, j], axis=0)
                       for i in range(4) for j in range(i + 1, 4)], axis=0)
        marked = np.zeros(mesh.t.shape[1], bool)
        marked[seen[0]] = True
        assert marked.any() and np.all(dist[marked] <= factor * size[marked])
        assert np.all(dist[~marked] > factor * size[~marked])


def test_adaptive_input_errors():
    mesh = cutfem.box_mesh((1, 1, 1), (1, 1, 1))
    for kw in ({"strategy": "gradient"}, {"fraction": 0.0}, {"max_levels": -1},
               {"target_error": 0.0}, {"bisections": 0}, {"max_dofs": 0}):
        with pytest.raises(cutfem.CutfemError):
            solve_adaptive(mesh, [], dcb_problem, **kw)
    with pytest.raises(cutfem.CutfemError, match="fronts"):
        solve_adaptive(mesh, [], dcb_problem, strategy="fronts")


def test_adaptive_stops_on_request_and_on_the_dof_budget():
    mesh = cutfem.box_mesh(dcb.SIZE, dcb.cells(2))
    kw = {"solve": {"solver": "direct"}, "max_levels": 5}
    levels = solve_adaptive(mesh, [dcb.CUT], dcb_problem, on_level=lambda lev: lev.level == 1,
                            **kw)
    assert [lv.level for lv in levels] == [0, 1] and levels[-1].marked is None
    levels = solve_adaptive(mesh, [dcb.CUT], dcb_problem, max_dofs=1, **kw)
    assert len(levels) == 1


@pytest.mark.slow
def test_docs_adapt_snippet_runs(tmp_path, monkeypatch):
    """The Python block of docs/adapt.md as written (in a scratch directory: it writes files)."""
    import contextlib
    import io
    import re
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "adapt.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    with contextlib.redirect_stdout(io.StringIO()):
        exec(compile(blocks[0], "docs/adapt.md", "exec"), ns)           # noqa: S102 (our docs)
    levels = ns["levels"]
    assert [lv.level for lv in levels] == [0, 1, 2, 3]
    assert np.all(np.diff([lv.estimate.relative for lv in levels]) < 0)
    import meshio

    vtu = meshio.read(tmp_path / "dcb.vtu")
    np.testing.assert_allclose(vtu.cell_data["error_estimate"][0], ns["est"].element)
