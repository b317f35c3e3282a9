"""The oracle's rule-based request parser (vlmplan.vlm.rules via make_vlm("oracle").extract)."""

from __future__ import annotations

import importlib.util

import pytest
import trimesh

from vlmplan.errors import ExtractionError, TaskError
from vlmplan.scenes import SceneBuilder, data_dir, load_builtin, scene_entry, scene_names
from vlmplan.task import POI, Task
from vlmplan.vlm import make_vlm
from vlmplan.vlm.rules import parse_request


def builtin_or_skip(name: str):
    """The built-in scene, or a skip that says exactly what is missing."""
    entry = scene_entry(name)
    if entry.builder and importlib.util.find_spec(f"vlmplan.scenes.{entry.builder}") is None:
        pytest.skip(f"scene {name!r}: builder module vlmplan.scenes.{entry.builder} does not exist yet")
    if entry.data_file and not (data_dir() / entry.data_file).exists():
        pytest.skip(f"scene {name!r}: data file {data_dir() / entry.data_file} does not exist yet")
    return load_builtin(name)


def T(ordered=(), unordered=()):
    return Task(tuple(POI(n, r) for n, r in ordered), tuple(POI(n, r) for n, r in unordered))


# The intended Task of each built-in example request, written by reading the sentence (names are
# the scenes' canonical object names). Rule: order words make every clause up to the last one that
# carries an order word ordered; a later clause joined by plain "and" is unordered.
EXPECTED = {
    "harbor": {
        "first check the American flag, then fly over the boat, and finally look at the lighthouse from the front":
            T([("flag", "arbitrary"), ("boat", "over"), ("lighthouse", "in_front")]),
        "go around the lighthouse, then fly over the pier and check the sailboat":
            T([("lighthouse", "around"), ("pier", "over")], [("sailboat", "arbitrary")]),
        "look at the warehouse from the front and then fly over the boat":
            T([("warehouse", "in_front"), ("boat", "over")]),
    },
    "stadium": {
        "fly inside the stadium and look at the goal from the front":
            T((), [("stadium", "inside"), ("goal", "in_front")]),
        "first fly over the field, then check the scoreboard, and finally go around the stadium":
            T([("field", "over"), ("scoreboard", "arbitrary"), ("stadium", "around")]),
        "look at the away goal from the front, then fly over the field":
            T([("away goal", "in_front"), ("field", "over")]),
    },
    "lab": {
        "look at the robot's logo from the front, then inspect the door":
            T([("logo", "in_front"), ("door", "arbitrary")]),
        "first fly over the robot, then check the whiteboard, and finally look at the door from the front":
            T([("robot", "over"), ("whiteboard", "arbitrary"), ("door", "in_front")]),
        "go around the table and then check the shelf":
            T([("table", "around"), ("shelf", "arbitrary")]),
    },
    "fzk_haus": {
        "first look at the front door from the front, then fly over the roof":
            T([("front door", "in_front"), ("roof", "over")]),
        "fly around the house and look at the terrace door from the front":
            T((), [("exterior walls", "around"), ("terrace door", "in_front")]),
        "look at the kitchen west window from the front, then at the office west window from the front, "
        "then fly over the roof":
            T([("window 7", "in_front"), ("window 6", "in_front"), ("roof", "over")]),
    },
    "monastery": {
        "first look at the main gate from the front, then fly over the main temple":
            T([("main gate", "in_front"), ("main temple", "over")]),
        "fly around the northeast pagoda, then inspect the north wall from the front":
            T([("northeast pagoda", "around"), ("north wall", "in_front")]),
        "inspect the south hall from the front and then fly over the southwest temple":
            T([("south hall", "in_front"), ("southwest temple", "over")]),
    },
    "bridge": {
        "first fly over the bridge, then look at the west pier from the front":
            T([("bridge", "over"), ("west pier", "in_front")]),
        "go around the east pier and then check the truck":
            T([("east pier", "around"), ("truck", "arbitrary")]),
        "fly over the river, then inspect the steel truss, and finally look at the boat from the front":
            T([("river", "over"), ("bridge", "arbitrary"), ("boat", "in_front")]),
    },
    "ship_hull": {
        "first look at the bow from the front, then go around the propeller, and finally inspect the rudder":
            T([("bow", "in_front"), ("propeller", "around"), ("rudder", "arbitrary")]),
        "fly over the anchor, then check the anchor chain and look at the hull":
            T([("anchor", "over"), ("anchor chain", "arbitrary")], [("hull", "arbitrary")]),
        "check the propeller, then fly over the anchor":
            T([("propeller", "arbitrary"), ("anchor", "over")]),
    },
    "city_block": {
        "first check the water tank, then go around the crane, and finally look at the clock tower from the front":
            T([("water tank", "arbitrary"), ("crane", "around"), ("clock tower", "in_front")]),
        "fly over the red car, then inspect the skyscraper":
            T([("red car", "over"), ("skyscraper", "arbitrary")]),
        "go around the clock tower, then fly over the fountain and check the construction site":
            T([("clock tower", "around"), ("fountain", "over")], [("construction site", "arbitrary")]),
    },
}


