"""Intact cantilever under a pure end moment (REFERENCES 1.5, nu = 0).

Linear end traction ``t_x = M (h/2 - y) / I`` on x = L, clamped face x = 0 (exactly compatible
for nu = 0). Exact field ``u_x = -kappa x (y - h/2)``, ``u_y = kappa x^2 / 2``: quadratic, so P2
must reproduce the mean tip deflection ``M L^2 / (2 E I)`` to round-off; P1 converges like h^2.
(The moment bends the beam upwards: the measured value is the mean of +u_y.)
"""

from __future__ import annotations

from . import _common as c
from ._common import M_END, E, I, L

NAME = "pure_bending"
TITLE = "Intact cantilever, pure end moment (exact quadratic field)"
SECTION = "1.5"
QUANTITY = "mean tip deflection u_y over x = L [mm]"
REFERENCE = M_END * L**2 / (2 * E * I)
REFERENCE_LABEL = "ML^2/(2EI) (exact 3D solution for nu = 0)"
TOL = {1: 5e-3, 2: 1e-8}
QUICK_TOL = {1: 2e-2, 2: 1e-8}   # coarser quick (CI) sequence
EXPECTED_RATE = {1: 2.0, 2: "exact"}
RATE_CHECKED = {(1, "element"): True, (1, "fragment"): True}
RATE_NOTE = "smooth (quadratic) solution: P1 h^2 in the functional, P2 exact"


def levels(order: int, quick: bool) -> list[int]:
    if order == 1:
        return [4, 8, 16] if quick else [4, 8, 16, 32]
    return [1, 2, 4] if quick else [1, 2, 4, 8]


def run(level_sizes, order, integration, quick):
    t, grad = c.end_moment_traction()
    return c.clamped_beam_study(
        NAME, REFERENCE, level_sizes, order, integration, cells=lambda ny: (10 * ny, ny, 1),
        load=lambda pb: pb.add_traction("x+", t, gradient=grad),
        measure=lambda pb, u: -c.tip_deflection(pb, u))
