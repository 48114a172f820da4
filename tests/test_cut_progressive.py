"""Progressive cuts, cuts of deformed meshes, carving, state round trips (issue 3)."""

from fractions import Fraction

import numpy as np
import pytest
from conftest import merge, octahedron, square

import cutfem
from cutfem.cutting.checks import check_invariants


def exact_piece_volumes(emb):
    vols = [Fraction(0)] * emb.n_pieces
    for k in range(emb.n_elements):
        vols[emb.pieces[k]] += emb.material_volume_exact(k)
    return sorted(vols)


def summary(emb):
    return emb.n_pieces, exact_piece_volumes(emb), round(emb.material_surface().area(), 10)


SURF = merge(square(0, 0.375), square(1, 0.625),
             (np.array([[0.125, 0.0625, 0.5], [0.875, 0.25, 0.875], [0.25, 0.9375, 0.625]]),
              [[0, 1, 2]]))
MESH = cutfem.box_mesh((1, 1, 1), (4, 4, 4), "6tet")


def test_batch_single_and_random_orders_agree():
    ref = summary(cutfem.EmbeddedMesh(MESH).cut(SURF))
    emb = cutfem.EmbeddedMesh(MESH)
    for k in range(len(SURF[1])):
        emb = emb.cut((SURF[0], SURF[1][k:k + 1]))
    assert summary(emb) == ref
    rng = np.random.default_rng(1)
    perm = rng.permutation(len(SURF[1]))
    emb = cutfem.EmbeddedMesh(MESH).cut((SURF[0], SURF[1][perm[:2]]))
    emb = emb.cut((SURF[0], SURF[1][perm[2:]]))
    assert summary(emb) == ref
    assert check_invariants(emb) == []


def test_affine_invariance_exact():
    # dyadic map, mesh and surface: positions and mapped surface are exact floats
    A = np.array([[2.0, 0.5, 0.0], [0.0, 1.0, 0.25], [0.5, 0.0, 4.0]])
    b = np.array([1.0, -2.0, 0.5])
    emb = cutfem.EmbeddedMesh(MESH)
    x = emb.mesh.p.T @ A.T + b
    moved = emb.cut((SURF[0] @ A.T + b, SURF[1]), positions=x)
    rest = emb.cut(SURF)
    assert summary(moved) == summary(rest)


def test_affine_invariance_rotation():
    th = 0.7
    A = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1.3]])
    emb = cutfem.EmbeddedMesh(MESH)
    moved = emb.cut((SURF[0] @ A.T, SURF[1]), positions=emb.mesh.p.T @ A.T)
    rest = emb.cut(SURF)
    assert moved.n_pieces == rest.n_pieces
    np.testing.assert_allclose(sorted(map(float, exact_piece_volumes(moved))),
                               sorted(map(float, exact_piece_volumes(rest))), rtol=1e-12)
    assert check_invariants(moved) == []


def _world_volume_above(emb, x, level):
    """Independent check: clip every deformed (world) tetrahedron by y = level, in floats."""
    vols = np.zeros(emb.n_pieces)
    for k in range(emb.n_elements):
        rest = emb.mesh.p.T[emb.copy_nodes[k]]
        cur = x[emb.copy_nodes[k]]
        J = np.linalg.det(np.column_stack([cur[i] - cur[0] for i in (1, 2, 3)])) / np.linalg.det(
            np.column_stack([rest[i] - rest[0] for i in (1, 2, 3)]))
        vols[emb.pieces[k]] += emb.material_volume[k] * J
    return vols


def test_non_affine_deformation_then_cut():
    emb = cutfem.EmbeddedMesh(MESH)
    X = emb.mesh.p.T
    x = X + np.column_stack([0 * X[:, 0], 0.15 * np.sin(np.pi * X[:, 0]), 0.1 * X[:, 0] ** 2])
    level = 0.55
    cut = emb.cut(square(1, level, -1, 3), positions=x)
    assert check_invariants(cut) == []
    assert cut.n_pieces == 2
    xc = cut.transfer(x)
    # world volume of each piece from the embedding equals the world-space clip of the mesh
    world = _world_volume_above(cut, xc, level)
    total = sum(abs(np.linalg.det(np.column_stack([x[t[i]] - x[t[0]] for i in (1, 2, 3)]))) / 6
                for t in MESH.t.T)
    above = 0.0
    for t in MESH.t.T:
        above += _clip_volume_above(x[t], level)
    assert sorted(world) == pytest.approx(sorted([total - above, above]), rel=1e-10)


