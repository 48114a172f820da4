"""Scenes: the TOML scene format and its runner.

:mod:`cutfem.scene.validator` is the generic, schema-driven validator of data files,
:mod:`cutfem.scene.specs` the validated scene (frozen dataclasses), :mod:`cutfem.scene.schema`
the scene file's schema and loading, :mod:`cutfem.scene.build` the translation of a scene into
fem calls and :mod:`cutfem.scene.runner` the run (:class:`Scene`).
"""

from . import specs
from .runner import Scene, SceneResult
from .schema import SCENE_SCHEMA, load_scene, validate_scene_dict
from .specs import *  # noqa: F403  (the spec classes and scene_to_dict: specs.__all__)

__all__ = ["SCENE_SCHEMA", "Scene", "SceneResult", "load_scene", "validate_scene_dict",
           *specs.__all__]
