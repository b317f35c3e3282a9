"""Where scenes come from: the built-in registry, procedural building, and scene files.

- :func:`load_scene` takes a built-in name (:func:`scene_names`) or a path;
- the registry (:mod:`.registry`) maps each built-in name to a module of its own (harbor, lab,
  ...; imported lazily) or to a converted asset under :func:`data_dir`;
- :class:`SceneBuilder` assembles procedural scenes, :func:`make_scene` validates flat arrays;
- :func:`load_scene_file` reads GLB/GLTF, OBJ, PLY/STL/OFF or a point cloud (meshed by
  :func:`voxelize_points`) plus an optional sidecar ``<stem>.scene.json``
  (:mod:`.sidecar`, ``docs/scene_format.md``); :func:`save_scene` writes GLB + sidecar.
"""

from __future__ import annotations

from .builder import SceneBuilder, make_scene, solid_components
from .files import MESH_SUFFIXES, POINT_SUFFIXES, load_scene_file
from .load import load_scene
from .points import voxelize_points
from .registry import SceneEntry, data_dir, load_builtin, register, scene_entry, scene_names
from .save import save_scene
from .sidecar import UNITS_TO_M

__all__ = [
    "MESH_SUFFIXES",
    "POINT_SUFFIXES",
    "UNITS_TO_M",
    "SceneBuilder",
    "SceneEntry",
    "data_dir",
    "load_builtin",
    "load_scene",
    "load_scene_file",
    "make_scene",
    "register",
    "save_scene",
    "scene_entry",
    "scene_names",
    "solid_components",
    "voxelize_points",
]
