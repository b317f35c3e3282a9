"""The converted real assets in data/ (see data/README.md): they load, and their annotations hold."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vlmplan.scenes import load_scene

DATA = Path(__file__).resolve().parents[1] / "data"
FZK = DATA / "fzk_haus.glb"
MONASTERY = DATA / "monastery.glb"

FZK_OBJECTS = {
    "front door", "terrace door", "bedroom door", "bathroom door", "office door", "roof", "stair",
    "exterior walls", "interior walls", *(f"window {i}" for i in range(1, 12)),
    "kitchen", "living room", "hallway", "office", "bathroom", "bedroom", "gallery",
}
FZK_ROOMS = ("kitchen", "living room", "hallway", "office", "bathroom", "bedroom", "gallery")
MONASTERY_OBJECTS = {
    "main gate", "torii", "main temple", "north hall", "south hall",
    "northeast pagoda", "northwest pagoda", "southeast pagoda", "southwest pagoda",
    "northeast temple", "southeast temple", "southwest temple",
    "north wall", "south wall", "west wall", "east wall",
}


@pytest.fixture(scope="module")
def fzk():
    return load_scene(FZK)


@pytest.fixture(scope="module")
def monastery():
    return load_scene(MONASTERY)


def test_files_and_sidecars_exist():
    for glb in (FZK, MONASTERY):
        assert glb.exists(), f"{glb} missing: run data/sources/convert_*.py"
        side = json.loads(glb.with_name(glb.stem + ".scene.json").read_text())
        assert side["up"] == "z" and side["units"] == "m"


def test_data_dir_under_40_mb():
    total = sum(p.stat().st_size for p in DATA.rglob("*") if p.is_file())
    assert total < 40e6, f"data/ holds {total / 1e6:.1f} MB"


def test_fzk_objects_and_counts(fzk):
    assert set(fzk.object_names) == FZK_OBJECTS
    assert 34_000 < fzk.n_faces < 39_000  # ~36k: the IFC's ~36k plus lawn and room markers
    for o in fzk.objects:
        assert len(o.face_ids) > 0, o.name
        assert np.all(o.bounds[1] >= o.bounds[0])
    # the house is 12 x 10 m, z-up, roof ridge ~6.3 m
    roof = fzk.object("roof")
    assert roof.bounds[1, 2] == pytest.approx(6.32, abs=0.05)
    walls = fzk.object("exterior walls")
    assert np.allclose(walls.size[:2], (12, 10), atol=0.05)


def test_fzk_doors_and_windows_have_outward_fronts(fzk):
    centre = fzk.object("exterior walls").center
    for o in fzk.objects:
        if o.name.endswith("door") or o.name.startswith("window"):
            assert o.front is not None, o.name
            assert np.isclose(np.linalg.norm(o.front), 1.0)
            if o.name.startswith("window") or o.name in ("front door", "terrace door"):
                assert np.dot(o.center - centre, o.front) > 0, f"{o.name} front points inwards"
    assert np.allclose(fzk.object("front door").front, (-1, 0, 0))
    assert np.allclose(fzk.object("terrace door").front, (0, -1, 0))


def test_fzk_aliases_keep_the_ifc_names(fzk):
    assert fzk.object("haustuer").name == "front door"
    assert fzk.object("Terrassentuer").name == "terrace door"
    assert fzk.object("küche").name == "kitchen"
    assert fzk.object("wohnen").name == "living room"
    assert fzk.object("EG-Fenster-7").name == "window 7"
    assert fzk.object("kitchen west window").name == "window 7"
    assert fzk.object("house").name == "exterior walls"


def test_fzk_rooms_are_boxes_inside_the_house(fzk):
    walls = fzk.object("exterior walls").bounds
    for name in FZK_ROOMS:
        room = fzk.object(name)
        assert np.all(room.bounds[0] >= walls[0] - 0.01) and np.all(room.bounds[1] <= walls[1] + 0.01), name
        assert np.all(room.size > 1.0), name  # a real volume, not a flat marker
    kitchen, bath = fzk.object("kitchen"), fzk.object("bathroom")
    assert kitchen.center[1] < 5 < bath.center[1]  # kitchen south, bathroom north
    assert fzk.object("gallery").bounds[0, 2] > 2.5  # upper floor


def test_fzk_colours_are_the_ifc_materials(fzk):
    colours = {tuple(c) for c in np.unique(fzk.face_rgb, axis=0)}
    assert (224, 102, 28) in colours  # roof tiles 'Ziegel', IfcSurfaceStyleRendering #296660
    assert (255, 255, 255) in colours  # 'Anstrich' wall paint
    assert (246, 192, 115) in colours  # 'Kiefer' pine (window frames)
    roof = fzk.object("roof")
    assert tuple(np.median(fzk.face_rgb[roof.face_ids], axis=0)) != tuple(
        np.median(fzk.face_rgb[fzk.object("exterior walls").face_ids], axis=0))


def test_monastery_objects_and_counts(monastery):
    assert set(monastery.object_names) == MONASTERY_OBJECTS
    assert 120_000 < monastery.n_faces < 130_000  # ~125k
    for o in monastery.objects:
        assert len(o.face_ids) > 0, o.name
    for name in ("northeast pagoda", "northwest pagoda", "southeast pagoda", "southwest pagoda"):
        p = monastery.object(name)
        assert 25 < p.size[2] < 32, name  # tall and slim
        assert p.size[0] < 12 and p.size[1] < 12, name
    # z-up with the ground at 0: nothing but the sunken court below -0.1
    assert monastery.bounds[1, 2] == pytest.approx(28.6, abs=0.5)
    assert (monastery.vertices[:, 2] > -1.8).all()


def test_monastery_layout_matches_the_names(monastery):
    o = monastery.object
    assert o("north hall").center[1] > 15 and o("south hall").center[1] < -15
    assert o("main gate").center[0] > 35 and o("main temple").center[0] < -15
    assert o("northeast pagoda").center[0] > 0 and o("northeast pagoda").center[1] > 0
    assert o("southwest pagoda").center[0] < 0 and o("southwest pagoda").center[1] < 0
    assert o("north wall").center[1] > 30 and o("west wall").center[0] < -30
    for name in ("main gate", "torii", "main temple", "north hall", "south hall",
                 "north wall", "south wall", "west wall", "east wall"):
        assert o(name).front is not None, name
    assert np.allclose(o("main gate").front, (1, 0, 0))
    assert np.allclose(o("north hall").front, (0, -1, 0))  # faces the courtyard


def test_monastery_is_not_all_grey(monastery):
    colours = np.unique(monastery.face_rgb, axis=0)
    assert len(colours) >= 8
    spread = np.ptp(colours.astype(int), axis=1)
    assert spread.max() > 80  # some clearly coloured (red timber, lanterns)


@pytest.mark.parametrize("path", [FZK, MONASTERY], ids=["fzk_haus", "monastery"])
def test_requests_name_only_known_objects(path):
    from vlmplan.vlm.rules import parse_request

    scene = load_scene(path)
    assert 2 <= len(scene.requests) <= 4
    vocab = [(n, o.name) for o in scene.objects for n in o.names]
    for r in scene.requests:
        task = parse_request(r, vocab)
        names = [p.name for p in (*task.ordered, *task.unordered)]
        assert len(names) >= 2, r
        assert set(names) <= set(scene.object_names), r


@pytest.mark.parametrize("path", [FZK, MONASTERY], ids=["fzk_haus", "monastery"])
def test_flight_bounds_around_the_scene(path):
    scene = load_scene(path)
    fb = scene.flight_bounds
    assert fb is not None and fb[0, 2] >= 0.5
    labelled = scene.face_object >= 0
    pts = scene.vertices[scene.faces[labelled].ravel()]
    assert np.all(fb[0, :2] < pts.min(0)[:2]) and np.all(fb[1, :2] > pts.max(0)[:2])
    assert fb[1, 2] > pts.max(0)[2]


@pytest.mark.parametrize("name", ["fzk_haus", "monastery"])
def test_builtin_registry_resolves(name):
    from vlmplan.scenes import load_builtin, scene_names

    if name not in scene_names():
        pytest.skip(f"{name} not registered")
    scene = load_builtin(name)
    assert scene.name == name
    assert scene.n_faces == load_scene(DATA / f"{name}.glb").n_faces
    assert scene.description
