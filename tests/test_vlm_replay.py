"""Replay transcripts that survive another machine (vlmplan.vlm.replay, the keys of vlmplan.vlm.types).

A transcript recorded on one machine must replay on another whose geometry and renders differ in
last bits (another CPU's SIMD sin/cos, another library version). Keys name what was asked (the
scene's render identity, the camera poses to a millimetre, the prompt), not the pixels; each hit's
image is compared with the recorded thumbnail, so a scene that really changed is a clear miss.

The judge here is vlmplan.testing.OracleServer (answers from the annotated scene: a stand-in, not a
VLM) behind the real ``openai:`` backend, so the transcript is the one a real model would leave.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from vlmplan.vlm.replay import PHOTO_POSITION_MM, photo_pose
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from scene_reference import compare, load_reference, perturbed  # noqa: E402

import vlmplan as vp
from vlmplan.errors import ReplayMiss
from vlmplan.scenes import load_scene
from vlmplan.testing import OracleServer
from vlmplan.vlm.cache import write_transcript

CONFIG = vp.PlanConfig.from_dict(dict(roadmap={"n_samples": 250}, perceive={"render_size": 64}))


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """harbor's first request planned through openai: against the oracle server, its transcript."""
    scene = load_scene("harbor")
    with OracleServer(scene) as server, server.watching():
        plan = vp.plan(scene, scene.requests[0], vlm="openai:oracle", base_url=server.base_url, api_key="k",
                       segmenter="ground-truth", config=CONFIG, progress=False, cache=False)
    path = write_transcript(tmp_path_factory.mktemp("rec") / "transcript.jsonl", plan.vlm.backend_id,
                            plan.vlm.transcript, plan.vlm.image_size)
    return scene, plan, path


def _replay(scene, path):
    return vp.plan(scene, load_scene("harbor").requests[0], vlm=f"replay:{path}", segmenter="ground-truth",
                   config=CONFIG, progress=False)


def test_the_recording_has_judge_images_and_what_they_asked(recorded):
    _, plan, path = recorded
    rows = [json.loads(x) for x in path.read_text().splitlines()]
    assert rows[0]["transcript"] == 2
    judged = [r for r in rows[1:] if r["kind"] == "judge"]
    assert len(judged) >= 3 and len(judged) == plan.metrics["vlm"]["calls"] - 1  # one extraction
    for r in judged:
        assert len(r["asked"]) == len(r["images"]) == 1 and "at_mm" in r["asked"][0]


def test_a_transcript_replays_after_every_vertex_moves_by_1e_9(recorded):
    """The issue's check: 1e-9 relative on every vertex (more than another CPU changes); the scene
    check passes, the replay hits every recorded answer and flies the same waypoints."""
    scene, plan, path = recorded
    moved = perturbed(scene, 1e-9)
    assert not np.array_equal(moved.vertices, scene.vertices)
    assert not compare(moved, load_reference("harbor"))
    again = _replay(moved, path)
    recorded_keys = {json.loads(x)["key"] for x in path.read_text().splitlines()[1:]}
    assert {e["key"] for e in again.vlm.transcript} == recorded_keys  # 100% hits, none left over
    assert again.vlm.usage.calls == len(recorded_keys)
    np.testing.assert_allclose(again.smoothed.positions, plan.smoothed.positions, atol=1e-6)


def test_pixel_keys_would_miss_where_asked_keys_hit(recorded):
    """1e-6 relative (a tenth of a millimetre on harbor) changes rendered pixels, so the old pixel
    keys miss; the keys of what was asked still hit every recorded answer."""
    scene, plan, path = recorded
    moved = perturbed(scene, 1e-6, seed=1)
    again = _replay(moved, path)
    recorded_entries = [json.loads(x) for x in path.read_text().splitlines()[1:]]

    def split(entries):  # six-view and extraction keys; the flown camera's photos apart
        photo = [e for e in entries if len(e.get("asked") or []) == 1 and photo_pose(e["asked"][0])]
        return {e["key"] for e in entries if e not in photo}, photo

    keys, photos = split(list(again.vlm.transcript))
    keys0, photos0 = split(recorded_entries)
    assert keys == keys0 and len(photos) == len(photos0) > 0  # every photo hit a recorded one (or it would miss)
    for e in photos:  # a flown pose comes out of an optimisation: it may move by a hair, never more than 1 cm
        _, pos, _ = photo_pose(e["asked"][0])
        assert min(np.abs(photo_pose(r["asked"][0])[1] - pos).max() for r in photos0) <= PHOTO_POSITION_MM
    np.testing.assert_allclose(again.smoothed.positions, plan.smoothed.positions, atol=1e-3)
    from vlmplan.vlm.prompts import judge_calls
    from vlmplan.vlm.types import JudgeQuery
    from vlmplan.render import six_views

    pos = plan.smoothed.positions[len(plan.smoothed.positions) // 2]
    pois = tuple(plan.task.pois)
    a = judge_calls(JudgeQuery(tuple(six_views(scene, pos, 64)), pois), image_size=64)[0][0]
    b = judge_calls(JudgeQuery(tuple(six_views(moved, pos, 64)), pois), image_size=64)[0][0]
    assert a.key("x") == b.key("x")
    assert a.pixel_key("x") != b.pixel_key("x")


def test_a_changed_scene_is_a_clear_miss_not_an_answer_for_another_picture(recorded):
    """The scene repainted (same faces, so the same render identity, the same roadmap and the same
    viewpoints): the keys match, but the recorded images no longer show this scene, so the replay
    stops and says so instead of answering for another picture."""
    scene, _, path = recorded
    repainted = dataclasses.replace(scene, face_rgb=(255 - scene.face_rgb).astype(np.uint8),
                                    textures=tuple((255 - t).astype(np.uint8) for t in scene.textures))
    assert repainted.render_identity == scene.render_identity
    with pytest.raises(ReplayMiss, match="differs from this render"):
        _replay(repainted, path)


def test_a_photo_hits_the_same_question_from_within_a_centimetre_only(tmp_path):
    """The fallback for the flown camera's photos: the same question from a pose a few millimetres
    off hits; 2 cm off, or another question from the same pose, is a clear miss."""
    from vlmplan.errors import ReplayMiss
    from vlmplan.vlm.replay import ReplayVLM
    from vlmplan.vlm.types import Prompt

    def asked(x_mm):
        return (f"vlmplan-render-1 scene s1 composite of 1 at 64px; camera fov 50.000 64x48 at_mm [{x_mm}, 0, 500] "
                "R_1e6 [1000000, 0, 0, 0, 1000000, 0, 0, 0, 1000000]")

    rec = Prompt("sys", "POIs to judge from this point: flag", (np.zeros((4, 4, 3), np.uint8),), asked=(asked(1000),))
    path = tmp_path / "t.jsonl"
    path.write_text(json.dumps({"transcript": 2, "backend": "b"}) + "\n" + json.dumps(
        {"key": rec.key("b"), "kind": "judge", "reply": "yes", "asked": list(rec.asked)}) + "\n")
    vlm = ReplayVLM(path)
    assert vlm.complete(dataclasses.replace(rec, asked=(asked(1004),)))[0] == "yes"
    with pytest.raises(ReplayMiss):
        vlm.complete(dataclasses.replace(rec, asked=(asked(1020),)))
    with pytest.raises(ReplayMiss):
        vlm.complete(dataclasses.replace(rec, text="POIs to judge from this point: boat", asked=(asked(1000),)))
    assert photo_pose("vlmplan-render-1 scene s1 composite of 6 at 64px; +X fov 90.000 64x64 at_mm [0, 0, 0]") is None
