"""Clamped-clamped beam cut through at mid-span under self-weight (REFERENCES 2.1 a).

Beam B (nu = 0), both ends clamped, gravity as a body force giving q = 1 N/mm, one transverse
cut at x = L/2 through the middle of a cell layer. Each half is a cantilever of length L/2:
mean deflection of each cut face ``q (L/2)^4 / (8 E I) + q (L/2)^2 / (2 k G A)`` = 0.02764 mm
(k = 5/6; the Timoshenko formula is accurate to ~2e-5 for the self-weighted cantilever, FE-check
in REFERENCES 1.1). The measured value is the mean of both faces; the difference between the
two faces (symmetry) is recorded too.
"""

from __future__ import annotations

from . import _common as c
from ._common import G0, K_SHEAR, A, B, E, H, I, L

NAME = "cut_midspan"
TITLE = "Clamped-clamped beam cut at mid-span, self-weight (two cantilevers)"
SECTION = "2.1"
QUANTITY = "mean deflection of the cut faces [mm]"
Q = 1.0
REFERENCE = Q * (L / 2) ** 4 / (8 * E * I) + Q * (L / 2) ** 2 / (2 * K_SHEAR * G0 * A)
REFERENCE_LABEL = "q(L/2)^4/(8EI) + q(L/2)^2/(2kGA), k = 5/6"
TOL = {(1, "fragment"): 1e-2, (2, "fragment"): 1e-3}
QUICK_TOL = {(1, "fragment"): 2e-2, (2, "fragment"): 1e-3}   # coarser quick (CI) sequence
REQUIRED = [(1, "fragment"), (2, "fragment")]   # element integration: reported, not required
ERROR_FLOOR = 5e-5
EXPECTED_RATE = {1: {"fragment": 2.0, "element": 1.0}, 2: {"fragment": 2.7, "element": 1.0}}
RATE_CHECKED = {(1, "fragment"): True}
RATE_NOTE = ("as the clamped cantilever: P1 h^2; P2 h^2.7 (clamped corner, nu = 0) and soon "
             "at the 5e-5 accuracy of the formula (not checked); element integration counts the "
             "cut cell layer twice (an O(h) stiffening, rate ~1, not checked)")


def levels(order: int, quick: bool) -> list[int]:
    if order == 1:
        return [4, 8, 16] if quick else [4, 8, 16, 24]
    return [1, 2, 4] if quick else [1, 2, 4, 8]


def run(level_sizes, order, integration, quick):
    plane = {"plane": {"point": [L / 2, 0, 0], "normal": [1, 0, 0], "tol": 1e-9}}

    def load(pb):
        pb.add_dirichlet("x+")                 # clamped at both ends
        pb.add_gravity((0.0, -1.0, 0.0))

    def tips(pb, u):
        left = -pb.surface_average(u, plane, 1, normal=(1, 0, 0))
        right = -pb.surface_average(u, plane, 1, normal=(-1, 0, 0))
        return 0.5 * (left + right), {"left": left, "right": right}

    return c.clamped_beam_study(
        NAME, REFERENCE, level_sizes, order, integration,
        cells=lambda ny: (10 * ny + 1, ny, 1),
        cut=c.rect(0, L / 2, (-5.0, -5.0), (H + 5.0, B + 5.0)),
        material=c.linear_material(density=Q / (B * H)), load=load, measure=tips)
