"""Scenes: the TOML scene format (:mod:`cutfem.scene.schema`), effects and the runner."""

from .runner import Scene, SceneResult
from .schema import (
    SCENE_SCHEMA,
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
    PointLoad,
    ProbeSpec,
    RegionSpec,
    SceneSpec,
    SolverSpec,
    SpringLoad,
    TimeSpec,
    TractionLoad,
    TrianglesSpec,
    load_scene,
    scene_to_dict,
    validate_scene_dict,
)

__all__ = [
    "SCENE_SCHEMA", "BoundarySpec", "BoxMeshSpec", "BoxRegionSpec", "CutSpec",
    "DiscretizationSpec", "GravityLoad", "LoadSpec", "MaterialSpec", "MeshSpec", "OutputSpec",
    "PlaneCutSpec", "PlaneRegionSpec", "PointLoad", "ProbeSpec", "RegionSpec", "SceneSpec",
    "SolverSpec", "SpringLoad", "TimeSpec", "TractionLoad", "TrianglesSpec", "load_scene",
    "scene_to_dict", "validate_scene_dict", "Scene", "SceneResult",
]
