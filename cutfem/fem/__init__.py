"""Elasticity on the embedded (virtual-node) mesh: materials, assembly, Newton, AMG, dynamics.

Public entry points: :class:`Problem` (static; :meth:`Problem.load_steps` is its load-step
iterator), :class:`Dynamics` / :func:`solve_dynamic` (implicit dynamics), :func:`transfer_dofs`
(P1/P2 fields onto a mesh cut from the problem's), the materials :class:`LinearElastic`,
:class:`StVenantKirchhoff`, :class:`NeoHookean`, the regions :class:`Box`, :class:`Plane`,
:class:`Side`, and the scikit-fem plug-in bases :func:`cell_basis` and :func:`surface_basis`
(``docs/plugin.md``), the error estimate :func:`estimate_error` and the adaptive loop
:func:`solve_adaptive` (``docs/adapt.md``). Points are located in the mesh by
:meth:`cutfem.EmbeddedMesh.locate`.
"""

from .adaptive import AdaptiveLevel, doerfler, solve_adaptive
from .assembly import CSRPattern, Discretization, ElasticAssembler
from .dynamics import Dynamics, DynamicState, solve_dynamic
from .estimate import ErrorEstimate, estimate_error
from .linsolve import LinearSolveInfo, solve_linear
from .loads import Gravity, PointLoad, Spring, Traction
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
from .plugin import SurfaceBasis, cell_basis, surface_basis
from .problem import DEFAULT_MIN_FRACTION, Problem, StaticResult
from .quadrature import (
    QuadratureSet,
    element_quadrature,
    fragment_quadrature,
    material_quadrature,
    stiffness_quadrature,
)
from .regions import (
    REGION_KINDS,
    SIDES,
    Box,
    Everywhere,
    Plane,
    Side,
    Union,
    as_region,
    select_points,
)
from .stepping import DofPartition, LoadStep, LoadSteps
from .transfer import transfer_dofs

__all__ = [
    "CSRPattern", "DEFAULT_MIN_FRACTION", "Discretization", "DofPartition", "LoadStep",
    "LoadSteps", "REGION_KINDS", "SIDES", "DynamicState", "Dynamics",
    "ElasticAssembler", "Gravity", "LinearElastic", "LinearSolveInfo", "Material", "NeoHookean",
    "NewtonOptions", "NewtonStats", "PointLoad", "Problem", "QuadratureSet", "Spring",
    "StVenantKirchhoff", "StaticResult", "Timings", "Traction", "Box", "Everywhere", "Plane",
    "Side", "Union", "as_region", "check_support", "element_components",
    "element_quadrature", "fragment_quadrature", "lame_from_E_nu", "make_material",
    "piece_labels", "rigid_modes", "select_points", "solve_dynamic", "solve_linear",
    "stiffness_quadrature", "transfer_dofs", "SurfaceBasis", "cell_basis",
    "material_quadrature", "surface_basis",
    "AdaptiveLevel", "ErrorEstimate", "doerfler", "estimate_error", "solve_adaptive",
]
