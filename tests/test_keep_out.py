"""vlmplan.keep_out: a keep-out located from the segmenter's masks once the judge confirms it,
its column, and a scene whose columns block the flight but never show in a picture."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import build_posts  # noqa: E402

import vlmplan as vp
from vlmplan.errors import TaskError
from vlmplan.geometry import collider
from vlmplan.keep_out import check_ends_outside, locate_keep_out, scene_with_columns
from vlmplan.prm import RoadmapConfig, build_roadmap
from vlmplan.render import Camera, render_view
from vlmplan.segment import make_segmenter
from vlmplan.vlm import Judgement

SHED_XY = np.array([[-2.5, -2.5], [2.5, 2.5]])


@pytest.fixture(scope="module")
def posts():
    scene = build_posts()
    return scene, build_roadmap(scene, RoadmapConfig(n_samples=250, seed=0))


def test_the_footprint_covers_the_object_and_its_margin(posts):
    scene, roadmap = posts
    judge = vp.make_vlm("oracle")
    v = locate_keep_out(scene, roadmap, vp.KeepOut("shed", 6.0), judge, make_segmenter("ground-truth"), 64, 0.5)
    np.testing.assert_allclose(v.footprint, SHED_XY + [[-6.0], [6.0]], atol=0.3)
    assert 1 <= v.calls <= 3 and judge.usage.calls == v.calls
    assert v.z_range[0] < 1.0 and v.z_range[1] > 14.0


class _Never:
    """A judge that never sees anything (a keep-out that is not there, or a wrong name)."""

    spec, needs_scene = "never", False

    def __init__(self):
        self.usage = vp.make_vlm("oracle").usage

    def judge_many(self, queries, scene=None, mode="batched", progress=None):
        self.usage.add(calls=len(queries))
        return [[Judgement(p.name, False, False, "not seen") for p in q.pois] for q in queries]


def test_a_keep_out_the_judge_never_confirms_is_one_line(posts):
    scene, roadmap = posts
    with pytest.raises(TaskError, match="does not confirm it"):
        locate_keep_out(scene, roadmap, vp.KeepOut("shed", 6.0), _Never(), make_segmenter("ground-truth"), 64, 0.5)


def test_columns_block_the_flight_and_are_never_seen(posts):
    scene, roadmap = posts
    v = locate_keep_out(scene, roadmap, vp.KeepOut("shed", 6.0), vp.make_vlm("oracle"),
                        make_segmenter("ground-truth"), 64, 0.5)
    walled = scene_with_columns(scene, [v])
    assert walled.render_identity == scene.render_identity
    cam = Camera.look_at(np.array([0.0, 20.0, 6.0]), np.array([0.0, 0.0, 2.0]), fov_y_deg=60.0, width=96, height=72)
    a, b = render_view(scene, cam), render_view(walled, cam)
    np.testing.assert_array_equal(a.object_id, b.object_id)
    np.testing.assert_allclose(a.depth, b.depth, rtol=1e-6)
    inside = np.array([[7.0, 0.0, 5.0], [0.0, 7.0, 12.0]])  # in the column: beside and high above the shed
    assert collider(scene).points_free(inside, 0.5).all() and not collider(walled).points_free(inside, 0.5).any()
    assert not collider(walled).segments_free(np.array([[0.0, 12.0, 8.0]]), np.array([[0.0, -12.0, 8.0]]), 0.5)[0]
    with pytest.raises(TaskError, match="lies within keep-out 'shed'"):
        check_ends_outside([v], (np.array([0.0, 8.0, 1.5]), None))
    check_ends_outside([v], (scene.home, None))


class _PostsForTheShed:
    """The ground-truth segmenter, but asked for the shed in a view that also shows a post, it
    grounds the post instead (saliency 0.6: a confident mistake, as the sim segmenter makes)."""

    spec, needs_judgement = "posts-for-the-shed", False

    def __init__(self):
        self.gt = make_segmenter("ground-truth")

    def segment(self, view, poi_name, scene=None, judgement=None, view_index=None):
        seg = self.gt.segment(view, poi_name, scene, judgement, view_index)
        if poi_name != "shed":
            return seg
        for post in ("red post", "blue post"):
            other = self.gt.segment(view, post, scene, judgement, view_index)
            if other.area > 0:
                return dataclasses.replace(other, saliency=0.6)
        return seg


def test_masks_of_another_object_stay_out_of_the_located_box(posts):
    """Most views ground the shed on a post; the fit is anchored on the views the judge confirmed
    (the most salient, the shed's own), so the posts 14 m away do not stretch the footprint."""
    scene, roadmap = posts
    v = locate_keep_out(scene, roadmap, vp.KeepOut("shed", 6.0), vp.make_vlm("oracle"), _PostsForTheShed(), 64, 0.5)
    np.testing.assert_allclose(v.footprint, SHED_XY + [[-6.0], [6.0]], atol=0.3)


class _BlindOnTheRoadmap:
    """The oracle, but it makes out nothing from a roadmap node (every view from there is too far,
    as for a thin anchor chain): only views from elsewhere can confirm."""

    spec, needs_scene = "blind-on-the-roadmap", True

    def __init__(self, nodes):
        self.oracle, self.nodes = vp.make_vlm("oracle"), np.asarray(nodes, float)
        self.usage = self.oracle.usage

    def judge_many(self, queries, scene=None, mode="batched", progress=None):
        out = self.oracle.judge_many(queries, scene=scene, mode=mode)
        on = [np.linalg.norm(self.nodes - np.asarray(q.position, float), axis=1).min() < 1e-6 for q in queries]
        return [[Judgement(j.poi, False, False, "too far") if o else j for j in js] for js, o in zip(out, on)]


def test_a_keep_out_turned_down_from_the_roadmap_is_confirmed_from_close_by(posts):
    scene, roadmap = posts
    judge = _BlindOnTheRoadmap(roadmap.nodes)
    v = locate_keep_out(scene, roadmap, vp.KeepOut("shed", 2.0), judge, make_segmenter("ground-truth"), 64, 0.5,
                        confirm=3, rounds=1)
    assert v.calls == judge.usage.calls == 6, "three noes from the roadmap, then three views from close by"
    np.testing.assert_allclose(v.footprint, SHED_XY + [[-2.0], [2.0]], atol=0.3)
