"""A small depot the project never saw, for the SFT tests: a crate with a front, an open gazebo a
drone can fly into (so 'inside' has items), and a mast; written as GLB + sidecar to a temp dir.
``BOXES`` keeps each object's box and front as built, for the tests' independent label check."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from vlmplan.scenes import SceneBuilder, save_scene

BOXES = {  # name: (lo, hi, front or None), as built below
    "crate": (np.array([-9.0, -8.0, 0.0]), np.array([-5.0, -4.0, 3.0]), np.array([1.0, 0.0, 0.0])),
    "gazebo": (np.array([2.0, -10.0, 0.0]), np.array([12.0, 0.0, 6.0]), np.array([0.0, 1.0, 0.0])),
    "mast": (np.array([-7.0, 5.0, 0.0]), np.array([-5.0, 7.0, 10.0]), None),
}


def build_depot():
    b = SceneBuilder("depot")
    b.add(trimesh.creation.box((40, 40, 0.2)).apply_translation((0, 0, -0.1)), color=(120, 140, 90))
    lo, hi, _ = BOXES["crate"]
    b.add(trimesh.creation.box(hi - lo).apply_translation((lo + hi) / 2), color=(170, 110, 50), object="crate")
    lo, hi, _ = BOXES["gazebo"]
    parts = [trimesh.creation.box((10, 10, 0.4)).apply_translation((7, -5, 5.8))]
    for x in (2.2, 11.8):
        for y in (-9.8, -0.2):
            parts.append(trimesh.creation.box((0.4, 0.4, 5.6)).apply_translation((x, y, 2.8)))
    b.add(trimesh.util.concatenate(parts), color=(200, 60, 60), object="gazebo")
    lo, hi, _ = BOXES["mast"]
    b.add(trimesh.creation.box(hi - lo).apply_translation((lo + hi) / 2), color=(210, 210, 220), object="mast")
    b.annotate("crate", front=tuple(BOXES["crate"][2]))
    b.annotate("gazebo", front=tuple(BOXES["gazebo"][2]))
    b.annotate("mast")
    return b.build(requests=("fly over the crate",), flight_bounds=np.array([[-18, -18, 0.8], [18, 18, 16]]))


def write_depot(tmp: Path) -> Path:
    return save_scene(build_depot(), Path(tmp) / "depot.glb")
