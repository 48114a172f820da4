"""Cut patch test C0.2: pure bending with oblique longitudinal cuts (REFERENCES 2.0, 2.3b).

Beam B (nu = 0), clamped at x = 0, linear end traction of the intact beam on x = L, cut by two
planes with normals orthogonal to e_x (oblique to the mesh, through the whole length). The cuts
are traction-free in the intact solution, so the tip deflection stays ``M L^2 / (2 E I)``: P2 with
fragment integration reproduces it to round-off, P1 converges like h^2. Element integration
stiffens the cut band (error O(h), rate 1 expected).
"""

from __future__ import annotations

from . import _common as c
from ._common import M_END, E, I, L

NAME = "cut_patch_bending"
TITLE = "Cut patch test C0.2: pure bending, oblique longitudinal cuts"
SECTION = "2.0"
QUANTITY = "mean tip deflection u_y over x = L [mm]"
REFERENCE = M_END * L**2 / (2 * E * I)
REFERENCE_LABEL = "ML^2/(2EI), unchanged by longitudinal cuts"
TOL = {(1, "fragment"): 5e-3, (2, "fragment"): 1e-8}
REQUIRED = [(1, "fragment"), (2, "fragment")]   # element integration: reported, not required
# quick meshes put fewer than 8 P1 elements through a piece's depth: REFERENCES 5,
# pitfall 1 (P1 locks in bending), so quick mode asserts P2 only; P1 is reported
QUICK_REQUIRED = [(2, "fragment")]
EXPECTED_RATE = {1: {"fragment": 2.0, "element": 1.0}, 2: {"fragment": "exact", "element": 1.0}}
RATE_CHECKED = {(1, "fragment"): True}
RATE_NOTE = ("smooth solution: P1 h^2, P2 exact with fragment integration; element integration "
             "double-counts a band of width O(h), so it converges like h (not checked)")


def levels(order: int, quick: bool) -> list[int]:
    if order == 1:
        return [3, 6, 12] if quick else [3, 6, 12, 24, 48, 96]
    return [1, 2, 4] if quick else [1, 2, 4, 8]


def cuts():
    return c.merge(c.plane([L / 2, 7.3, 5.0], [0.0, 1.0, 0.4], 400.0),
                   c.plane([L / 2, 13.1, 5.0], [0.0, 1.0, -0.3], 400.0))


def run(level_sizes, order, integration, quick):
    t, grad = c.end_moment_traction()
    return c.clamped_beam_study(
        NAME, REFERENCE, level_sizes, order, integration, cells=lambda ny: (10 * ny, ny, 1),
        cut=cuts(), min_fraction=0.0,
        load=lambda pb: pb.add_traction("x+", t, gradient=grad),
        measure=lambda pb, u: -c.tip_deflection(pb, u))
