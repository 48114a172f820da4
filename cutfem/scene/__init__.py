"""Scenes: the TOML scene format and its runner.

:mod:`cutfem.scene.validator` is the generic, schema-driven validator of data files,
:mod:`cutfem.scene.specs` the validated scene (frozen dataclasses), :mod:`cutfem.scene.schema`
the scene file's schema and loading, :mod:`cutfem.scene.build` the translation of a scene into
fem calls and :mod:`cutfem.scene.runner` the run (:class:`Scene`).
"""

from .runner import Scene, SceneResult
from .schema import SCENE_SCHEMA, load_scene, validate_scene_dict
from .specs import (
    AdaptSpec,
    BoundarySpec,
    BoxMeshSpec,
    BoxRegionSpec,
    CutSpec,
    DiscretizationSpec,
    GravityLoad,
    LoadSpec,
    MaterialSpec,
    MeshSpec,
    OutputSpec,
    PlaneCutSpec,
    PlaneRegionSpec,
    PointLoadSpec,
    ProbeSpec,
    RegionSpec,
    SceneSpec,
    SolverSpec,
    SpringLoad,
    TimeSpec,
    TractionLoad,
    TrianglesSpec,
    scene_to_dict,
)

__all__ = [
    "AdaptSpec", "SCENE_SCHEMA", "BoundarySpec", "BoxMeshSpec", "BoxRegionSpec", "CutSpec",
    "DiscretizationSpec", "GravityLoad", "LoadSpec", "MaterialSpec", "MeshSpec", "OutputSpec",
    "PlaneCutSpec", "PlaneRegionSpec", "PointLoadSpec", "ProbeSpec", "RegionSpec", "SceneSpec",
    "SolverSpec", "SpringLoad", "TimeSpec", "TractionLoad", "TrianglesSpec", "load_scene",
    "scene_to_dict", "validate_scene_dict", "Scene", "SceneResult",
]
