"""The validated scene: frozen dataclasses, one per section of the scene file, and their dump.

:func:`cutfem.scene.schema.validate_scene_dict` builds a :class:`SceneSpec` (every default
filled in) from a parsed scene; :func:`scene_to_dict` turns one back into plain dicts and lists
(the ``scene`` echo of ``summary.json``). The schema that checks the file and the meaning of every
key are in :mod:`cutfem.scene.schema` and ``docs/scene.md``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import Any

__all__ = [
    "AdaptSpec", "BladeSpec", "BoundarySpec", "BoxMeshSpec", "BoxRegionSpec", "CutSpec",
    "DiscretizationSpec", "FractureSpec", "GravityLoad", "InitialCrackSpec", "LoadSpec",
    "MaterialSpec", "MeshSpec", "OutputSpec", "PlanarSpec", "PlaneCutSpec", "PlaneRegionSpec",
    "PointLoadSpec", "PolylineSpec", "ProbeSpec", "RegionSpec", "SceneSpec", "SegmentsSpec",
    "SolverSpec", "SpringLoad", "TimeSpec", "TractionLoad", "TrianglesSpec", "scene_to_dict",
]


@dataclass(frozen=True)
class BoxMeshSpec:
    """``mesh.box``: a generated box mesh (:func:`cutfem.box_mesh`); two sizes and two cell
    counts give a 2D triangle mesh."""

    size: tuple[float, ...]
    cells: tuple[int, ...]
    pattern: str = "6tet"
    origin: tuple[float, ...] = (0.0, 0.0, 0.0)
    perturb: float = 0.0
    seed: int | None = None


@dataclass(frozen=True)
class MeshSpec:
    """``[mesh]``: exactly one of ``box`` and ``file`` is set."""

    box: BoxMeshSpec | None = None
    file: Path | None = None
    orient: bool = False


@dataclass(frozen=True)
class MaterialSpec:
    """``[material]``. Both parameter pairs are filled, whichever one the file gave."""

    model: str
    E: float
    nu: float
    lam: float
    mu: float
    density: float | None = None
    #: which pair the scene gave: ``"E-nu"`` or ``"lame"`` (the other pair is derived).
    parameters: str = field(default="E-nu", metadata={"dump": False})


@dataclass(frozen=True)
class DiscretizationSpec:
    """``[discretization]``."""

    order: int = 1
    integration: str = "element"
    min_fraction: float | None = None


@dataclass(frozen=True)
class PlaneCutSpec:
    """``cut.plane``: a square of half-size ``size`` centred at ``point``, normal ``normal``."""

    point: tuple[float, ...]
    normal: tuple[float, ...]
    size: float | None = None


@dataclass(frozen=True)
class TrianglesSpec:
    """``cut.triangles``: a triangle surface given inline."""

    points: tuple[tuple[float, ...], ...]
    triangles: tuple[tuple[int, int, int], ...]


@dataclass(frozen=True)
class PolylineSpec:
    """``cut.polyline``: a 2D polyline given inline (its consecutive points joined)."""

    points: tuple[tuple[float, ...], ...]
    closed: bool = False


@dataclass(frozen=True)
class SegmentsSpec:
    """``cut.segments``: a 2D segment soup given inline."""

    points: tuple[tuple[float, ...], ...]
    segments: tuple[tuple[int, int], ...]


@dataclass(frozen=True)
class CutSpec:
    """``[[cut]]``: exactly one of ``surface``, ``plane``, ``triangles`` (3D) and ``polyline``,
    ``segments`` (2D) is set (``surface`` is a line file for a 2D mesh)."""

    surface: Path | None = None
    plane: PlaneCutSpec | None = None
    triangles: TrianglesSpec | None = None
    polyline: PolylineSpec | None = None
    segments: SegmentsSpec | None = None
    time: float | None = None
    carve: bool = False


@dataclass(frozen=True)
class BoxRegionSpec:
    """``region.box``: the axis-aligned box ``[min, max]``."""

    min: tuple[float, ...]
    max: tuple[float, ...]


@dataclass(frozen=True)
class PlaneRegionSpec:
    """``region.plane``: the points on a plane."""

    point: tuple[float, ...]
    normal: tuple[float, ...]


@dataclass(frozen=True)
class RegionSpec:
    """A geometric region of the mesh boundary or volume: exactly one of side, box, plane."""

    side: str | None = None
    box: BoxRegionSpec | None = None
    plane: PlaneRegionSpec | None = None
    tolerance: float = 1e-6


@dataclass(frozen=True)
class BoundarySpec:
    """``[[boundary]]``: prescribed displacement on a region."""

    region: RegionSpec
    displacement: tuple[float, ...] | None = None
    components: tuple[str, ...] | None = None


@dataclass(frozen=True)
class GravityLoad:
    """``[[load]] kind = "gravity"``: body force ``density * acceleration``."""

    acceleration: tuple[float, ...]
    kind: str = "gravity"


@dataclass(frozen=True)
class TractionLoad:
    """``[[load]] kind = "traction"``: force per unit rest area on a boundary region."""

    region: RegionSpec
    traction: tuple[float, ...]
    kind: str = "traction"


@dataclass(frozen=True)
class PointLoadSpec:
    """``[[load]] kind = "point"``: a force at the material point ``point``."""

    point: tuple[float, ...]
    force: tuple[float, ...]
    kind: str = "point"


@dataclass(frozen=True)
class SpringLoad:
    """``[[load]] kind = "spring"``: a linear spring between material points ``a`` and ``b``."""

    a: tuple[float, ...]
    b: tuple[float, ...]
    stiffness: float
    rest_length: float | None = None
    kind: str = "spring"


LoadSpec = GravityLoad | TractionLoad | PointLoadSpec | SpringLoad


@dataclass(frozen=True)
class SolverSpec:
    """``[solver]``."""

    linear: str = "amg"
    rtol: float = 1e-8
    newton_tol: float = 1e-8
    max_newton: int = 25
    load_steps: int = 1
    free_pieces: str = "error"


@dataclass(frozen=True)
class TimeSpec:
    """``[time]``: present only for dynamics."""

    dt: float
    t_end: float
    scheme: str = "backward-euler"


@dataclass(frozen=True)
class ProbeSpec:
    """``[[probe]]``: a material point whose displacement goes into ``summary.json``."""

    name: str
    point: tuple[float, ...]


@dataclass(frozen=True)
class OutputSpec:
    """``[output]``."""

    every: int = 1
    fields: tuple[str, ...] = ()
    p2_output: bool = False
    surface: bool = True
    format: str = "vtk"


@dataclass(frozen=True)
class BladeSpec:
    """``[[blade]]``: a cutting edge with a motion (:class:`cutfem.cutting.blade.Blade`).
    Either ``path`` (keyframes ``(t, points)``) or ``edge`` with ``velocity``."""

    edge: tuple[tuple[float, float, float], ...] | None = None
    velocity: tuple[float, float, float] | None = None
    path: tuple[tuple[float, tuple[tuple[float, float, float], ...]], ...] | None = None
    start: float = 0.0
    stop: float | None = None
    stitch: float | None = None
    check: bool = False


@dataclass(frozen=True)
class InitialCrackSpec:
    """``[[fracture.initial]]``: a crack seeded before the run (:meth:`Fracture.seed`)."""

    point: tuple[float, float, float]
    normal: tuple[float, float, float]
    box: BoxRegionSpec | None = None


@dataclass(frozen=True)
class FractureSpec:
    """``[fracture]``: the fracture criterion (:class:`cutfem.fem.fracture.Fracture`)."""

    criterion: str = "max-principal-stress"
    strength: float | None = None
    toughness: float | None = None
    max_cracks_per_step: int = 16
    max_initiations_per_step: int = 1
    direction: str = "principal"
    max_rounds: int = 100
    initial: tuple[InitialCrackSpec, ...] = ()
    check: bool = False


@dataclass(frozen=True)
class AdaptSpec:
    """``[adapt]``: adaptive refinement of the embedding mesh (static scenes)."""

    strategy: str = "estimator"
    fraction: float = 0.5
    max_levels: int = 4
    target_error: float | None = None
    front_distance: float = 1.0
    refinement: str | None = None      # None: "local-layers" for a [mesh] box, else "bisect"
    bisections: int = 3
    min_dihedral: float = 5.0


@dataclass(frozen=True)
class PlanarSpec:
    """``[planar]``: the 2D model of a 2D mesh (:func:`cutfem.fem.planar`)."""

    model: str = "plane-stress"
    thickness: float = 1.0
    bending: float | None = None


@dataclass(frozen=True)
class SceneSpec:
    """A validated scene with every default filled in."""

    mesh: MeshSpec
    material: MaterialSpec
    discretization: DiscretizationSpec = DiscretizationSpec()
    planar: PlanarSpec | None = None
    cut: tuple[CutSpec, ...] = ()
    boundary: tuple[BoundarySpec, ...] = ()
    load: tuple[LoadSpec, ...] = ()
    solver: SolverSpec = SolverSpec()
    time: TimeSpec | None = None
    probe: tuple[ProbeSpec, ...] = ()
    output: OutputSpec = OutputSpec()
    blade: tuple[BladeSpec, ...] = ()
    fracture: FractureSpec | None = None
    adapt: AdaptSpec | None = None
    #: where the scene came from (file name or ``"<dict>"``); not part of the scene's value.
    source: str = field(default="<dict>", compare=False, metadata={"dump": False})
    #: directory against which relative file names were resolved.
    base_dir: Path = field(default=Path("."), compare=False, metadata={"dump": False})

    @property
    def dynamic(self) -> bool:
        """True when the scene has a ``[time]`` section."""
        return self.time is not None


def scene_to_dict(spec: Any) -> Any:
    """Dump a :class:`SceneSpec` (or any part of it) to plain dicts, lists and numbers.

    Absent optional values are left out, paths become absolute path strings and only the
    elastic constants that the scene gave are written, so
    ``validate_scene_dict(scene_to_dict(s)) == s``. The result is JSON-serialisable, for
    echoing the inputs into ``summary.json``.
    """
    if dataclasses.is_dataclass(spec) and not isinstance(spec, type):
        skip = set()
        if isinstance(spec, MaterialSpec):
            skip = {"lam", "mu"} if spec.parameters == "E-nu" else {"E", "nu"}
        out = {}
        for f in dataclasses.fields(spec):
            value = getattr(spec, f.name)
            if f.metadata.get("dump", True) and f.name not in skip and value is not None:
                out[f.name] = scene_to_dict(value)
        return out
    if isinstance(spec, tuple | list):
        return [scene_to_dict(v) for v in spec]
    if isinstance(spec, PurePath):
        return str(spec)
    return spec
