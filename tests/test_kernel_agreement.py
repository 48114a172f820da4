"""The compiled kernel and the pure-Python reference path agree on near-degenerate cuts (issue 15).

The inputs here are cuts within ~1e-19 of tetrahedron faces: a sliver piece between a face and a
cut 6e-19 from it, and a triangle whose edge runs through the sliver at a slope of 3e-18. The
reference path's float filters take every plane as float coefficients scaled by a power of two;
when those coefficients were truncated (not rounded) the small ones lost all their bits, and a
piece 1e-19 wide read as "clearly outside" a prism plane it crosses: the reference path left the
sliver unsplit (7 pieces against the compiled kernel's 10) and, in the free-fall repro below, an
open material surface. Each case runs under ``CUTFEM_KERNEL=check`` (both paths on every
tetrahedron, :class:`~cutfem.cutting.kernels.KernelMismatch` on the first difference) and on
each path alone, where the answers must be equal and every exact invariant must hold.
"""

from __future__ import annotations

import os
import random
from contextlib import contextmanager
from fractions import Fraction
from pathlib import Path

import numpy as np
from conftest import mesh_from_args, soup_of
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import cutfem
from cutfem.cutting.checks import check_invariants, surface_defects
from cutfem.cutting.triangle import float_plane

DATA = Path(__file__).parent / "data"


def answers(emb) -> dict:
    """Everything a user gets from a cut mesh, exactly."""
    surface = emb.material_surface()
    return {"pieces": emb.n_pieces,
            "volumes": [emb.material_volume_exact(k) for k in range(emb.n_elements)],
            "element_parent": emb.element_parent.tolist(), "nodes": emb.copy_nodes.tolist(),
            "node_parent": emb.node_parent.tolist(), "area": surface.area(),
            "surface": surface.triangles.tolist()}


def on_every_path(monkeypatch, make) -> dict:
    """Run ``make`` under check mode (raises on any difference of the refined states), then on
    each path alone; assert a sound mesh with a closed surface on both and return the answers."""
    monkeypatch.setenv("CUTFEM_KERNEL", "check")
    make()
    out = {}
    for name in ("compiled", "reference"):
        monkeypatch.setenv("CUTFEM_KERNEL", name)
        emb = make()
        assert check_invariants(emb) == [], name
        assert all(d["open_edges"] == 0 for d in surface_defects(emb).values()), name
        out[name] = answers(emb)
    assert out["compiled"] == out["reference"]
    return out["compiled"]


# ---------------------------------------------------------------- the minimal case
EPS = 6e-19


def _sliver_edge(y: float) -> float:
    """The line the triangle's first edge runs along: x = 3e-18 y - 1.1e-18 (it crosses the
    sliver 0 <= x <= 6e-19 for y between 0.37 and 0.57)."""
    return 3e-18 * y - 1.1e-18


def sliver_cut():
    """One tetrahedron with the face x = 0, a cut 6e-19 from that face (a sliver piece), then a
    triangle whose edge crosses the sliver (its prism plane over that edge is nearly x = 0 with
    coefficients spread over 60 bits)."""
    tet = np.array([[0, .5, 0], [0, 1, 0], [0, .5, .5], [.5, .5, 0]], float)
    square = (np.array([[EPS, 0, -1], [EPS, 2, -1], [EPS, 2, 2], [EPS, 0, 2]]),
              np.array([[0, 1, 2], [0, 2, 3]]))
    tri = np.array([[_sliver_edge(0.4), 0.4, 0.1], [_sliver_edge(1.2), 1.2, 0.1],
                    [0.3, 0.4, 0.11]])
    emb = cutfem.EmbeddedMesh((tet, np.array([[0, 1, 2, 3]]))).cut(square)
    return emb.cut((tri, np.array([[0, 1, 2]])))


def test_a_triangle_through_a_sliver_at_a_face(monkeypatch):
    got = on_every_path(monkeypatch, sliver_cut)
    # the square cuts off the sliver 0 <= x <= eps (sections: right triangles with legs
    # 1/2 - x); the triangle separates nothing more
    eps = Fraction(EPS)
    sliver = (Fraction(1, 8) - (Fraction(1, 2) - eps) ** 3) / 6
    assert got["pieces"] == 2
    assert sorted(got["volumes"]) == [sliver, Fraction(1, 48) - sliver]
    emb = sliver_cut()
    assert emb.states[0].n_pieces == 10            # the sliver is split by the triangle


def test_float_planes_are_correctly_rounded():
    # the filters' margins are relative to the terms' magnitudes: every coefficient must carry
    # a relative error of at most 2^-53, however far below the largest one it is
    rng = random.Random(5)
    for _ in range(2000):
        big = rng.randint(1, 400)
        plane = tuple(rng.choice((-1, 1)) * rng.getrandbits(rng.randint(1, big)) for _ in range(4))
        if not any(plane):
            continue
        shift = max(0, max(abs(v).bit_length() for v in plane) - 60)
        for v, f in zip(plane, float_plane(plane), strict=True):
            exact = Fraction(v, 1 << shift)
            assert abs(Fraction(f) - exact) <= abs(exact) * Fraction(1, 1 << 53)


