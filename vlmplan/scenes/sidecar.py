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


SIDECAR_KEYS = ("up", "units", "objects", "requests", "medium", "flight_bounds", "home", "water_level", "description")
OBJECT_KEYS = ("aliases", "front", "bounds")


def read_sidecar(path: Path, default_up: str) -> dict:
    """The sidecar at ``path`` (defaults when there is none), every key checked: SceneError naming
    the file, the key, what it must be and what it holds."""
    side = {"up": default_up, "units": "m", "objects": None, "requests": []}
    if not path.exists():
        return side
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as e:
        raise SceneError(f"sidecar {path} is not UTF-8 text (byte {e.start}); save it as UTF-8 JSON") from None
    except (ValueError, RecursionError) as e:
        raise SceneError(f"sidecar {path} is not valid JSON: {str(e)[:160]}") from None
    except OSError as e:
        raise SceneError(f"cannot read sidecar {path}: {e.strerror or e}") from None
    if not isinstance(data, dict):
        raise SceneError(f"sidecar {path} must hold a JSON object")
    unknown = set(data) - set(SIDECAR_KEYS)
    if unknown:
        raise SceneError(f"sidecar {path}: unknown keys {sorted(unknown)}; valid: {', '.join(SIDECAR_KEYS)}")
    side.update(data)
    if side["up"] not in UP_TO_Z:
        raise SceneError(f"sidecar {path}: up must be one of x, y, z (got {side['up']!r})")
    if side["units"] not in UNITS_TO_M:
        raise SceneError(f"sidecar {path}: units must be one of {', '.join(UNITS_TO_M)} (got {side['units']!r})")
    _check_values(path, side)
    return side


def _bad(path: Path, key: str, must: str, got) -> SceneError:
    return SceneError(f"sidecar {path}: {key} must be {must}, got {json.dumps(got)[:80]}")


def _vector(value, n: int = 3) -> bool:
    return (isinstance(value, list) and len(value) == n
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in value))


def _box(value) -> bool:
    return (isinstance(value, list) and len(value) == 2 and all(_vector(c) for c in value)
            and all(a != b for a, b in zip(*value)))


def _strings(value) -> bool:
    return isinstance(value, list) and all(isinstance(v, str) and v.strip() for v in value)


def _check_values(path: Path, side: dict) -> None:
    req = side.get("requests")
    if not _strings(req if req is not None else []):
        raise _bad(path, "requests", "a list of request sentences", req)
    if side.get("medium", "air") not in ("air", "water"):
        raise _bad(path, "medium", "'air' or 'water'", side.get("medium"))
    if side.get("flight_bounds") is not None and not _box(side["flight_bounds"]):
        raise _bad(path, "flight_bounds", "two opposite corners [[x, y, z], [x, y, z]] of a box with volume",
                   side["flight_bounds"])
    if side.get("home") is not None and not _vector(side["home"]):
        raise _bad(path, "home", "[x, y, z] (numbers)", side["home"])
    wl = side.get("water_level")
    if wl is not None and not (isinstance(wl, (int, float)) and not isinstance(wl, bool) and np.isfinite(wl)):
        raise _bad(path, "water_level", "a number (the water surface's up coordinate)", wl)
    if not isinstance(side.get("description", ""), str):
        raise _bad(path, "description", "text", side.get("description"))
    objects = side.get("objects")
    if objects is None:
        return
    if not isinstance(objects, dict):
        raise _bad(path, "objects", "a mapping of object names to {aliases, front, bounds}", objects)
    for name, spec in objects.items():
        where = f"objects[{name!r}]"
        if not name.strip():
            raise _bad(path, "every object name", "non-empty", name)
        if spec is None:
            continue
        if not isinstance(spec, dict):
            raise _bad(path, where, "an object {aliases, front, bounds} (or null)", spec)
        extra = set(spec) - set(OBJECT_KEYS)
        if extra:
            raise SceneError(f"sidecar {path}: {where} has unknown keys {sorted(extra)}; valid: {', '.join(OBJECT_KEYS)}")
        if "aliases" in spec and not _strings(spec["aliases"]):
            raise _bad(path, f"{where}.aliases", "a list of names", spec["aliases"])
        front = spec.get("front")
        if front is not None and not (_vector(front) and any(v != 0 for v in front)):
            raise _bad(path, f"{where}.front", "a non-zero direction [x, y, z] (a front of zero length has no side)",
                       front)
        if "bounds" in spec and not _box(spec["bounds"]):
            raise _bad(path, f"{where}.bounds", "two opposite corners [[x, y, z], [x, y, z]] of a box with volume",
                       spec["bounds"])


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
