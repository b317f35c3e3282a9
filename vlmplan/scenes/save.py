"""Writing a scene as GLB (one node per object, textures kept) plus its sidecar JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh

from ..errors import SceneError
from ..scene import Scene


def save_scene(scene: Scene, path: str | Path) -> Path:
    """Write ``scene`` as GLB (one node per object, textures kept) plus ``<stem>.scene.json``."""
    path = Path(path)
    if path.suffix.lower() != ".glb":
        raise SceneError(f"save_scene writes .glb files, not {path.suffix!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    sc = trimesh.Scene()
    groups = [(o.name, scene.face_object == o.index) for o in scene.objects]
    groups.append(("unlabelled", scene.face_object < 0))
    for name, mask in groups:
        for key, sub in _split_by_texture(scene, mask):
            geom = _faces_to_trimesh(scene, sub, key)
            sc.add_geometry(geom, node_name=_unique_node(sc, name), geom_name=f"{name}_{key + 1}")
    sc.export(path)
    side = {
        "up": "z", "units": "m",
        "objects": {o.name: {"aliases": list(o.aliases),
                             **({"front": o.front.tolist()} if o.front is not None else {})}
                    for o in scene.objects},
        "requests": list(scene.requests), "medium": scene.medium,
        **({"flight_bounds": scene.flight_bounds.tolist()} if scene.flight_bounds is not None else {}),
        **({"home": scene.home.tolist()} if scene.home is not None else {}),
        **({"water_level": scene.water_level} if scene.water_level is not None else {}),
        "description": scene.description,
    }
    path.with_name(path.stem + ".scene.json").write_text(json.dumps(side, indent=2))
    return path


def _unique_node(sc: trimesh.Scene, name: str) -> str:
    if name not in sc.graph.nodes:
        return name
    i = 1
    while f"{name}__{i}" in sc.graph.nodes:
        i += 1
    return f"{name}__{i}"


def _split_by_texture(scene: Scene, mask: np.ndarray):
    ids = np.flatnonzero(mask)
    if len(ids) == 0:
        return []
    if scene.face_texture is None:
        return [(-1, ids)]
    tex = scene.face_texture[ids]
    return [(int(t), ids[tex == t]) for t in np.unique(tex)]


def _faces_to_trimesh(scene: Scene, ids: np.ndarray, tex: int) -> trimesh.Trimesh:
    from PIL import Image

    faces = scene.faces[ids]
    if tex < 0:  # glTF stores colours per vertex: give every face its own corners
        v = scene.vertices[faces].reshape(-1, 3)
        m = trimesh.Trimesh(v, np.arange(len(v)).reshape(-1, 3), process=False)
        m.visual = trimesh.visual.ColorVisuals(m, vertex_colors=np.repeat(scene.face_rgb[ids], 3, axis=0))
        return m
    v = scene.vertices[faces].reshape(-1, 3)
    f = np.arange(len(v)).reshape(-1, 3)
    uv = scene.face_uv[ids].reshape(-1, 2)
    img = Image.fromarray(scene.textures[tex][::-1])
    mat = trimesh.visual.material.PBRMaterial(baseColorTexture=img, metallicFactor=0.0, roughnessFactor=1.0)
    m = trimesh.Trimesh(v, f, process=False)
    m.visual = trimesh.visual.TextureVisuals(uv=uv, material=mat)
    return m