# ---------------------------------------------------------------- the original repro
def free_fall_cuts():
    """Two cuts placed against the node positions of a body in free fall (a uniform -0.009 in
    z and rounding noise of ~1e-18 in x and y); the second strip lies within ~1e-18 of the
    mesh face x = 0 (the repro of the issue-19 session: the reference path left 7 unmatched
    material-surface edges and refined tetrahedron 15 into 22 pieces against 24)."""
    d = np.load(DATA / "free_fall_cuts.npz")
    emb = cutfem.EmbeddedMesh(cutfem.box_mesh((1, 1, 1), (4, 4, 4), "6tet"))
    emb = emb.cut((d["pts1"], d["tris1"]), positions=d["x1"])
    return emb.cut((d["pts2"], d["tris2"]), positions=d["x2"])


def test_two_cuts_on_a_body_in_free_fall(monkeypatch):
    got = on_every_path(monkeypatch, free_fall_cuts)
    assert sum(got["volumes"], Fraction(0)) == 1


# ---------------------------------------------------------------- relatives, generated
#: offsets far below the fuzz corpus's (1e-12 to 1e-15): where float coefficients of exact
#: planes through rounded points have entries 60 bits apart
TINY = [0.0, 1e-17, -1e-18, 3e-19, -6e-19, 1e-19, 2.0 ** -62, -(2.0 ** -58)]

grid = st.integers(-1, 5).map(lambda i: i / 4)
tiny = st.sampled_from(TINY)
coord = st.one_of(grid, st.builds(lambda g, e: g + e, grid, tiny),
                  st.floats(-0.2, 1.2, allow_nan=False, width=64))


def near_plane_points(draw, n: int) -> list[tuple]:
    """``n`` points whose coordinate along one axis is one mesh level up to tiny offsets."""
    axis, level = draw(st.integers(0, 2)), draw(grid)
    pts = []
    for _ in range(n):
        p = [draw(coord), draw(coord), draw(coord)]
        p[axis] = level + draw(tiny)
        pts.append(tuple(p))
    return pts


@st.composite
def near_face_triangle(draw):
    """A triangle whose three vertices share one coordinate up to tiny offsets (nearly in, or
    at a tiny angle to, a face, edge or vertex plane of the mesh), or three free points."""
    if draw(st.booleans()):
        return draw(st.tuples(*[st.tuples(coord, coord, coord)] * 3))
    return tuple(near_plane_points(draw, 3))


@st.composite
def near_face_strip(draw):
    """Two triangles sharing an edge (a strip, as a blade or a crack front makes them), their
    four vertices near one face, edge or vertex plane of the mesh (exactly coplanar when the
    offsets are equal)."""
    pts = near_plane_points(draw, 4)
    return [(pts[0], pts[1], pts[2]), (pts[0], pts[2], pts[3])]


def _area_positive(t):
    a, b, c = (np.array(p, float) for p in t)
    return np.linalg.norm(np.cross(b - a, c - a)) > 0


def _strip_positive(tris):
    return all(_area_positive(t) for t in tris)


cut = st.one_of(st.lists(near_face_triangle().filter(_area_positive), min_size=1, max_size=4),
                near_face_strip().filter(_strip_positive))
#: rest, a free fall (uniform shift, rounding noise of 1e-18 on every node) or a small smooth
#: deformation with the same noise
motion = st.sampled_from(["rest", "fall", "smooth"])
N = int(os.environ.get("CUTFEM_AGREEMENT_EXAMPLES", "0"))


def positions(mesh, how: str, seed: int):
    p = mesh.p.T
    if how == "rest":
        return None
    noise = np.random.default_rng(seed).normal(scale=1e-18, size=p.shape)
    if how == "fall":
        return p + np.array([0.0, 0.0, -0.009]) + noise
    return p + 0.01 * np.sin(2 * p[:, [1, 2, 0]]) + noise


@contextmanager
def kernel(name: str):
    """``CUTFEM_KERNEL=name`` for a block (hypothesis runs many examples per test call)."""
    old = os.environ.get("CUTFEM_KERNEL")
    os.environ["CUTFEM_KERNEL"] = name
    try:
        yield
    finally:
        if old is None:
            del os.environ["CUTFEM_KERNEL"]
        else:
            os.environ["CUTFEM_KERNEL"] = old


@settings(max_examples=N or 6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(margs=st.tuples(st.sampled_from(["6tet", "5tet"]), st.integers(1, 2), st.just(0.0),
                       st.just(0)),
       cuts=st.lists(st.tuples(cut, motion), min_size=1, max_size=3),
       seed=st.integers(0, 2 ** 16))
def test_near_degenerate_cuts_agree(margs, cuts, seed):
    emb = cutfem.EmbeddedMesh(mesh_from_args(margs))
    # check mode raises on the first tetrahedron the two paths refine differently
    with kernel("check"):
        for k, (tris, how) in enumerate(cuts):
            x = positions(emb.mesh, how, seed + k)
            if x is not None:
                # the cut is placed against the moved nodes: shifted with them
                tris = [tuple(tuple(np.add(q, x[0] - emb.mesh.p.T[0])) for q in t)
                        for t in tris]
            try:
                emb = emb.cut(soup_of(tris), positions=x)
            except cutfem.SurfaceError as exc:
                # the shift in float made a triangle's vertices collinear: not this input
                assume("zero area" not in str(exc))
                raise
    assert check_invariants(emb) == []
