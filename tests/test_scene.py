"""The Scene / SceneObject types: finding objects by name, alias and phrase."""

from __future__ import annotations

import numpy as np
import pytest
from scene_files import box_at

from vlmplan.errors import UnknownObject
from vlmplan.scenes import SceneBuilder


def test_object_by_alias_and_case(toy_scene):
    boat = toy_scene.object("boat")
    assert toy_scene.object("BOAT") is boat
    assert toy_scene.object("dinghy") is boat  # alias given as "Dinghy"
    assert toy_scene.object("  Dinghy ") is boat
    assert toy_scene.object("Billboard").name == "sign"
    assert np.array_equal(boat.face_ids, np.flatnonzero(toy_scene.face_object == boat.index))


def test_unknown_object_lists_objects(toy_scene):
    with pytest.raises(UnknownObject) as e:
        toy_scene.object("submarine")
    assert all(n in str(e.value) for n in ("submarine", "boat", "buoy", "sign"))


def test_find_object_phrases():
    b = SceneBuilder("phrases")
    b.add(box_at((0, 0, 0), (1, 1, 1)), object="boat")
    b.add(box_at((3, 0, 0), (3.2, 0.2, 4)), object="flag pole")
    b.add(box_at((3.2, 0, 3), (4.2, 0.05, 4)), object="flag")
    s = b.build()
    assert s.find_object("the red boat").name == "boat"
    assert s.find_object("Fly over the BOAT please").name == "boat"
    assert s.find_object("the flag").name == "flag"
    assert s.find_object("the top of the flag pole").name == "flag pole"  # longest name wins
    assert s.find_object("the boathouse") is None  # whole words only
    assert s.find_object("lighthouse") is None
