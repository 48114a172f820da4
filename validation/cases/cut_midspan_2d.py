"""The clamped-clamped beam cut at mid-span of :mod:`cut_midspan` as a plane-stress plate
(REFERENCES 2.1a): self-weight q = 1 N/mm, a cut x = L/2 through the middle of a cell layer,
two cantilevers of length L/2: q (L/2)^4 / (8 E I) + q (L/2)^2 / (2 k G A) = 0.02764 mm, the mean
of both cut faces' deflections.
"""

from __future__ import annotations

from . import _common as c
from . import _common2d as c2
from . import cut_midspan as twin
from ._common import B, H, L
from .cut_midspan import Q

NAME = "cut_midspan_2d"
TITLE = "2D: clamped-clamped beam cut at mid-span, self-weight"

#: The 3D case's reference, tolerances, rates and refinement sequence.
__getattr__ = c2.from_twin(__name__, twin)


def run(level_sizes, order, integration, quick):
    plane = {"plane": {"point": [L / 2, 0], "normal": [1, 0], "tol": 1e-9}}

    def load(pb):
        pb.add_dirichlet("x+")
        pb.add_gravity((0.0, -1.0))

    def tips(pb, u):
        left = -pb.surface_average(u, plane, 1, normal=(1, 0))
        right = -pb.surface_average(u, plane, 1, normal=(-1, 0))
        return 0.5 * (left + right), {"left": left, "right": right}

    return c2.clamped_plate_study(
        NAME, twin.REFERENCE, level_sizes, order, integration, cells=lambda ny: (10 * ny + 1, ny),
        cut=c2.segment((L / 2, -5.0), (L / 2, H + 5.0)),
        material=c.linear_material(density=Q / (B * H)), load=load, measure=tips)
