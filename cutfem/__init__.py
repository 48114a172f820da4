"""cutfem: arbitrary cutting of deformable tetrahedral (and triangle) meshes and elasticity on the
result.

The cutting algorithm is that of Sifakis, Der and Fedkiw, "Arbitrary cutting of deformable
tetrahedralized objects" (SCA 2007), with every topological decision made in exact arithmetic.
"""

from . import study as study  # callable: cutfem.study(...) runs a study
from .box_meshes import box_mesh
from .cutting.embedded import EmbeddedMesh
from .cutting.embedded2d import EmbeddedMesh2D
from .cutting.locate import locate
from .cutting.segments import polyline
from .cutting.soup import merge_surfaces, read_surface
from .errors import (
    ConvergenceError,
    CutError,
    CutfemError,
    CutfemWarning,
    InputError,
    MeshError,
    RegionError,
    ResourceError,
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
    make_material,
    solve_dynamic,
)
from .mesh_input import as_tet_mesh, as_tri_mesh, check_tet_mesh, check_tri_mesh, read_mesh
from .scene import Scene
from .version import __version__

__all__ = [
    "ConvergenceError", "CutError", "CutfemError", "CutfemWarning", "InputError", "MeshError",
    "RegionError", "ResourceError", "SceneError", "SingularSystemError", "EmbeddedMesh",
    "EmbeddedMesh2D",
    "SolverError", "SurfaceError", "as_tet_mesh", "as_tri_mesh", "box_mesh", "merge_surfaces",
    "check_tet_mesh", "check_tri_mesh", "polyline", "read_mesh", "read_surface",
    "Dynamics", "LinearElastic", "NeoHookean", "Problem", "StVenantKirchhoff", "locate",
    "Scene", "make_material", "solve_dynamic", "__version__",
]
