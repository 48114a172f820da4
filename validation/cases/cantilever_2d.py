"""The intact cantilever of :mod:`cantilever` as a plane-stress plate (REFERENCES 1.1, nu = 0).

Beam B in its plane (thickness b = 10 mm), clamped edge x = 0, uniform end shear on x = L,
mean tip deflection over the end edge. With nu = 0 the 3D reference holds unchanged:
Timoshenko-Cowper 0.574857 mm, 1e-5 below the converged 3D value.
"""

from __future__ import annotations

from . import _common2d as c2
from . import cantilever as twin
from ._common import P_TIP, B, H

NAME = "cantilever_2d"
TITLE = "2D: intact cantilever, end shear (plane stress)"

#: The 3D case's reference, tolerances, rates and refinement sequence.
__getattr__ = c2.from_twin(__name__, twin)


def run(level_sizes, order, integration, quick):
    return c2.clamped_plate_study(
        NAME, twin.REFERENCE, level_sizes, order, integration, cells=lambda ny: (10 * ny, ny),
        load=lambda pb: pb.add_traction("x+", (0.0, -P_TIP / (B * H))),
        measure=lambda pb, u: -pb.surface_average(u, "x+", component=1))
