"""Layered meshes with z-steps local to the crack front (:mod:`cutfem.local_layers`).

* with equal levels everywhere the column sweep is the split of :class:`LayeredMesh`, bit for
  bit (points, tetrahedra, their order);
* with mixed levels and 2:1 transitions the mesh is conforming: every interior face shared by
  exactly two tetrahedra, boundary faces only on the box's sides, volumes > 0 summing to the
  box's; and a patch test: P1 and P2 elasticity with an affine displacement prescribed on the
  boundary reproduce it to round-off (a hanging node or a non-matching face would not);
* the local angle-bounded refinement keeps the bound on every level with fewer tetrahedra than
  the global layers of :meth:`LayeredMesh.bounded` and the same in-plane resolution;
* the adaptive loop on the DCB with local layers: angle bound kept, error falls, effectivity
  in [0.5, 2], the thin steps only near the front.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import dcb_energy_error, dcb_problem, triangle_areas

import cutfem
from cutfem.fem import LinearElastic, Problem, solve_adaptive
from cutfem.local_layers import LocalLayeredMesh, balanced_levels
from cutfem.refine import LayeredMesh, mesh_min_dihedral
from cutfem.validation.cases import dcb

DCB_X, DCB_Y, DCB_Z = np.linspace(0, 100, 11), [0.0, 6.0, 13.0, 20.0], [0.0, 10.0]


def faces_and_volumes(mesh):
    """(unique faces, their counts, signed volumes) of a tetrahedral mesh."""
    P, T = mesh.p.T, mesh.t.T
    vol = np.einsum("ij,ij->i", np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]),
                    P[T[:, 3]] - P[T[:, 0]]) / 6
    f = np.sort(T[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]], axis=2).reshape(-1, 3)
    u, cnt = np.unique(f, axis=0, return_counts=True)
    return u, cnt, vol


def assert_conforming(mesh, box_volume):
    u, cnt, vol = faces_and_volumes(mesh)
    assert cnt.max() == 2 and np.all(vol > 0)
    assert vol.sum() == pytest.approx(box_volume, rel=1e-13)
    X = mesh.p.T[u[cnt == 1]]                                   # (nb, 3 corners, 3)
    lo, hi = mesh.p.min(axis=1), mesh.p.max(axis=1)
    on_side = np.zeros(len(X), dtype=bool)
    for ax in range(3):
        for val in (lo[ax], hi[ax]):
            on_side |= np.all(X[:, :, ax] == val, axis=1)
    assert on_side.all()                                        # no face open inside the box


def mixed(lay: LocalLayeredMesh, centre, radius, level):
    """``lay`` with level ``level`` at the vertices within ``radius`` of ``centre`` (x-y)."""
    lv = np.zeros(lay.triangles.p.shape[1], dtype=np.int64)
    lv[np.hypot(*(lay.triangles.p - np.asarray(centre)[:, None])) < radius] = level
    return LocalLayeredMesh(lay.triangles, lay.z, lv)


def test_equal_levels_are_the_layered_mesh_bit_for_bit():
    lay = LayeredMesh.tensor([0.0, 1.0, 2.5, 4.0], [0.0, 0.7, 2.0], [0.0, 0.3, 1.0, 1.2])
    lay = lay.refined(np.arange(0, lay.mesh.t.shape[1], 5))[0]     # red-green-blue section
    for k in (0, 2):
        loc = LocalLayeredMesh(lay.triangles, lay.z, np.full(lay.triangles.p.shape[1], k))
        z = np.unique(loc.mesh.p[2])
        assert len(z) == 3 * 2**k + 1
        ref = LayeredMesh(lay.triangles, z)
        np.testing.assert_array_equal(loc.mesh.p, ref.mesh.p)
        np.testing.assert_array_equal(loc.mesh.t, ref.mesh.t)
        np.testing.assert_array_equal(loc.tet_triangle(), ref.tet_triangle())
    np.testing.assert_array_equal(np.unique(LocalLayeredMesh(lay.triangles, lay.z).mesh.p[2]),
                                  lay.z)


def test_balance_raises_the_smaller_level():
    tri = LayeredMesh.box((4.0, 1.0, 1.0), (4, 1, 1)).triangles
    lv = np.zeros(tri.p.shape[1], dtype=np.int64)
    lv[np.argmin(np.hypot(*tri.p))] = 3                         # the vertex (0, 0)
    out = balanced_levels(tri, lv)
    a, b = tri.facets
    assert np.abs(out[a] - out[b]).max() <= 1 and np.all(out >= lv)
    assert out.max() == 3 and out.min() == 0
    # the smallest balanced levels: 3 minus the graph distance, no lower than 0
    by_x = {x: out[tri.p[0] == x] for x in np.unique(tri.p[0])}
    assert by_x[4.0].max() == 0 and by_x[0.0].min() == 2


@pytest.mark.parametrize("level", [1, 3])
def test_mixed_levels_are_conforming(level):
    lay = LocalLayeredMesh.tensor(np.linspace(0, 4, 9), np.linspace(0, 2, 5), [0.0, 0.4, 1.0])
    loc = mixed(lay, (1.0, 1.0), 0.8, level)
    a, b = loc.triangles.facets
    assert np.abs(loc.levels[a] - loc.levels[b]).max() == 1       # 2:1 transitions present
    assert loc.levels.max() == level and loc.levels.min() == 0
    assert_conforming(loc.mesh, 8.0)
    # every vertical line carries the z-nodes of its level, and nothing else
    for v in (0, int(np.argmax(loc.levels))):
        on = np.flatnonzero(np.all(loc.mesh.p[:2] == loc.triangles.p[:, [v]], axis=0))
        sub = np.linspace(0, 1, 2**loc.levels[v] + 1)
        want = np.unique(np.concatenate([0.4 * sub, 0.4 + 0.6 * sub]))
        np.testing.assert_allclose(np.sort(loc.mesh.p[2, on]), want, rtol=0, atol=1e-15)


@pytest.mark.parametrize("order", [1, 2])
def test_patch_test_on_mixed_levels(order):
    """Steel in SI, small strains: an affine displacement on the whole boundary is the
    solution inside to round-off."""
    lay = LocalLayeredMesh.tensor(np.linspace(0, 0.4, 5), np.linspace(0, 0.2, 3),
                                  [0.0, 0.05, 0.1])
    lay = lay.refined(np.flatnonzero(lay.mesh.p[0, lay.mesh.t].mean(axis=0) < 0.15))[0]
    loc = mixed(lay, (0.1, 0.1), 0.12, 2)
    assert loc.levels.max() == 2 and loc.levels.min() == 0
    G = np.array([[1e-4, 2e-5, -3e-5], [-1e-5, 3e-4, 2e-5], [4e-5, -2e-5, -1e-4]])
    u0 = np.array([1e-5, -2e-5, 3e-5])
    pb = Problem(cutfem.EmbeddedMesh(loc.mesh), LinearElastic.from_E_nu(2.1e11, 0.3),
                 order=order)
    for side in ("x-", "x+", "y-", "y+", "z-", "z+"):
        pb.add_dirichlet(side, u0, gradient=G)
    u = pb.solve(solver="direct").u.reshape(-1, 3)
    exact = u0 + pb.disc.doflocs @ G.T
    assert np.abs(u - exact).max() <= 1e-10 * np.abs(exact).max()


def _towards_the_dcb_front(lay, levels, bound):
    out = []
    for _ in range(levels):
        c2 = lay.mesh.p[:2, lay.mesh.t].mean(axis=1).T
        d = np.hypot(c2[:, 0] - 40.0, c2[:, 1] - 10.0)
        lay = lay.refined(np.flatnonzero(d <= np.quantile(d, 0.1)))[0].bounded(bound)
        out.append(lay)
    return out


def test_local_layers_keep_the_angle_bound_on_every_level():
    """Every level at least the bound, conforming; the thin steps stay near the front (far
    columns keep level 0) and cost fewer tetrahedra than global layers of the same bound and
    the same smallest triangle."""
    for bound, n in ((3.5, 6), (10.0, 4)):
        local = _towards_the_dcb_front(LocalLayeredMesh.tensor(DCB_X, DCB_Y, DCB_Z), n, bound)
        glob = _towards_the_dcb_front(LayeredMesh.tensor(DCB_X, DCB_Y, DCB_Z), n, bound)
        for lay in local:
            assert mesh_min_dihedral(lay.mesh) >= bound
            assert_conforming(lay.mesh, 20000.0)
        last = local[-1]
        assert last.levels.max() >= 2 and last.levels.min() == 0
        far = np.hypot(last.triangles.p[0] - 40.0, last.triangles.p[1] - 10.0) > 40.0
        assert np.all(last.levels[far] == 0)
        assert last.mesh.t.shape[1] < 0.7 * glob[-1].mesh.t.shape[1]
        area = [np.min(triangle_areas(x.triangles)) for x in (last, glob[-1])]
        assert area[0] == pytest.approx(area[1])


def test_local_layers_refine_flat_prisms_in_the_plane():
    lay = LocalLayeredMesh.tensor([0.0, 8.0, 16.0], [0.0, 8.0], np.linspace(0.0, 1.0, 5))
    assert mesh_min_dihedral(lay.mesh) < 5.0
    fixed = lay.bounded(5.0)
    assert mesh_min_dihedral(fixed.mesh) >= 5.0
    assert fixed.levels.max() == 0 and fixed.n_triangles > lay.n_triangles
    assert_conforming(fixed.mesh, 128.0)


def test_refined_carries_levels_to_the_midpoints_and_ancestors():
    lay = mixed(LocalLayeredMesh.tensor(np.linspace(0, 4, 5), [0.0, 1.0, 2.0], [0.0, 1.0]),
                (0.0, 0.0), 1.5, 2)
    marked = np.flatnonzero(lay.mesh.p[0, lay.mesh.t].mean(axis=0) < 2.0)
    fine, anc = lay.refined(marked)
    n_old = lay.triangles.p.shape[1]
    np.testing.assert_array_equal(fine.levels[:n_old], lay.levels)
    a, b = lay.triangles.facets
    mid = 0.5 * (lay.triangles.p[:, a] + lay.triangles.p[:, b])
    for v in range(n_old, fine.triangles.p.shape[1]):
        e = np.argmin(np.hypot(*(mid - fine.triangles.p[:, [v]])))
        assert fine.levels[v] == max(lay.levels[a[e]], lay.levels[b[e]])
    cen = fine.mesh.p[:, fine.mesh.t].mean(axis=1)
    X = lay.mesh.p[:, lay.mesh.t[:, anc]]                       # ancestors hold the centroids
    lam = np.linalg.solve(np.transpose(X[:, 1:] - X[:, :1], (2, 0, 1)),
                          (cen - X[:, 0]).T[:, :, None])[:, :, 0]
    assert np.all(lam >= -1e-12) and np.all(lam.sum(axis=1) <= 1 + 1e-12)
    assert_conforming(fine.mesh, 8.0)


def test_adaptive_dcb_with_local_layers():
    out = []

    def on_level(lev):
        pb, u = lev.problem, lev.result.u
        exact = dcb_energy_error(pb, u, lev.estimate.energy_norm)
        out.append((abs(dcb.compliance(pb, u) / dcb.REFERENCE - 1), lev.estimate.eta / exact))

    levels = solve_adaptive(LocalLayeredMesh.tensor(DCB_X, DCB_Y, DCB_Z), [dcb.CUT],
                            dcb_problem, max_levels=4, min_dihedral=10.0,
                            solve={"solver": "direct"}, on_level=on_level, keep=True)
    angles = [lv.min_dihedral for lv in levels]
    assert len(levels) == 5 and min(angles) >= 10.0
    z_lines = [len(np.unique(lv.background.p[2])) for lv in levels]
    assert z_lines[-1] > 2                                        # z-steps refined ...
    far = levels[-1].background.p[0] > 90.0                       # ... not at the far end
    assert len(np.unique(levels[-1].background.p[2, far])) == 2
    err, eff = zip(*out, strict=True)
    assert np.all(np.diff(err) < 0) and all(0.5 <= e <= 2.0 for e in eff)


def test_local_layers_input_errors():
    tri = LayeredMesh.box((1.0, 1.0, 1.0), (1, 1, 1)).triangles
    for z, levels in (([0.0, 0.0], None), ([1.0], None), ([0.0, 1.0], [0, 0, 0]),
                      ([0.0, 1.0], [0, -1, 0, 0])):
        with pytest.raises(cutfem.MeshError, match="local layered mesh"):
            LocalLayeredMesh(tri, z, levels)