@pytest.mark.parametrize("name", scene_names())
def test_builtin_requests_parse_to_scene_objects(name):
    scene = builtin_or_skip(name)
    assert scene.requests, f"scene {name!r} has no example requests"
    oracle = make_vlm("oracle")
    for request in scene.requests:
        task = oracle.extract(request, scene=scene)
        for poi in task.pois:
            assert poi.name in scene.object_names, (request, poi.name)
        if request in EXPECTED.get(name, {}):
            assert task == EXPECTED[name][request], (request, task.describe())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_expectations_are_current(name):
    """Every request we wrote an expectation for is still one of the scene's requests, and every
    request of the scene has an expectation (a changed request needs a re-read)."""
    scene = builtin_or_skip(name)
    assert set(EXPECTED[name]) == set(scene.requests)


# ---- generic requests on a toy vocabulary -------------------------------------------------------

VOCAB = [("water tank", "water tank"), ("tank", "water tank"), ("crane", "crane"), ("hangar", "hangar"),
         ("goal", "goal"), ("away goal", "away goal"), ("red car", "car"), ("car", "car")]


@pytest.mark.parametrize("text, expected", [
    ("fly over the crane", T((), [("crane", "over")])),
    ("look at the crane", T((), [("crane", "arbitrary")])),
    ("fly inside the hangar", T((), [("hangar", "inside")])),
    ("fly into the hangar", T((), [("hangar", "inside")])),
    ("look at the crane from the front", T((), [("crane", "in_front")])),
    ("inspect the front of the crane", T((), [("crane", "in_front")])),
    ("circle the crane", T((), [("crane", "around")])),
    ("orbit the water tank", T((), [("water tank", "around")])),
    ("hover above the tank", T((), [("water tank", "over")])),
    ("Fly OVER the Water Tank!", T((), [("water tank", "over")])),
    ("photograph the crane, the tank and the hangar",
     T((), [("crane", "arbitrary"), ("water tank", "arbitrary"), ("hangar", "arbitrary")])),
    ("first inspect the tank, then circle the crane",
     T([("water tank", "arbitrary"), ("crane", "around")])),
    ("circle the crane after that fly over the hangar",
     T([("crane", "around"), ("hangar", "over")])),
    ("check the hangar, next the crane, finally fly over the tank",
     T([("hangar", "arbitrary"), ("crane", "arbitrary"), ("water tank", "over")])),
    ("first check the crane, then the hangar, and also look at the red car",
     T([("crane", "arbitrary"), ("hangar", "arbitrary")], [("car", "arbitrary")])),
    ("look at the crane before the hangar", T([("crane", "arbitrary"), ("hangar", "arbitrary")])),
    ("look at the crane after the hangar", T([("hangar", "arbitrary"), ("crane", "arbitrary")])),
    ("after the hangar, look at the crane", T([("hangar", "arbitrary"), ("crane", "arbitrary")])),
    ("fly over the tank before landing", T([("water tank", "over")])),
    ("look at the away goal from the front", T((), [("away goal", "in_front")])),  # longest name wins
    ("look at the goal from the front", T((), [("goal", "in_front")])),
    ("check the cranes", T((), [("crane", "arbitrary")])),  # plural
])
def test_generic_requests(text, expected):
    got = parse_request(text, VOCAB)
    assert got == expected, got.describe()


def _toy_scene():
    b = SceneBuilder("toy")
    b.add(trimesh.creation.box((2, 2, 2)), object="crate")
    b.add(trimesh.creation.box((1, 1, 6)).apply_translation((6, 0, 3)), object="mast")
    b.annotate("crate", aliases=("wooden box", "box"), front=(1, 0, 0))
    b.annotate("mast", aliases=("antenna mast",))
    return b.build()


def test_oracle_extract_uses_scene_names_and_aliases():
    scene = _toy_scene()
    oracle = make_vlm("oracle")
    t = oracle.extract("first fly over the wooden box, then circle the antenna mast", scene=scene)
    assert t == T([("crate", "over"), ("mast", "around")])
    calls = oracle.usage.calls
    t = oracle.extract("look at the box from the front", scene=scene)
    assert t == T((), [("crate", "in_front")]) and oracle.usage.calls == calls + 1


def test_oracle_extract_from_scene_hint():
    t = make_vlm("oracle").extract("fly over the pier, then look at the boat", scene_hint=["pier", "boat"])
    assert t == T([("pier", "over"), ("boat", "arbitrary")])


# ---- what it does not understand ------------------------------------------------------------

@pytest.mark.parametrize("text, match", [
    ("inspect the crane but not the tank", "negation"),
    ("fly over everything except the hangar", "negation"),
    ("don't look at the crane", "negation"),
    ("fly over the helicopter", "no known object in 'fly over the helicopter'"),
    ("check the crane with the hangar behind it", "several objects"),
    ("look at the crane, then fly over the crane", "named twice"),
    ("", "empty"),
    ("?!", "empty"),
    ("then", "no known object"),
])
def test_unparseable_requests(text, match):
    with pytest.raises(ExtractionError, match=match) as e:
        parse_request(text, VOCAB)
    assert isinstance(e.value, TaskError)


def test_unknown_object_error_lists_the_objects():
    with pytest.raises(ExtractionError) as e:
        make_vlm("oracle").extract("fly over the helicopter", scene=_toy_scene())
    assert "crate" in str(e.value) and "mast" in str(e.value)


def test_no_vocabulary():
    with pytest.raises(ExtractionError, match="object names"):
        make_vlm("oracle").extract("fly over the crane")
