"""The registry of built-in scenes: a name, each built by a module of its own (imported lazily).

Procedural scenes are built in code, deterministically; converted real assets load from
``data/<name>.glb`` + sidecar (see data/README.md for provenance and licences).
"""

from __future__ import annotations

import importlib
import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from ..errors import SceneError, UnknownScene
from ..scene import Scene
from .files import load_scene_file


@dataclass(frozen=True)
class SceneEntry:
    name: str
    """Registry key (what `load_scene` and `--scene` take)."""
    description: str
    """One line for `vlmplan scenes`."""
    builder: str | None = None
    """Module under vlmplan.scenes with a `build() -> Scene`, for procedural scenes."""
    data_file: str | None = None
    """File name under data/ for converted assets."""


_REGISTRY: dict[str, SceneEntry] = {}


def register(entry: SceneEntry) -> None:
    _REGISTRY[entry.name] = entry


for _e in (
    SceneEntry("harbor", "harbour with water, a pier, boats, a US flag on a pole and a lighthouse", builder="harbor"),
    SceneEntry("stadium", "football stadium with a field, stands, goals and floodlights", builder="stadium"),
    SceneEntry("lab", "indoor lab room with a quadruped robot bearing a logo, a door and a table", builder="lab"),
    SceneEntry("fzk_haus", "KIT FZK-Haus (IFC demo house) with named doors, windows and rooms",
               data_file="fzk_haus.glb"),
    SceneEntry("monastery", "samurai monastery from pybullet_data: walls, gates, pagodas, temples",
               data_file="monastery.glb"),
    SceneEntry("bridge", "steel truss road bridge on concrete piers over a river", builder="bridge"),
    SceneEntry("ship_hull", "underwater ship hull with propeller, rudder, anchor and sea floor", builder="ship_hull"),
    SceneEntry("city_block", "large city block (>500k triangles) with towers, a water tank and a crane",
               builder="city_block"),
):
    register(_e)


def scene_names() -> tuple[str, ...]:
    """Names of the built-in scenes."""
    return tuple(_REGISTRY)


def scene_entry(name: str) -> SceneEntry:
    if name not in _REGISTRY:
        raise UnknownScene(name, scene_names())
    return _REGISTRY[name]


def data_dir() -> Path:
    """Where shipped scene files live: $VLMPLAN_DATA, else the repository's data/ folder."""
    env = os.environ.get("VLMPLAN_DATA")
    return Path(env) if env else Path(__file__).resolve().parents[2] / "data"


@lru_cache(maxsize=16)
def load_builtin(name: str) -> Scene:
    """Build (or read) a built-in scene; cached per process."""
    entry = scene_entry(name)
    if entry.builder:
        module = importlib.import_module(f".{entry.builder}", __package__)
        return module.build()
    path = data_dir() / entry.data_file
    if not path.exists():
        raise SceneError(f"built-in scene {name!r} needs {path}, which is missing (set VLMPLAN_DATA?)")
    scene = load_scene_file(path)
    object.__setattr__(scene, "name", name)
    object.__setattr__(scene, "description", scene.description or entry.description)
    return scene
