"""A circular hole in a plate under uniaxial tension: the stress concentration (Kirsch).

Reference. Kirsch (1898): around a hole of radius R in an infinite plate under tension sigma
along x the stress field is known in closed form; the hoop stress at the edge of the hole,
across the load, is 3 sigma. The model is a quarter of that infinite plate: a 10 R x 10 R square
(symmetry on x = 0 and y = 0) with Kirsch's own tractions applied on its outer edges x = 10 R
and y = 10 R, so its exact solution is Kirsch's field and the finite size does not enter (a
plate 20 R wide under uniform tension would differ by a few per cent here). The tractions are
applied as point loads at the Gauss points of the boundary segments (the same load vector as
a traction; the library's tractions are affine in x).

Measured: the mean of sigma_xx over the material within R/4 of the top of the hole, (0, R),
against the mean of Kirsch's field over the same points (the same region: like is compared
with like; 2.377 sigma for the exact region), and, in the table, the stress concentration at
the top of the hole against 3, from the hoop strain of the hole's edge: on the traction-free
edge of a plane-stress plate sigma_tt = E eps_tt = E (u_r + du_t/dtheta) / R, with u_t odd in
theta about the top, so the symmetric difference over +-0.05 rad of the displacements (which
converge pointwise where stresses in small cut copies do not) is second-order accurate. The
stress of the discrete field at the point itself is weakly controlled in a small cut copy (its
material constrains its polynomial over a sliver only) and is listed too.

Model. The hole carved by a closed polyline (an outer rectangle around the mesh and a 720-gon
of radius R with an edge centred on the y axis). Steel in SI units (E = 210 GPa, nu = 0.3,
R = 10 mm, sigma = 100 MPa), plane stress.
"""

from __future__ import annotations

import numpy as np

from cutfem.fem import make_material

from ..runner import Stopwatch, rel_error
from . import _common as c
from . import _common2d as c2

NAME = "kirsch_2d"
TITLE = "2D: circular hole in a wide plate under tension (Kirsch)"
SECTION = "Kirsch 1898"
QUANTITY = "mean sigma_xx / sigma within R/4 of (0, R)"
R, SIGMA, E_STEEL, NU = 0.01, 1.0e8, 210e9, 0.3
KT = 3.0
#: shown in the report beside the measured quantity: the stress concentration of the hole's
#: edge from its hoop strain, and its error against Kirsch's 3
REPORTED = {"kt": "K_t (hoop, edge of the hole)", "kt_error": "K_t rel. error vs 3"}
RHO = R / 4
N_HOLE = 720
TOL = {(1, "fragment"): 3e-2, (2, "fragment"): 1e-2}
QUICK_TOL = {(1, "fragment"): 0.1, (2, "fragment"): 3e-2}
REQUIRED = [(1, "fragment"), (2, "fragment")]   # element integration: reported, not required
ERROR_FLOOR = 1e-6
EXPECTED_RATE = {1: 1.0, 2: 2.0}
RATE_CHECKED = {}
RATE_NOTE = ("a local mean of the stress next to the carved boundary (the 720-gon makes the "
             "hole's geometry exact to 1e-5): O(h^p) expected, shown, not checked")


def kirsch(x: np.ndarray) -> np.ndarray:
    """``(sigma_xx, sigma_yy, sigma_xy) / sigma`` of Kirsch's infinite-plate field at points
    (n, 2), shape (n, 3)."""
    r = np.linalg.norm(x, axis=1)
    th = np.arctan2(x[:, 1], x[:, 0])
    a2, a4 = (R / r) ** 2, (R / r) ** 4
    c2t, s2t = np.cos(2 * th), np.sin(2 * th)
    srr = 0.5 * (1 - a2) + 0.5 * (1 - 4 * a2 + 3 * a4) * c2t
    stt = 0.5 * (1 + a2) - 0.5 * (1 + 3 * a4) * c2t
    srt = -0.5 * (1 + 2 * a2 - 3 * a4) * s2t
    c, s = np.cos(th), np.sin(th)
    return np.column_stack([srr * c * c + stt * s * s - 2 * srt * s * c,
                            srr * s * s + stt * c * c + 2 * srt * s * c,
                            (srr - stt) * s * c + srt * (c * c - s * s)])


def kirsch_sxx(x: np.ndarray) -> np.ndarray:
    """sigma_xx / sigma of Kirsch's field."""
    return kirsch(x)[:, 0]


def _half_disc_mean(n: int = 400) -> float:
    """Kirsch's mean over the exact region {r >= R, |x - (0, R)| <= R/4} (polar midpoints)."""
    rho = (np.arange(n) + 0.5) / n * RHO
    phi = (np.arange(4 * n) + 0.5) / (4 * n) * 2 * np.pi
    P, F = np.meshgrid(rho, phi, indexing="ij")
    x = np.column_stack([(P * np.cos(F)).ravel(), (R + P * np.sin(F)).ravel()])
    w = P.ravel()
    keep = np.linalg.norm(x, axis=1) >= R
    return float(np.dot(w[keep], kirsch_sxx(x[keep])) / w[keep].sum())