def _one_vertex_volume(P, d, i):
    """Volume of the corner of tetrahedron P cut off around vertex i (d_i > 0 >= others)."""
    V = abs(np.linalg.det((P[1:] - P[0]).T)) / 6
    return V * d[i] ** 3 / np.prod([d[i] - d[j] for j in range(4) if j != i])


def _clip_volume_above(P, level):
    """Volume of the part of tetrahedron P (4x3) with y > level, computed in floats from
    closed forms and a prism split (independent of the cutting code)."""
    d = P[:, 1] - level
    up = np.flatnonzero(d > 0)
    V = abs(np.linalg.det((P[1:] - P[0]).T)) / 6
    if len(up) == 0:
        return 0.0
    if len(up) == 4:
        return V
    if len(up) == 1:
        return _one_vertex_volume(P, d, up[0])
    if len(up) == 3:
        down = [i for i in range(4) if i not in up][0]
        return V - _one_vertex_volume(P, -d, down)
    i, j = up
    k, m = [q for q in range(4) if q not in up]

    def cut(a, b):
        return P[a] + d[a] / (d[a] - d[b]) * (P[b] - P[a])

    a0, a1, a2 = P[i], cut(i, k), cut(i, m)        # the prism (a0 a1 a2)-(b0 b1 b2)
    b0, b1, b2 = P[j], cut(j, k), cut(j, m)

    def tet(p, q, r, s):
        return abs(np.linalg.det(np.column_stack([q - p, r - p, s - p]))) / 6

    return tet(a0, a1, a2, b0) + tet(a1, a2, b0, b1) + tet(a2, b0, b1, b2)


def test_fig2_one_tetrahedron_into_over_a_thousand_pieces():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    rng = np.random.default_rng(7)
    tris = []
    for k in range(50):
        c = rng.dirichlet([1, 1, 1, 1]) @ p
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        u = np.cross(n, [1, 0, 0] if abs(n[0]) < 0.9 else [0, 1, 0])
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        r = 3.0 if k < 24 else 0.3           # 24 slice through, 26 only partly
        tris.append([c + r * u, c + r * (-0.5 * u + 0.87 * v), c + r * (-0.5 * u - 0.87 * v)])
    emb = cutfem.EmbeddedMesh((p, [[0, 1, 2, 3]])).cut((np.vstack(tris),
                                                        np.arange(150).reshape(-1, 3)))
    assert emb.n_pieces > 1000
    assert sum(exact_piece_volumes(emb)) == Fraction(1, 6)
    st = emb.state(0)
    faces = [emb.topology.face_key(0, i) for i in range(4)]
    interior = [c for c in range(st.n_cells)
                if not any(f in pc.facets for pc in st.cell_pieces(c) for f in faces)]
    assert len(interior) > 100                 # many pieces wholly inside the tetrahedron


def test_fig3_progressive_cuts_with_deformation():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    emb = cutfem.EmbeddedMesh((p, [[0, 1, 2, 3]]))
    x = emb.mesh.p.T.copy()
    cuts = [np.array([[0.3, -1, -1], [0.3, 3, -1], [0.3, -1, 3]]),
            np.array([[-1, 0.25, -1], [3, 0.25, -1], [-1, 0.25, 3]]),
            np.array([[-1, -1, 0.2], [3, -1, 0.2], [-1, 3, 0.2]])]
    for k, tri in enumerate(cuts):
        emb2 = emb.cut((tri, [[0, 1, 2]]), positions=x)
        assert emb2.n_pieces == 2 ** (k + 1)
        assert check_invariants(emb2) == []
        x = emb2.transfer(x)
        # deform between cuts: every piece moves on its own, plus a non-affine wobble
        node_piece = np.empty(emb2.n_nodes, dtype=np.int64)
        node_piece[emb2.copy_nodes.ravel()] = np.repeat(emb2.pieces, 4)
        x = x + 0.01 * node_piece[:, None] * np.array([1.0, 0.5, 0.25])
        x = x + 0.01 * np.sin(3 * x[:, [1, 2, 0]])
        emb = emb2
    assert sum(exact_piece_volumes(emb)) == Fraction(1, 6)


def torus(R=0.25, r=0.1, nu=48, nv=24, c=(0.5, 0.5, 0.5)):
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    U, V = np.meshgrid(u, v, indexing="ij")
    pts = np.column_stack([((R + r * np.cos(V)) * np.cos(U)).ravel(),
                           ((R + r * np.cos(V)) * np.sin(U)).ravel(), (r * np.sin(V)).ravel()]) + c
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b = idx, np.roll(idx, -1, axis=0)
    cc, d = np.roll(b, -1, axis=1), np.roll(a, -1, axis=1)
    tris = np.vstack([np.column_stack([a.ravel(), b.ravel(), cc.ravel()]),
                      np.column_stack([a.ravel(), cc.ravel(), d.ravel()])])
    return pts, tris


