"""Beam split along the neutral plane over the full length, end shear (REFERENCES 2.3 a).

Beam B (nu = 0), clamped at x = 0, uniform end traction ``t_y = -P/(b h)`` on x = L (shared
equally by the two halves), cut plane y = h/2 through the middle of a cell layer (odd number of
cells through the depth). Each half has I/8, A/2 and carries P/2:
``4 P L^3 / (3 E I) + P L / (k G A)`` = 2.289143 mm, i.e. (4 + Phi)/(1 + Phi) = 3.98211 times the
intact deflection.
"""

from __future__ import annotations

from . import _common as c
from ._common import G0, K_SHEAR, P_TIP, A, B, E, H, I, L

NAME = "split_shear"
TITLE = "Neutral-plane split, full length, end shear"
SECTION = "2.3a"
QUANTITY = "mean tip deflection over x = L [mm]"
REFERENCE = 4 * P_TIP * L**3 / (3 * E * I) + P_TIP * L / (K_SHEAR * G0 * A)
REFERENCE_LABEL = "4PL^3/(3EI) + PL/(kGA) = (4+Phi)/(1+Phi) x intact"
TOL = {(1, "fragment"): 2e-2, (2, "fragment"): 1e-3}
QUICK_TOL = {(1, "fragment"): 5e-2, (2, "fragment"): 1e-3}   # coarser quick (CI) sequence
REQUIRED = [(1, "fragment"), (2, "fragment")]   # element integration: reported, not required
ERROR_FLOOR = 3e-5
EXPECTED_RATE = {1: {"fragment": 2.0, "element": 1.0}, 2: {"fragment": 2.7, "element": 1.0}}
RATE_CHECKED = {(1, "fragment"): True}
RATE_NOTE = ("as the clamped cantilever (new free corners are regular): P1 h^2, P2 h^2.7 "
             "(not checked, reaches the formula's accuracy); element integration stiffens the "
             "cut layer: O(h)")


def levels(order: int, quick: bool) -> list[int]:
    if order == 1:
        return [5, 9, 17] if quick else [5, 9, 17, 33]
    return [1, 3, 5] if quick else [1, 3, 5, 7]


def run(level_sizes, order, integration, quick):
    return c.clamped_beam_study(
        NAME, REFERENCE, level_sizes, order, integration, cells=lambda ny: (10 * ny, ny, 1),
        cut=c.rect(1, H / 2, (-5.0, -5.0), (L + 5.0, B + 5.0)),
        load=lambda pb: pb.add_traction("x+", (0.0, -P_TIP / (B * H), 0.0)),
        measure=lambda pb, u: c.tip_deflection(pb, u))
