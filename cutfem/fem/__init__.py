"""Elasticity on the embedded (virtual-node) mesh: materials, assembly, Newton, AMG, dynamics.

Public entry points: :class:`Problem` (static), :class:`Dynamics` / :func:`solve_dynamic`
(implicit dynamics), the materials :class:`LinearElastic`, :class:`StVenantKirchhoff`,
:class:`NeoHookean`, the regions :class:`Box`, :class:`Plane`, :class:`Side`. Points are located
in the mesh by :meth:`cutfem.EmbeddedMesh.locate`.
"""

from .assembly import CSRPattern, Discretization, ElasticAssembler
from .dynamics import Dynamics, DynamicState, solve_dynamic
from .effects import Gravity, PointLoad, Spring, Traction
from .linsolve import LinearSolveInfo, solve_linear
from .materials import (
    LinearElastic,
    Material,
    NeoHookean,
    StVenantKirchhoff,
    lame_from_E_nu,
    make_material,
)
from .newton import NewtonOptions, NewtonStats, Timings
from .pieces import check_support, element_components, piece_labels, rigid_modes
from .problem import DEFAULT_MIN_FRACTION, Problem, StaticResult
from .quadrature import (
    QuadratureSet,
    element_quadrature,
    fragment_quadrature,
    stiffness_quadrature,
)
from .regions import Box, Everywhere, Plane, Side, Union, as_region, select_points

__all__ = [
    "CSRPattern", "DEFAULT_MIN_FRACTION", "Discretization", "DynamicState", "Dynamics",
    "ElasticAssembler", "Gravity", "LinearElastic", "LinearSolveInfo", "Material", "NeoHookean",
    "NewtonOptions", "NewtonStats", "PointLoad", "Problem", "QuadratureSet", "Spring",
    "StVenantKirchhoff", "StaticResult", "Timings", "Traction", "Box", "Everywhere", "Plane",
    "Side", "Union", "as_region", "check_support", "element_components",
    "element_quadrature", "fragment_quadrature", "lame_from_E_nu", "make_material",
    "piece_labels", "rigid_modes", "select_points", "solve_dynamic", "solve_linear",
    "stiffness_quadrature",
]
