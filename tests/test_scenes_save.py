"""save_scene: GLB + sidecar round trips keep objects, annotations, solidity, colours and textures."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import BLUE, GREEN, RED, YELLOW
from scene_files import texture_colour_at

from vlmplan.errors import SceneError
from vlmplan.scenes import load_scene, save_scene


@pytest.fixture(scope="module")
def glb_round_trip(tmp_path_factory, toy_scene):
    path = save_scene(toy_scene, tmp_path_factory.mktemp("glb") / "toy.glb")
    return toy_scene, load_scene(path), path


def test_glb_round_trip_keeps_objects_and_annotations(glb_round_trip):
    a, b, path = glb_round_trip
    assert path.with_name("toy.scene.json").exists()
    assert b.object_names == a.object_names
    assert b.n_faces == a.n_faces
    assert np.allclose(b.bounds, a.bounds, atol=1e-6)
    assert b.requests == a.requests and b.medium == a.medium and b.description == a.description
    for oa in a.objects:
        ob = b.object(oa.name)
        assert ob.aliases == oa.aliases
        assert len(ob.face_ids) == len(oa.face_ids)
        assert np.allclose(ob.bounds, oa.bounds, atol=1e-6)
        if oa.front is None:
            assert ob.front is None
        else:
            assert np.allclose(ob.front, oa.front)
        # the object's faces are the same triangles (as sets of corner positions)
        key = lambda s, o: np.sort(np.round(s.vertices[s.faces[o.face_ids]], 5).reshape(len(o.face_ids), -1), 0)
        assert np.allclose(key(a, oa), key(b, ob), atol=1e-5)


def test_glb_round_trip_keeps_solidity_and_colours(glb_round_trip):
    a, b, _ = glb_round_trip
    for s in (a, b):
        solid = s.part_solid[s.face_part]
        assert solid[s.object("boat").face_ids].all() and solid[s.object("buoy").face_ids].all()
        assert not solid[s.object("sign").face_ids].any()
        assert not solid[s.face_object < 0].any()  # the ground plane
    assert np.all(b.face_rgb[b.object("boat").face_ids] == (200, 30, 30))
    assert np.all(b.face_rgb[b.object("buoy").face_ids] == (220, 200, 40))


def test_glb_round_trip_keeps_texture_and_uv(glb_round_trip):
    a, b, _ = glb_round_trip
    assert b.face_texture is not None and len(b.textures) == 1
    assert np.array_equal(b.textures[0], a.textures[0])
    assert np.all(b.face_texture[b.object("sign").face_ids] >= 0)
    assert np.all(b.face_texture[b.object("boat").face_ids] < 0)
    # the sign spans x in [-1, 1], z in [0.5, 2.5] at y = -2 with u along x and v up (v = 0 bottom)
    for (u, v), colour in {(0.25, 0.25): RED, (0.75, 0.25): BLUE, (0.25, 0.75): GREEN,
                           (0.75, 0.75): YELLOW}.items():
        p = np.array([-1.0 + 2.0 * u, -2.0, 0.5 + 2.0 * v])
        assert tuple(texture_colour_at(a, p)) == colour
        assert tuple(texture_colour_at(b, p)) == colour


def test_save_scene_refuses_other_suffixes(toy_scene, tmp_path):
    with pytest.raises(SceneError, match="glb"):
        save_scene(toy_scene, tmp_path / "toy.obj")
