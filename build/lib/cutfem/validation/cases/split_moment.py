"""Neutral-plane split under the linear end traction of the intact beam (REFERENCES 2.3 b).

Same split beam as :mod:`split_shear`, loaded by ``t_x = M (h/2 - y)/I``: the cut is
traction-free in the intact solution, so the tip deflection stays ``M L^2 / (2 E I)`` and the
(quadratic) field is reproduced by P2 with fragment integration to round-off.
"""

from __future__ import annotations

from . import _common as c
from ._common import M_END, B, E, H, I, L

NAME = "split_moment"
TITLE = "Neutral-plane split, pure moment (unchanged deflection)"
SECTION = "2.3b"
QUANTITY = "mean tip deflection u_y over x = L [mm]"
REFERENCE = M_END * L**2 / (2 * E * I)
REFERENCE_LABEL = "ML^2/(2EI), unchanged by the split"
TOL = {(1, "fragment"): 2e-2, (2, "fragment"): 1e-8}
QUICK_TOL = {(1, "fragment"): 5e-2, (2, "fragment"): 1e-8}   # coarser quick (CI) sequence
REQUIRED = [(1, "fragment"), (2, "fragment")]   # element integration: reported, not required
EXPECTED_RATE = {1: {"fragment": 2.0, "element": 1.0}, 2: {"fragment": "exact", "element": 1.0}}
RATE_CHECKED = {(1, "fragment"): True}
RATE_NOTE = "smooth: P1 h^2, P2 exact (fragment); element integration O(h) (not checked)"


def levels(order: int, quick: bool) -> list[int]:
    if order == 1:
        return [5, 9, 17] if quick else [5, 9, 17, 33]
    return [1, 3, 5] if quick else [1, 3, 5, 7]


def run(level_sizes, order, integration, quick):
    t, grad = c.end_moment_traction()
    return c.clamped_beam_study(
        NAME, REFERENCE, level_sizes, order, integration, cells=lambda ny: (10 * ny, ny, 1),
        cut=c.rect(1, H / 2, (-5.0, -5.0), (L + 5.0, B + 5.0)), min_fraction=0.0,
        load=lambda pb: pb.add_traction("x+", t, gradient=grad),
        measure=lambda pb, u: -c.tip_deflection(pb, u))
