"""Double cantilever beam, mode I (REFERENCES 2.3 d).

Block 100 x 20 x 10 mm (two arms of thickness h = 10), nu = 0, clamped at x = 0, mid-plane crack
y = 10 from x = 40 to the end (a = 60; the front x = 40 lies on a node plane, the crack plane in
the middle of a cell layer), opening tractions +-P/(b h) on the arm ends. Compliance from the
difference of the mean u_y of the two loaded faces: ``C = 8 (a + 0.673 h)^3 / (E b h^3)``
(FE-confirmed to 1e-4). Crack-tip singularity: O(h) for all variants.
"""

from __future__ import annotations

from . import _common as c
from ._common import B, E

NAME = "dcb"
TITLE = "Double cantilever beam (a = 60, h = 10), opening load"
SECTION = "2.3d"
QUANTITY = "compliance delta/P [mm/N]"
LX, HA, A_CRACK, P = 100.0, 10.0, 60.0, 100.0
REFERENCE = 8 * (A_CRACK + 0.673 * HA) ** 3 / (E * B * HA**3)
REFERENCE_LABEL = "8(a + 0.673h)^3/(Ebh^3)"
TOL = {(1, "fragment"): 5e-2, (2, "fragment"): 2e-2}
QUICK_TOL = {(1, "fragment"): 0.25, (2, "fragment"): 6e-2}   # coarser quick (CI) sequence
REQUIRED = [(1, "fragment"), (2, "fragment")]   # element integration: reported, not required
EXPECTED_RATE = {1: 1.0, 2: 1.0}
# the crack tip makes the solution singular: the 0.3 rule is for smooth solutions only,
# so the rate is reported against the asymptotic h^1, not checked
RATE_CHECKED = {}
RATE_NOTE = "crack-tip singularity: functional h^1 for P1 and P2 on uniform meshes"


def levels(order: int, quick: bool) -> list[int]:
    if order == 1:
        return [5, 9] if quick else [5, 9, 17, 33]
    return [3, 5] if quick else [3, 5, 9, 13]


SIZE = (LX, 2 * HA, B)
CUT = c.rect(1, HA, (LX - A_CRACK, -5.0), (LX + 5.0, B + 5.0))
UPPER = {"box": {"min": [LX, HA, -1.0], "max": [LX, 2 * HA, B + 1.0]}}
LOWER = {"box": {"min": [LX, 0.0, -1.0], "max": [LX, HA, B + 1.0]}}
#: the work of the load on the exact solution, ``P^2 C`` (for the exact energy-norm error)
WORK_REFERENCE = P**2 * REFERENCE


def cells(ny: int) -> tuple[int, int, int]:
    return (5 * ny, ny, 1)


def load(pb):
    pb.add_traction(UPPER, (0.0, P / (B * HA), 0.0), normal=(1, 0, 0))
    pb.add_traction(LOWER, (0.0, -P / (B * HA), 0.0), normal=(1, 0, 0))


def compliance(pb, u):
    up = pb.surface_average(u, UPPER, 1, normal=(1, 0, 0))
    lo = pb.surface_average(u, LOWER, 1, normal=(1, 0, 0))
    return (up - lo) / P


def run(level_sizes, order, integration, quick):
    return c.clamped_beam_study(
        NAME, REFERENCE, level_sizes, order, integration, cells=cells, cut=CUT, size=SIZE,
        load=load, measure=compliance)
