"""Large-deflection cantilever under a dead tip load: the elastica (REFERENCES 3.2).

Neo-Hookean, nu = 0, L = 50, h = b = 1 (L/h = 50), E = 1000, alpha = P L^2/(E I) = 1, dead
uniform traction ``-P/(b h) e_y`` on x = L applied in 5 load steps; maximum bending strain
alpha h/(2L) = 1 %. Reference (Bisshopp-Drucker / Mattiasson, REFERENCES table):
v_tip/L = 0.30172, (L - x_tip)/L = 0.05643. The 3D continuum differs from the inextensible,
unshearable elastica by ~1e-3 (shear Phi = 2.4e-4, finite-strain effects), which is the floor
of the measured error.
"""

from __future__ import annotations

from . import _common as c

NAME = "elastica"
TITLE = "Elastica: Neo-Hookean cantilever, dead tip load (alpha = 1)"
SECTION = "3.2"
QUANTITY = "v_tip / L (mean over the end face)"
LX, HY, BZ, EE, ALPHA = 50.0, 1.0, 1.0, 1000.0, 1.0
II = BZ * HY**3 / 12
PLOAD = ALPHA * EE * II / LX**2
REFERENCE = 0.30172
SHORTENING = 0.05643
REFERENCE_LABEL = "Bisshopp-Drucker: v/L = 0.30172, (L - x)/L = 0.05643 (alpha = 1)"
TOL = {2: 1.5e-2}
REQUIRED = [(2, "element"), (2, "fragment")]   # P1 locks at L/h = 50: reported only
ERROR_FLOOR = 2e-3
EXPECTED_RATE = {1: 2.0, 2: 2.7}
RATE_CHECKED = {}
RATE_NOTE = ("smooth (clamped corners regular for nu = 0): P1 h^2 but deep in the locking "
             "regime at L/h = 50; P2 reaches the ~1e-3 model difference continuum vs elastica at "
             "once, so rates are shown but not checked")


def levels(order: int, quick: bool) -> list[int]:
    if order == 1:
        return [2, 4] if quick else [2, 4, 6]
    return [1, 2] if quick else [1, 2, 3]


def run(level_sizes, order, integration, quick):
    out, pb, res = [], None, None
    mat = c.make_material("neo-hookean", E=EE, nu=0.0)
    for i, ny in enumerate(level_sizes):
        sw = c.Stopwatch()
        cells = (25 * ny, ny, 1)
        emb = c.build((LX, HY, BZ), cells, sw=sw)
        with sw("setup_problem"):
            pb = c.problem(emb, mat, order, integration)
            pb.add_dirichlet("x-")
            pb.add_traction("x+", (0.0, -PLOAD / (BZ * HY), 0.0))
        res, nn, kk = c.solve(pb, sw, load_steps=5, rtol=1e-7)
        v = c.tip_deflection(pb, res.u) / LX
        s = -pb.surface_average(res.u, "x+", component=0) / LX
        out.append(c.level(i, cells, HY / ny, pb, v, c.rel_error(v, REFERENCE), sw, nn, kk,
                           shortening=s, shortening_error=c.rel_error(s, SHORTENING)))
    return c.result(NAME, order, integration, out, pb, res.u)
