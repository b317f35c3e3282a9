"""The six procedural built-in scenes: they build, deterministically and quickly, with annotated
objects, example requests that name only their own objects, textures where it matters, and
flight bounds with room to fly."""

from __future__ import annotations

import hashlib
import importlib
import re

import numpy as np
import pytest

from vlmplan.scenes import load_builtin

PROCEDURAL = ("harbor", "stadium", "lab", "bridge", "ship_hull", "city_block")
CONNECTORS = r",|\bfirst\b|\bthen\b|\band\b|\bfinally\b|\bafter that\b"
RELATION_WORDS = (r"\bover\b", r"\binside\b", r"\bin front\b|\bfrom the front\b", r"\baround\b")


@pytest.fixture(scope="module", params=PROCEDURAL)
def scene(request):
    return load_builtin(request.param)


def _digest(scene) -> str:
    """A digest of the arrays, compared only between two builds in the same process (the same CPU
    and libraries, so exact by construction); across machines the scenes are checked against
    tests/data/scene_refs/ with tolerances (tests/test_scenes_registry.py)."""
    h = hashlib.sha1()
    for a in (scene.vertices, scene.faces, scene.face_rgb, scene.face_object):
        h.update(np.ascontiguousarray(a).tobytes())
    for t in scene.textures:
        h.update(t.tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("name", PROCEDURAL)
def test_build_is_deterministic(name):
    """Build times are measured by `vlmplan bench plan`, not asserted here."""
    module = importlib.import_module(f"vlmplan.scenes.{name}")
    again = module.build()
    assert _digest(again) == _digest(load_builtin(name))
    assert again.requests == load_builtin(name).requests


def test_triangle_budget(scene):
    if scene.name == "city_block":
        assert scene.n_faces >= 500_000
    else:
        assert 1_000 < scene.n_faces < 60_000


def test_objects_are_annotated_and_inside_the_mesh(scene):
    assert 4 <= len(scene.objects) <= 8
    lo, hi = scene.bounds
    all_names = [n for o in scene.objects for n in o.names]
    assert len(all_names) == len(set(all_names)), "a name or alias is shared by two objects"
    for o in scene.objects:
        assert len(o.face_ids) > 0
        assert np.isfinite(o.bounds).all()
        assert (o.bounds[0] >= lo - 1e-9).all() and (o.bounds[1] <= hi + 1e-9).all()
        assert (o.size > 0).all()
        assert o.aliases, f"{o.name} has no aliases"
        assert all(a == a.lower() for a in o.aliases)
        assert (scene.face_object[o.face_ids] == o.index).all()
        if o.front is not None:
            assert np.isclose(np.linalg.norm(o.front), 1.0)


def test_requests_name_only_known_objects(scene):
    names = sorted({n for o in scene.objects for n in o.names}, key=len, reverse=True)
    assert 2 <= len(scene.requests) <= 3
    for req in scene.requests:
        text = req.lower()
        assert any(re.search(rf"\b{re.escape(n)}\b", text) for n in names), req
        for clause in filter(None, (c.strip() for c in re.split(CONNECTORS, text))):
            assert any(re.search(rf"\b{re.escape(n)}\b", clause) for n in names), f"{clause!r} in {req!r}"
            assert sum(bool(re.search(w, clause)) for w in RELATION_WORDS) <= 1, clause
            assert scene.find_object(clause) is not None


def test_flight_bounds_have_free_space(scene):
    fb = scene.flight_bounds
    assert fb is not None and fb.shape == (2, 3) and (fb[1] > fb[0]).all()
    lo, hi = scene.bounds
    grow = 0.25 * scene.diagonal
    assert (fb[0] >= lo - grow).all() and (fb[1] <= hi + grow).all()
    overlap = np.clip(np.minimum(fb[1], hi) - np.maximum(fb[0], lo), 0, None).prod()
    assert overlap >= 0.5 * (fb[1] - fb[0]).prod()
    n = 200 if scene.n_faces > 100_000 else 500
    pts = np.random.default_rng(0).uniform(fb[0], fb[1], (n, 3))
    _, dist, _ = scene.mesh.nearest.on_surface(pts)
    assert np.mean(dist > 0.5) >= 0.3


def test_textures_are_valid(scene):
    if scene.name != "ship_hull":  # the hull's markings are geometry, not a texture
        assert scene.face_texture is not None and scene.textures
    for t in scene.textures:
        assert t.dtype == np.uint8 and t.ndim == 3 and t.shape[2] == 3
    if scene.face_texture is not None:
        tex = scene.face_texture >= 0
        uv = scene.face_uv[tex]
        assert np.isfinite(uv).all() and uv.min() >= -1e-6 and uv.max() <= 1 + 1e-6
        assert scene.face_texture.max() < len(scene.textures)


@pytest.mark.parametrize("name, obj", [("harbor", "flag"), ("lab", "logo"), ("stadium", "field"),
                                       ("stadium", "scoreboard"), ("city_block", "clock tower")])
def test_key_objects_are_textured(name, obj):
    sc = load_builtin(name)
    o = sc.object(obj)
    assert (sc.face_texture[o.face_ids] >= 0).any()


def test_us_flag_texture():
    from vlmplan.scenes._textures import us_flag

    img = us_flag(260)[::-1].astype(int)  # upright
    h, w, _ = img.shape
    assert abs(w / h - 1.9) < 0.02
    col = img[:, int(0.9 * w)]  # a column through the stripes only
    red = (col[:, 0] > 150) & (col[:, 1] < 80)
    stripes = np.count_nonzero(np.diff(red.astype(int)) != 0) + 1
    assert stripes == 13 and red[2] and red[-3]  # red at top and bottom
    canton = img[: int(7 / 13 * h) - 2, : int(0.76 * h) - 2]
    assert (canton[..., 2] > canton[..., 0]).mean() > 0.5  # mostly blue
    assert ((canton > 230).all(-1)).mean() > 0.05  # with white stars


def test_lab_room_is_closed_and_the_drone_flies_inside():
    sc = load_builtin("lab")
    fb = sc.flight_bounds
    centre = fb.mean(axis=0)
    d = np.random.default_rng(1).normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    hits = sc.mesh.ray.intersects_any(np.repeat(centre[None], len(d), 0), d)
    assert hits.all()
    assert fb[1, 2] - fb[0, 2] < 4.0 and (fb[1] - fb[0])[:2].prod() < 100.0
    robot = sc.object("robot")
    assert 0.6 < robot.size[0] < 1.1


def test_stadium_contains_its_field():
    sc = load_builtin("stadium")
    st, field = sc.object("stadium").bounds, sc.object("field").bounds
    assert (st[0, :2] < field[0, :2]).all() and (st[1, :2] > field[1, :2]).all()
    assert 140 < st[1, 0] - st[0, 0] < 160 and 100 < st[1, 1] - st[0, 1] < 120


def test_ship_hull_is_underwater():
    sc = load_builtin("ship_hull")
    assert sc.medium == "water" and sc.water_level is not None
    assert sc.flight_bounds[1, 2] <= sc.water_level
    hull = sc.object("hull")
    assert hull.bounds[0, 2] < sc.water_level < hull.bounds[1, 2]
    assert 55 < hull.size[0] < 65
    assert sc.object("sea floor").bounds[0, 2] < sc.flight_bounds[0, 2]
