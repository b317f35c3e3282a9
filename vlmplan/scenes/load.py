"""``load_scene``: a registered name goes to the registry, anything else is read as a file."""

from __future__ import annotations

from pathlib import Path

from ..errors import UnknownScene
from ..scene import Scene
from .files import load_scene_file
from .registry import load_builtin, scene_names


def load_scene(name_or_path: str | Path, sidecar: str | Path | None = None) -> Scene:
    """A built-in scene by name, or a scene from a mesh / point-cloud file (+ sidecar)."""
    s = str(name_or_path)
    if s in scene_names():
        return load_builtin(s)
    path = Path(s)
    if not path.suffix:
        raise UnknownScene(s, scene_names())
    return load_scene_file(path, sidecar)