def enclosed_volume_exact(pts, tris):
    from cutfem.geometry.exact import homogeneous_from_floats
    from cutfem.geometry.polyhedron import signed_tet_volume

    h = [homogeneous_from_floats(q) for q in pts]
    o = (0, 0, 0, 1)
    return sum((signed_tet_volume(o, h[a], h[b], h[c]) for a, b, c in tris), Fraction(0))


@pytest.mark.parametrize("nu,nv", [
    (24, 12),
    pytest.param(48, 24, marks=pytest.mark.slow),      # 2304 triangles, a few minutes
])
def test_carve_torus_into_bcc_and_cut_again(nu, nv):
    pts, tris = torus(nu=nu, nv=nv)
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (3, 3, 3), "bcc")).carve((pts, tris))
    assert emb.n_pieces == 1
    vol = sum((emb.material_volume_exact(k) for k in range(emb.n_elements)), Fraction(0))
    assert vol == enclosed_volume_exact(pts, tris)
    a = pts[tris]
    area = np.linalg.norm(np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0]), axis=1).sum() / 2
    assert emb.material_surface().area() == pytest.approx(area, rel=1e-12)
    assert check_invariants(emb) == []
    again = emb.cut(square(0, 0.5, -1, 3))        # through the ring: two half rings
    assert again.n_pieces == 2
    assert check_invariants(again) == []


def test_carve_surface_shipped_with_pyvista():
    import pyvista as pv
    from pyvista import examples

    sphere = pv.read(examples.spherefile).triangulate().clean()
    radius = np.abs(sphere.points).max()
    sphere.points = sphere.points * (0.45 / radius) + 0.5   # inside the unit box
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (2, 2, 2), "bcc")).carve(sphere)
    pts = np.asarray(sphere.points, float)
    tris = np.asarray(sphere.faces).reshape(-1, 4)[:, 1:]
    vol = sum((emb.material_volume_exact(k) for k in range(emb.n_elements)), Fraction(0))
    assert vol == abs(enclosed_volume_exact(pts, tris))
    assert check_invariants(emb) == []


def test_bad_surfaces_raise_and_leave_state_usable():
    emb = cutfem.EmbeddedMesh(MESH).cut(square(0, 0.375))
    p, t = octahedron([0.5, 0.5, 0.5], 0.25)
    with pytest.raises(cutfem.SurfaceError, match="not closed"):
        emb.carve((p, t[:-1]))
    bad = p.copy()
    bad[2, 1] = np.nan
    with pytest.raises(cutfem.SurfaceError, match="point 2 has a non-finite"):
        emb.cut((bad, t))
    with pytest.raises(cutfem.SurfaceError, match="no triangles"):
        emb.cut((p, np.zeros((0, 3), int)))
    assert emb.n_pieces == 2 and check_invariants(emb) == []
    assert emb.cut(square(1, 0.625)).n_pieces == 4


def test_transfer_keeps_an_affine_field():
    emb = cutfem.EmbeddedMesh(MESH)
    A = np.array([[0.1, 0.2, 0.0], [0.0, -0.1, 0.3], [0.2, 0.0, 0.1]])
    u = emb.mesh.p.T @ A.T
    cut = emb.cut(SURF)
    np.testing.assert_array_equal(cut.transfer(u), cut.mesh.p.T @ A.T)
    assert np.all(cut.element_parent == emb.element_parent[cut.copy_origin])


def test_save_load_cut_again(tmp_path):
    first = cutfem.EmbeddedMesh(MESH).cut((SURF[0], SURF[1][:2]))
    first.save_state(tmp_path / "state.json.gz")
    loaded = cutfem.EmbeddedMesh.load_state(tmp_path / "state.json.gz")
    rest = (SURF[0], SURF[1][2:])
    assert summary(loaded.cut(rest)) == summary(first.cut(rest))
    np.testing.assert_array_equal(loaded.copy_nodes, first.copy_nodes)
    (tmp_path / "bad.json.gz").write_bytes(b"not gzip")
    with pytest.raises(cutfem.CutfemError, match="not a cutfem state"):
        cutfem.EmbeddedMesh.load_state(tmp_path / "bad.json.gz")
