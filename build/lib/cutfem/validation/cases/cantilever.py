"""Intact cantilever under a uniform end shear traction (REFERENCES 1.1, nu = 0).

Beam B clamped on the whole face x = 0, uniform traction ``t_y = -P / (b h)`` on x = L, mean
tip deflection over the end face (work-conjugate). Reference: Timoshenko with Cowper's
k = 5/6, ``P L^3 / (3 E I) + P L / (k G A)`` = 0.574857 mm, which the REFERENCES FE-check puts
1e-5 below the converged 3D value (0.574863): that is the floor under which errors are
meaningless. With nu = 0 the clamped corners are regular (lambda = 1), P1 converges like h^2 in
this functional; P2 like h^2.7 (next singular exponent 1.352), REFERENCES 5.
"""

from __future__ import annotations

from . import _common as c
from ._common import G0, K_SHEAR, P_TIP, A, B, E, H, I, L

NAME = "cantilever"
TITLE = "Intact cantilever, end shear (Timoshenko-Cowper)"
SECTION = "1.1"
QUANTITY = "mean tip deflection over x = L [mm]"
REFERENCE = P_TIP * L**3 / (3 * E * I) + P_TIP * L / (K_SHEAR * G0 * A)
REFERENCE_LABEL = "PL^3/(3EI) + PL/(kGA), k = 5/6, nu = 0"
TOL = {1: 5e-3, 2: 1e-3}
QUICK_TOL = {1: 2e-2, 2: 1e-3}   # coarser quick (CI) sequence
ERROR_FLOOR = 2e-5          # Timoshenko formula vs converged 3D: 1e-5
EXPECTED_RATE = {1: 2.0, 2: 2.7}
RATE_CHECKED = {(1, "element"): True, (1, "fragment"): True}
RATE_NOTE = ("functional ~ energy^2: P1 h^2; P2 h^2.7 limited by the clamped-corner exponent "
             "1.352 (nu = 0) and quickly below the 1e-5 accuracy of the formula, so the P2 "
             "rate is shown but not checked")


def levels(order: int, quick: bool) -> list[int]:
    """Elements through the depth (ny); nx = 10 ny, one cell across the width."""
    if order == 1:
        return [4, 8, 16] if quick else [4, 8, 16, 32]
    return [1, 2, 4] if quick else [1, 2, 4, 8]


def run(level_sizes, order, integration, quick):
    return c.clamped_beam_study(
        NAME, REFERENCE, level_sizes, order, integration, cells=lambda ny: (10 * ny, ny, 1),
        load=lambda pb: pb.add_traction("x+", (0.0, -P_TIP / (B * H), 0.0)),
        measure=lambda pb, u: c.tip_deflection(pb, u))
