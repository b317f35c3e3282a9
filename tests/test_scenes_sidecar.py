"""The sidecar: objects, frames and units, flight bounds, and every mistake a clear error."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scene_files import box_at, sidecar, write_obj

from vlmplan.errors import SceneError, UnknownObject, VlmplanError
from vlmplan.scenes import load_scene


def test_obj_sidecar_annotates_groups(tmp_path):
    path = write_obj(tmp_path / "harbour.obj", {"boat": box_at((0, 0, 0), (2, 1, 1)),
                                                 "pier": box_at((5, -1, 0), (6, 3, 0.5))})
    sidecar(path, {"objects": {"boat": {"aliases": ["fishing boat"], "front": [0, 2, 0]}}})
    s = load_scene(path)
    assert s.object_names == ("boat",)  # only what the sidecar names
    assert s.object("fishing boat").name == "boat"
    assert np.allclose(s.object("boat").front, (0, 1, 0))  # normalised
    assert (s.face_object < 0).sum() == 12  # the pier is scenery


def test_y_up_sidecar_rotates_to_z_up(tmp_path):
    path = write_obj(tmp_path / "tower.obj", {"tower": box_at((0, 0, 0), (1, 3, 2))})
    sidecar(path, {"up": "y", "objects": {"tower": {"front": [0, 0, 1]}}})
    s = load_scene(path)
    t = s.object("tower")
    assert np.allclose(t.size, (1, 2, 3))  # tall along y became tall along z
    assert np.allclose(t.bounds[:, 2], (0, 3))  # up stays up (not mirrored below z = 0)
    # the file's +z (glTF "forward") side is now -y; front turns with the geometry
    assert np.allclose(t.bounds[:, 1], (-2, 0))
    assert np.allclose(t.front, (0, -1, 0))
    assert s.mesh.volume > 0  # a rotation, not a reflection: outward normals stay outward


def test_sidecar_bounds_are_in_the_file_frame(tmp_path):
    # y-up file, two boxes; the sidecar box (file coordinates) selects the one at file z in [4, 5]
    parts = {"a": box_at((0, 0, 0), (1, 1, 1)), "b": box_at((0, 0, 4), (1, 1, 5))}
    path = write_obj(tmp_path / "two.obj", parts)
    sidecar(path, {"up": "y", "units": "cm",
                   "objects": {"far box": {"bounds": [[-0.5, -0.5, 3.5], [1.5, 1.5, 5.5]]}}})
    s = load_scene(path)
    o = s.object("far box")
    assert len(o.face_ids) == 12
    c = s.vertices[s.faces[o.face_ids]].mean(1)
    assert np.all((c[:, 1] > -0.055) & (c[:, 1] < -0.035))  # file z 4..5 cm -> world y -0.05..-0.04 m


def test_units_cm_scale_to_metres(tmp_path):
    path = write_obj(tmp_path / "crate.obj", {"crate": box_at((0, 0, 0), (100, 50, 200))})
    sidecar(path, {"units": "cm", "objects": {"crate": {}}})
    s = load_scene(path)
    assert np.allclose(s.object("crate").size, (1.0, 0.5, 2.0))
    assert np.allclose(s.bounds, [[0, 0, 0], [1.0, 0.5, 2.0]])


def test_sidecar_naming_missing_object_lists_the_real_ones(tmp_path):
    path = write_obj(tmp_path / "harbour.obj", {"boat": box_at((0, 0, 0), (1, 1, 1)),
                                                 "pier": box_at((3, 0, 0), (4, 1, 1))})
    sidecar(path, {"objects": {"lighthouse": {}}})
    with pytest.raises(UnknownObject) as e:
        load_scene(path)
    msg = str(e.value)
    assert "lighthouse" in msg and "boat" in msg and "pier" in msg
    assert isinstance(e.value, VlmplanError)


def test_bad_sidecar_json(tmp_path):
    path = write_obj(tmp_path / "a.obj", {"a": box_at((0, 0, 0), (1, 1, 1))})
    path.with_name("a.scene.json").write_text('{"up": "z", "objects": {')
    with pytest.raises(SceneError, match="not valid JSON"):
        load_scene(path)


def test_unknown_sidecar_key_names_valid_keys(tmp_path):
    path = write_obj(tmp_path / "a.obj", {"a": box_at((0, 0, 0), (1, 1, 1))})
    sidecar(path, {"up": "z", "unit": "cm"})
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert "unit" in str(e.value) and "units" in str(e.value) and "objects" in str(e.value)


@pytest.mark.parametrize("data,word", [({"up": "w"}, "up"), ({"units": "furlong"}, "units"),
                                       (["z"], "object"), ({"objects": ["a"]}, "objects")])
def test_bad_sidecar_values(tmp_path, data, word):
    path = write_obj(tmp_path / "a.obj", {"a": box_at((0, 0, 0), (1, 1, 1))})
    sidecar(path, data)
    with pytest.raises(SceneError, match=word):
        load_scene(path)


def test_explicit_sidecar_path(tmp_path):
    path = write_obj(tmp_path / "a.obj", {"a": box_at((0, 0, 0), (1, 1, 1))})
    other = tmp_path / "notes.json"
    other.write_text(json.dumps({"units": "mm", "objects": {"a": {"aliases": ["cube"]}}}))
    s = load_scene(path, sidecar=other)
    assert np.allclose(s.object("cube").size, 0.001)


def test_sidecar_flight_bounds_and_water_level_follow_up_axis_and_units(tmp_path):
    import json

    import trimesh as tm

    from vlmplan.scenes import load_scene

    box = tm.creation.box((100.0, 300.0, 50.0))  # in cm, y up: 3 m tall
    path = tmp_path / "tall.ply"
    box.export(path)
    (tmp_path / "tall.scene.json").write_text(json.dumps({
        "up": "y", "units": "cm", "water_level": 20.0,
        "flight_bounds": [[-200, -100, -300], [200, 400, 300]]}))
    s = load_scene(path)
    assert s.bounds[1, 2] - s.bounds[0, 2] == pytest.approx(3.0)
    assert s.water_level == pytest.approx(0.2)
    # y in [-100, 400] cm becomes z in [-1, 4] m; z in [-300, 300] cm becomes y in [-3, 3] m
    np.testing.assert_allclose(s.flight_bounds, [[-2, -3, -1], [2, 3, 4]])
