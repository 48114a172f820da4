"""The edge-cracked cantilever of :mod:`edge_crack` as a plane-stress plate (REFERENCES 2.2):
an edge crack of depth a = 8 mm (a/h = 0.4) at x = 100 mm on the tension edge under a pure end
moment, against the rotational-spring compliance of the handbook stress-intensity factor
(Tada, Paris & Irwin; Phi(0.4) = 0.1011): FE-check 1.02059 mm, spring model 1.02054 mm.
"""

from __future__ import annotations

from . import _common2d as c2
from . import edge_crack as twin
from .edge_crack import A_CRACK, X_CRACK

NAME = "edge_crack_2d"
TITLE = "2D: edge-cracked cantilever (a/h = 0.4), pure moment"

#: The 3D case's reference, tolerances, rates and refinement sequence.
__getattr__ = c2.from_twin(__name__, twin)


def run(level_sizes, order, integration, quick):
    t, grad = c2.end_moment_traction_2d()
    return c2.clamped_plate_study(
        NAME, twin.REFERENCE, level_sizes, order, integration,
        cells=lambda ny: (5 * ny + 1 + (5 * ny) % 2, ny),          # odd: x_c mid-cell
        cut=c2.segment((X_CRACK, -5.0), (X_CRACK, A_CRACK)),
        load=lambda pb: pb.add_traction("x+", t, gradient=grad),
        measure=lambda pb, u: pb.surface_average(u, "x+", component=1))
