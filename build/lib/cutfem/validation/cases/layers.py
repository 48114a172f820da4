"""Beam sliced into N = 4 equal layers, end shear (REFERENCES 2.4).

Beam B (nu = 0), clamped at x = 0, uniform end traction on x = L, three full-length cuts at
y = h/4, h/2, 3h/4 (never on a node plane: odd cell counts). Each layer has I/N^3, A/N and
carries P/N: ``N^2 P L^3 / (3 E I) + P L / (k G A)`` = 9.146286 mm (ratio 15.91 to intact).
"""

from __future__ import annotations

from . import _common as c
from ._common import G0, K_SHEAR, P_TIP, A, B, E, H, I, L

NAME = "layers"
TITLE = "Beam sliced into 4 frictionless layers, end shear"
SECTION = "2.4"
N = 4
QUANTITY = "mean tip deflection over x = L [mm]"
REFERENCE = N**2 * P_TIP * L**3 / (3 * E * I) + P_TIP * L / (K_SHEAR * G0 * A)
REFERENCE_LABEL = "N^2 PL^3/(3EI) + PL/(kGA), N = 4"
TOL = {(1, "fragment"): 3e-2, (2, "fragment"): 1e-3}
QUICK_TOL = {(2, "fragment"): 1e-2}
REQUIRED = [(1, "fragment"), (2, "fragment")]   # element integration: reported, not required
# quick meshes put fewer than 8 P1 elements through a piece's depth: REFERENCES 5,
# pitfall 1 (P1 locks in bending), so quick mode asserts P2 only; P1 is reported
QUICK_REQUIRED = [(2, "fragment")]
ERROR_FLOOR = 3e-5
EXPECTED_RATE = {1: {"fragment": 2.0, "element": 1.0}, 2: {"fragment": 2.7, "element": 1.0}}
RATE_CHECKED = {(1, "fragment"): True}
RATE_NOTE = ("as the clamped cantilever: P1 h^2 (pre-asymptotic: each layer is only h/4 "
             "deep, so P1 locks), P2 h^2.7 (not checked); element integration O(h)")


def levels(order: int, quick: bool) -> list[int]:
    if order == 1:
        return [9, 17] if quick else [9, 17, 25, 33, 49, 65]
    return [3, 5] if quick else [3, 5, 7, 9]


def run(level_sizes, order, integration, quick):
    cut = c.merge(*[c.rect(1, k * H / N, (-5.0, -5.0), (L + 5.0, B + 5.0))
                    for k in range(1, N)])
    return c.clamped_beam_study(
        NAME, REFERENCE, level_sizes, order, integration, cells=lambda ny: (5 * ny, ny, 1),
        cut=cut,
        load=lambda pb: pb.add_traction("x+", (0.0, -P_TIP / (B * H), 0.0)),
        measure=lambda pb, u: c.tip_deflection(pb, u))
