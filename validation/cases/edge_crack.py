"""Edge-cracked cantilever under a pure end moment: rotational-spring compliance (REFERENCES 2.2).

Beam B (nu = 0), crack of depth a = 8 mm (alpha = 0.4) at x_c = 100 mm on the tension face
(y = 0 for the end moment of :mod:`pure_bending`, which bends the beam upwards). The crack front
y = a lies on a node plane (cells through the depth a multiple of 5), so the virtual-node cut
represents the crack length exactly (REFERENCES 5, pitfall 8); the crack plane x = x_c crosses
the middle of a cell layer. Reference: FE-check 1.02059 mm; the spring model
``ML^2/(2EI) + M c (L - x_c)``, ``c = 6 pi h Phi(0.4) / (E I)``, gives 1.02054.
The crack tip singularity limits every variant to O(h) in this functional (uniform meshes).
"""

from __future__ import annotations

import math

from . import _common as c
from ._common import M_END, B, E, H, I, L

NAME = "edge_crack"
TITLE = "Edge-cracked cantilever (a/h = 0.4), pure moment"
SECTION = "2.2"
QUANTITY = "mean tip deflection u_y over x = L [mm]"
A_CRACK, X_CRACK, PHI = 8.0, 100.0, 0.1011
REFERENCE = 1.02059
SPRING = M_END * L**2 / (2 * E * I) + M_END * (6 * math.pi * H * PHI / (E * I)) * (L - X_CRACK)
REFERENCE_LABEL = f"FE-check 1.02059 (spring model c = 6 pi h Phi/(EI): {SPRING:.5f})"
TOL = {(1, "fragment"): 6e-2, (2, "fragment"): 3e-2}
QUICK_TOL = {(1, "fragment"): 0.2, (2, "fragment"): 5e-2}   # coarser quick (CI) sequence
REQUIRED = [(1, "fragment"), (2, "fragment")]   # element integration: reported, not required
EXPECTED_RATE = {1: 1.0, 2: 1.0}
# the crack tip makes the solution singular: the 0.3 rule is for smooth solutions only,
# so the rate is reported against the asymptotic h^1, not checked
RATE_CHECKED = {}
RATE_NOTE = ("crack-tip r^1/2 singularity: energy h^1/2, functional h^1 for P1 and P2 on "
             "uniform meshes (graded meshes would restore optimal rates)")


def levels(order: int, quick: bool) -> list[int]:
    if order == 1:
        return [5, 10] if quick else [5, 10, 20, 40]
    return [5, 10] if quick else [5, 10, 15, 20]


SIZE = (L, H, B)
CUT = c.rect(0, X_CRACK, (-5.0, -5.0), (A_CRACK, B + 5.0))
#: the work of the end moment on the exact solution, ``M theta``: the end rotation of the intact
#: beam plus the crack's ``M c``, with ``c`` taken from the FE-check deflection (for the exact
#: energy-norm error; the linear end traction is work-conjugate to the rotation)
CRACK_SPRING = (REFERENCE - M_END * L**2 / (2 * E * I)) / (M_END * (L - X_CRACK))
WORK_REFERENCE = M_END**2 * (L / (E * I) + CRACK_SPRING)


def cells(ny: int) -> tuple[int, int, int]:
    return (5 * ny + 1 + (5 * ny) % 2, ny, 1)                # odd: x_c mid-cell


def load(pb):
    t, grad = c.end_moment_traction()
    pb.add_traction("x+", t, gradient=grad)


def deflection(pb, u):
    return -c.tip_deflection(pb, u)


def run(level_sizes, order, integration, quick):
    return c.clamped_beam_study(
        NAME, REFERENCE, level_sizes, order, integration, cells=cells, cut=CUT, load=load,
        measure=deflection)
