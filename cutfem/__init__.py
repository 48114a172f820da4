"""cutfem: arbitrary cutting of deformable tetrahedral meshes and elasticity on the result.

The cutting algorithm is that of Sifakis, Der and Fedkiw, "Arbitrary cutting of deformable
tetrahedralized objects" (SCA 2007), with every topological decision made in exact arithmetic.
"""

from . import study as study  # callable: cutfem.study(...) runs a study
from .cutting.soup import merge_surfaces
from .embedded import EmbeddedMesh
from .errors import (
    ConvergenceError,
    CutError,
    CutfemError,
    MeshError,
    SceneError,
    SingularSystemError,
    SolverError,
    SurfaceError,
)
from .fem import (
    Dynamics,
    LinearElastic,
    NeoHookean,
    Problem,
    StVenantKirchhoff,
    locate,
    make_material,
    solve_dynamic,
)
from .mesh import as_tet_mesh, check_tet_mesh, read_mesh, read_surface
from .meshes import box_mesh
from .scene import Scene as Scene

__version__ = "0.1.0"

__all__ = [
    "ConvergenceError", "CutError", "CutfemError", "MeshError", "SceneError",
    "SingularSystemError", "EmbeddedMesh", "SolverError", "SurfaceError",
    "as_tet_mesh", "box_mesh", "merge_surfaces", "check_tet_mesh", "read_mesh", "read_surface",
    "Dynamics", "LinearElastic", "NeoHookean", "Problem", "StVenantKirchhoff", "locate",
    "make_material", "solve_dynamic",
]
