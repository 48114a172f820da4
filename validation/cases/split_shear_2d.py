"""The neutral-plane split of :mod:`split_shear` as a plane-stress plate (REFERENCES 2.3a).

Beam B in its plane, a cut along y = h/2 over the whole length (a segment through the middle
of a cell layer: an odd number of cells through the depth), end shear shared by the two
halves: 4 P L^3 / (3 E I) + P L / (k G A) = 2.289143 mm.
"""

from __future__ import annotations

from . import _common2d as c2
from . import split_shear as twin
from ._common import P_TIP, B, H, L

NAME = "split_shear_2d"
TITLE = "2D: neutral-plane split, full length, end shear"

#: The 3D case's reference, tolerances, rates and refinement sequence.
__getattr__ = c2.from_twin(__name__, twin)


def run(level_sizes, order, integration, quick):
    return c2.clamped_plate_study(
        NAME, twin.REFERENCE, level_sizes, order, integration, cells=lambda ny: (10 * ny, ny),
        cut=c2.segment((-5.0, H / 2), (L + 5.0, H / 2)),
        load=lambda pb: pb.add_traction("x+", (0.0, -P_TIP / (B * H))),
        measure=lambda pb, u: -pb.surface_average(u, "x+", component=1))
