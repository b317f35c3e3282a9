"""The registry: every registered built-in scene loads, with valid objects; harbor, lab and fzk_haus
load bit-identically to their recorded fingerprints."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from vlmplan import scenes
from vlmplan.scenes import load_scene


@pytest.mark.parametrize("name", scenes.scene_names())
def test_builtin_scene_loads(name):
    entry = scenes.scene_entry(name)
    if entry.data_file and not (scenes.data_dir() / entry.data_file).exists():
        pytest.skip(f"data file {scenes.data_dir() / entry.data_file} does not exist yet")
    try:
        s = load_scene(name)
    except ModuleNotFoundError as e:
        if entry.builder and e.name == f"vlmplan.scenes.{entry.builder}":
            pytest.skip(f"builder module vlmplan.scenes.{entry.builder} does not exist yet")
        raise
    assert s.name == name
    assert s.n_faces > 0 and np.isfinite(s.vertices).all()
    assert len(s.objects) > 0
    lo, hi = s.bounds
    tol = 1e-6 * s.diagonal
    for o in s.objects:
        assert len(o.face_ids) > 0, o.name
        assert np.array_equal(o.face_ids, np.flatnonzero(s.face_object == o.index)), o.name
        assert np.isfinite(o.bounds).all() and np.all(o.bounds[1] >= o.bounds[0]), o.name
        assert np.all(o.bounds[0] >= lo - tol) and np.all(o.bounds[1] <= hi + tol), o.name
    assert len(set(s.object_names)) == len(s.objects)
    if s.face_texture is not None:
        assert s.face_texture.max() < len(s.textures)


# ---------------------------------------------------------------------------------------------
# fingerprints: recorded before vlmplan/scene.py was split into vlmplan/scenes/; a refactor of the
# loaders or builders must leave every one of these values bit-identical


def _fingerprint(scene) -> str:
    """sha256 of every array and annotation of ``scene`` (not its absolute file path)."""
    h = hashlib.sha256()
    arrays = (scene.vertices, scene.faces, scene.face_rgb, scene.face_object, scene.face_part,
              scene.part_solid, scene.face_uv, scene.face_texture, scene.flight_bounds, scene.home,
              *scene.textures)
    for a in arrays:
        h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes())
    for o in scene.objects:
        h.update(json.dumps([o.name, o.index, list(o.aliases)]).encode())
        for a in (o.face_ids, o.bounds, o.front):
            h.update(b"-" if a is None else np.ascontiguousarray(a).tobytes())
    h.update(json.dumps([scene.name, list(scene.requests), scene.medium, scene.water_level,
                         scene.description, Path(scene.source).name]).encode())
    return h.hexdigest()


FINGERPRINTS = {
    "harbor": (19138, [[-60.001, -40.001000000000005, -3.001], [60.001, 40.001, 25.301]],
               ("water", "warehouse", "flag", "pier", "boat", "sailboat", "lighthouse"),
               "8d28489e1d60f906c9fd51b6bd14da9917281de84a5f4964489822a7af51efc9"),
    "lab": (2906, [[-0.12100000000000044, -0.12100000000000044, -0.101], [10.121, 8.121, 3.601]],
            ("door", "robot", "logo", "table", "shelf", "whiteboard"),
            "61480e81cbd900c3e88ade1b35e5c8778df49957f64dd99ad9b2a9ea9325cf3d"),
    "fzk_haus": (36310, [[-14.0, -15.0, -1.0], [26.0, 25.0, 6.317691326141357]],
                 ("roof", "front door", "bedroom door", "bathroom door", "office door", "terrace door",
                  "stair", "exterior walls", "interior walls", *(f"window {i}" for i in range(1, 12)),
                  "kitchen", "office", "bathroom", "bedroom", "living room", "hallway", "gallery"),
                 "24ab150bd320950c38abe822d5cd5b2d09aefd2b2135a01068cc34e106f9cc71"),
}


@pytest.mark.parametrize("name", sorted(FINGERPRINTS))
def test_builtin_fingerprint(name):
    n_faces, bounds, objects, digest = FINGERPRINTS[name]
    scene = load_scene(name)
    assert scene.n_faces == n_faces
    assert scene.bounds.tolist() == bounds
    assert scene.object_names == objects
    assert _fingerprint(scene) == digest