REFERENCE = _half_disc_mean()
REFERENCE_LABEL = (f"Kirsch's field (exact for this model), mean over the same region "
                   f"({REFERENCE:.3f} for the exact region); K_t = 3")


def levels(order: int, quick: bool) -> list[int]:
    """Cells along each side of the quarter plate (10 R): h = 10 R / n."""
    if order == 1:
        return [20, 40] if quick else [20, 40, 80, 160]
    return [20, 40] if quick else [20, 40, 80]


def outline() -> tuple[np.ndarray, np.ndarray]:
    """Outer rectangle (counter-clockwise) around the quarter mesh and the hole (clockwise),
    one closed soup; the hole's top edge is centred on the y axis."""
    outer = np.array([[-R, -R], [11 * R, -R], [11 * R, 11 * R], [-R, 11 * R]])
    t = np.pi / 2 + np.pi / N_HOLE - 2 * np.pi * np.arange(N_HOLE) / N_HOLE   # clockwise
    hole = np.column_stack([R * np.cos(t), R * np.sin(t)])
    n = len(outer)
    segs = [[k, (k + 1) % n] for k in range(n)]
    segs += [[n + k, n + (k + 1) % N_HOLE] for k in range(N_HOLE)]
    return np.vstack([outer, hole]), np.array(segs)


def _kirsch_tractions(pb) -> None:
    """Kirsch's tractions on the outer edges x = 10 R (normal x) and y = 10 R (normal y), as
    point loads at 4 Gauss points of every boundary segment there."""
    from cutfem.fem.quadrature import segment_rule

    b = pb.surface
    pts = b.points[b.segments]                                         # (m, 2, 2)
    s, w = segment_rule(7)
    for axis in (0, 1):
        on = np.all(np.isclose(pts[:, :, axis], 10 * R), axis=1)
        a, e = pts[on, 0], pts[on, 1]
        x = (a[:, None] + s[None, :, None] * (e - a)[:, None]).reshape(-1, 2)
        length = np.linalg.norm(e - a, axis=1)
        wq = (length[:, None] * w[None, :]).ravel() * pb.thickness
        st = kirsch(x) * SIGMA
        t = st[:, [0, 2]] if axis == 0 else st[:, [2, 1]]             # sigma n, n = e_axis
        pb.add_point_load(x, t * wq[:, None])


def hoop_concentration(pb, u: np.ndarray, dphi: float = 0.05) -> float:
    """K_t from the hoop strain of the hole's edge at the top (see the module notes)."""
    a = np.pi / 2 + np.pi / N_HOLE       # the vertex angles of the 720-gon: edge radius
    r_edge = R * np.cos(np.pi / N_HOLE)
    angles = np.array([np.pi / 2, np.pi / 2 - dphi])
    # points on the polygon's edges at those angles (between vertices, radius r(angle))
    k = np.floor((a - angles) / (2 * np.pi / N_HOLE))
    mid = a - (k + 0.5) * 2 * np.pi / N_HOLE
    rad = r_edge / np.cos(angles - mid) * (1 + 1e-9)      # just inside the material
    pts = np.column_stack([rad * np.cos(angles), rad * np.sin(angles)])
    d = (pb.disc.point_operator(*pb.emb.locate(pts)) @ u).reshape(-1, 2)
    er = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    et = np.column_stack([-er[:, 1], er[:, 0]])
    ur, ut = np.sum(d * er, axis=1), np.sum(d * et, axis=1)
    eps = (ur[0] + (0.0 - ut[1]) / dphi) / R      # u_t(pi/2) = 0, odd: symmetric difference
    return float(pb.material.E * eps / SIGMA)


def run(level_sizes, order, integration, quick):
    out, pb, res = [], None, None
    carve = outline()
    top = (0.0, R * np.cos(np.pi / N_HOLE))
    for i, n in enumerate(level_sizes):
        sw = Stopwatch()
        cells = (n, n)
        emb = c2.build2d((10 * R, 10 * R), cells, sw=sw, carve=carve)
        with sw("setup_problem"):
            pb = c2.plate_problem(emb, order, integration,
                                  make_material("linear", E=E_STEEL, nu=NU), thickness=1.0)
            pb.add_dirichlet("x-", components=(0,))
            pb.add_dirichlet("y-", components=(1,))
            _kirsch_tractions(pb)
        res, nn, kk = c.solve(pb, sw)
        mean, ref = c2.stress_average(pb, res.u, (0.0, R), RHO, lambda x: SIGMA * kirsch_sxx(x))
        point = float(c2.stress_at(pb, res.u, top)[0, 0]) / SIGMA
        kt = hoop_concentration(pb, res.u)
        out.append(c.level(i, cells, 10 * R / n, pb, mean / SIGMA, rel_error(mean, ref), sw,
                           nn, kk, reference=ref / SIGMA, kt=kt, kt_error=rel_error(kt, KT),
                           point_stress=point))
    return c.result(NAME, order, integration, out, pb, res.u)
