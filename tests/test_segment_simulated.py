"""The ``sim`` segmenter (vlmplan.segment.simulated): ground-truth masks with a real segmenter's
mistakes at the stated rates, the same mask for the same view, and the default for sim: judges."""

from __future__ import annotations

import numpy as np
import pytest

from vlmplan.errors import SegmenterError
from vlmplan.render import six_views
from vlmplan.scenes import load_scene
from vlmplan.segment import default_segmenter_spec, make_segmenter


@pytest.fixture(scope="module")
def harbor_views():
    scene = load_scene("harbor")
    rng = np.random.default_rng(0)
    views = [v for _ in range(50) for v in six_views(scene, rng.uniform(*scene.flight_bounds), 48)]
    return scene, views


def _kinds(scene, views, sim):
    gt = make_segmenter("ground-truth")
    out = {"same": 0, "bleed": 0, "wrong": 0, "phantom": 0, "absent": 0, "other_in_view": 0}
    for v in views:
        for o in scene.objects:
            a, b = gt.segment(v, o.name, scene), sim.segment(v, o.name, scene)
            others = bool(((v.object_id >= 0) & (v.object_id != o.index)).any())
            if a.area == 0:
                if others:
                    out["phantom" if b.area else "absent"] += 1
                continue
            out["other_in_view"] += others
            if np.array_equal(a.mask, b.mask):
                out["same"] += 1
            elif b.area > a.area and (b.mask & a.mask).sum() == a.area:
                out["bleed"] += 1
                assert b.saliency == pytest.approx(a.saliency * sim.bleed_saliency)
            else:
                out["wrong"] += 1
                assert not (b.mask & a.mask).any()  # another object's pixels, none of this one's
    return out


def test_mistakes_come_at_about_the_stated_rates(harbor_views):
    scene, views = harbor_views
    sim = make_segmenter("sim")
    k = _kinds(scene, views, sim)
    seen = k["same"] + k["bleed"] + k["wrong"]
    assert abs(k["bleed"] / seen - sim.bleed_rate * (1 - sim.wrong_rate)) < 0.05, k
    assert abs(k["wrong"] / k["other_in_view"] - sim.wrong_rate) < 0.03, k
    assert abs(k["phantom"] / (k["phantom"] + k["absent"]) - sim.phantom_rate) < 0.03, k
    assert k["phantom"] > 0 and k["wrong"] > 0 and k["bleed"] > 0


def test_the_same_view_gets_the_same_mask_and_the_seed_changes_the_draws(harbor_views):
    scene, views = harbor_views
    a, b, c = make_segmenter("sim"), make_segmenter("sim"), make_segmenter("sim", seed=7)
    diff = 0
    for v in views[:120]:
        for o in scene.objects:
            sa, sb, sc = a.segment(v, o.name, scene), b.segment(v, o.name, scene), c.segment(v, o.name, scene)
            assert np.array_equal(sa.mask, sb.mask) and sa.saliency == sb.saliency
            diff += not np.array_equal(sa.mask, sc.mask)
    assert diff > 0


def test_a_phantom_mask_is_a_confident_mistake(harbor_views):
    scene, views = harbor_views
    sim = make_segmenter("sim", phantom_rate=1.0)
    got = [sim.segment(v, "boat", scene) for v in views if not (v.object_id == scene.object("boat").index).any()
           and (v.object_id >= 0).any()]
    assert got and all(s.area > 0 and s.saliency == sim.phantom_saliency > 0.5 for s in got)


def test_registry_default_and_a_scene_without_objects():
    assert default_segmenter_spec("sim:gpt-4o") == "sim"
    assert default_segmenter_spec("oracle") == "ground-truth"
    assert make_segmenter("sim").spec == "sim"
    from vlmplan.scene import Scene

    bare = Scene("bare", np.zeros((3, 3)), np.array([[0, 1, 2]]), np.zeros((1, 3), np.uint8), np.full(1, -1, np.int32))
    with pytest.raises(SegmenterError, match="the sim segmenter needs annotated objects"):
        make_segmenter("sim").check_scene(bare)
