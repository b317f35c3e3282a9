"""The sidecar ``<stem>.scene.json``: read and validate it, and apply it to a file's raw arrays.

::

    {"up": "z", "units": "m",
     "objects": {"flag": {"aliases": ["american flag"], "front": [1, 0, 0]},
                 "crate": {"bounds": [[0, 0, 0], [1, 1, 1]]}},
     "requests": ["first check the flag, then fly over the boat"]}

``objects`` keys are node / group names of the file (a node ``name__2`` counts as a part of ``name``), or a new name with ``bounds`` (faces whose
centroid lies in the box, given in the file's frame and units like ``front``; the way to annotate a point cloud). Without ``objects`` every named
node becomes an object.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import SceneError, UnknownObject
from ..scene import Scene
from .builder import make_scene

UNITS_TO_M = {"m": 1.0, "cm": 0.01, "mm": 0.001, "ft": 0.3048, "in": 0.0254, "km": 1000.0}
UP_TO_Z = {
    "z": np.eye(3),
    "y": np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),  # glTF's y-up -> z-up
    "x": np.array([[0.0, 0, -1], [0, 1, 0], [1, 0, 0]]),
}


def read_sidecar(path: Path, default_up: str) -> dict:
    side = {"up": default_up, "units": "m", "objects": None, "requests": []}
    if not path.exists():
        return side
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise SceneError(f"sidecar {path} is not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise SceneError(f"sidecar {path} must hold a JSON object")
    unknown = set(data) - {"up", "units", "objects", "requests", "medium", "flight_bounds", "home",
                           "water_level", "description"}
    if unknown:
        raise SceneError(f"sidecar {path}: unknown keys {sorted(unknown)}; valid: up, units, objects, "
                         "requests, medium, flight_bounds, home, water_level, description")
    side.update(data)
    if side["up"] not in UP_TO_Z:
        raise SceneError(f"sidecar {path}: up must be one of x, y, z (got {side['up']!r})")
    if side["units"] not in UNITS_TO_M:
        raise SceneError(f"sidecar {path}: units must be one of {', '.join(UNITS_TO_M)}")
    return side


def raw_to_scene(name: str, raw: dict, side: dict, source: str) -> Scene:
    R = UP_TO_Z[side["up"]]
    s = UNITS_TO_M[side["units"]]
    vertices = raw["vertices"] if raw.get("converted") else raw["vertices"] @ R.T * s
    face_node = raw["face_node"]
    node_names = raw["node_names"]
    objects_spec = side.get("objects")
    face_object = np.full(len(raw["faces"]), -1, np.int32)
    if objects_spec is None:  # every named node is an object
        names = list(dict.fromkeys(chain[0] for chain in node_names))
        lookup = {n: i for i, n in enumerate(names)}
        node_obj = np.array([lookup[c[0]] for c in node_names], np.int32)
        face_object = node_obj[face_node]
        annotations = {}
    else:
        if not isinstance(objects_spec, dict):
            raise SceneError("sidecar 'objects' must map names to {aliases, front, bounds}")
        known = sorted({n for chain in node_names for n in chain})
        names = list(objects_spec)
        annotations = {}
        tri_centroids = None
        for i, key in enumerate(names):
            spec = objects_spec[key] or {}
            if "bounds" in spec:
                b = np.asarray(spec["bounds"], float) @ R.T * s  # file frame and units, like front
                b = np.stack([b.min(0), b.max(0)])
                if tri_centroids is None:
                    tri_centroids = vertices[raw["faces"]].mean(axis=1)
                inside = np.all((tri_centroids >= b[0]) & (tri_centroids <= b[1]), axis=1)
                face_object[inside & (face_object < 0)] = i
            else:
                hit = np.array([key in chain or key in {n.split("__")[0] for n in chain}
                                for chain in node_names])
                if not hit.any():
                    raise UnknownObject(key, known, where="the mesh file (sidecar names it)")
                mask = hit[face_node] & (face_object < 0)
                face_object[mask] = i
            front = spec.get("front")
            if front is not None:
                front = (R @ np.asarray(front, float)).tolist()
            annotations[key] = {"aliases": tuple(spec.get("aliases", ())), "front": front}
            if "bounds" in spec:  # a volume (a room): its box is the given one, not its faces' box
                annotations[key]["bounds"] = b
    fb = side.get("flight_bounds")
    wl = side.get("water_level")
    up, s_units = side.get("up", "z"), UNITS_TO_M[side.get("units", "m")]
    if fb is not None:  # given in the file's frame and units, like the mesh
        corners = np.array(np.meshgrid(*np.asarray(fb, float).T)).reshape(3, -1).T
        world = corners @ UP_TO_Z[up].T * s_units
        fb = np.stack([world.min(0), world.max(0)])
    if wl is not None:
        wl = float(wl) * s_units  # the up coordinate becomes z
    home = side.get("home")
    if home is not None:
        home = np.asarray(home, float) @ UP_TO_Z[up].T * s_units
    return make_scene(
        name=name, vertices=vertices, faces=raw["faces"], face_rgb=raw["rgb"], face_object=face_object,
        object_names=names, annotations=annotations, face_part=raw["face_part"], part_solid=raw["part_solid"],
        face_uv=raw["uv"], face_texture=raw["tex"], textures=raw["textures"],
        requests=tuple(side.get("requests", ())), medium=side.get("medium", "air"),
        flight_bounds=fb, water_level=wl, home=home, description=side.get("description", ""), source=source,
    )
