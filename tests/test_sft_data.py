"""sft-data on a mesh the project never saw: labels agree with an independent recomputation of the
paper's IV-A definitions from the boxes as built (not vlmplan.relations), balance per relation,
the record's prompt is the one the judge sends, the answer parses, and the formats and manifest."""

from __future__ import annotations

import base64
import io
import json

import numpy as np
import pytest
from PIL import Image

from sft_scene import BOXES, write_depot
from vlmplan.render import six_views
from vlmplan.scenes import load_scene
from vlmplan.sft import SftDataConfig, generate_sft_data, prompt_parts, read_jsonl
from vlmplan.task import POI
from vlmplan.vlm.base import JudgeQuery
from vlmplan.vlm.parse import parse_judge_reply
from vlmplan.vlm.prompts import judge_calls

CFG = SftDataConfig(points=24, render_size=32, image_size=32, seed=3)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sft_data")
    glb = write_depot(tmp)
    manifest = generate_sft_data([str(glb)], tmp / "data", CFG, fmt="both", progress=False)
    return tmp / "data", glb, manifest


def independent_truth(p, name, relation) -> bool:
    """Paper IV-A, written out again from the boxes as built (tests/sft_scene.py)."""
    lo, hi, front = BOXES[name]
    c, size = (lo + hi) / 2, hi - lo
    r = np.linalg.norm(size) / 2
    near = np.linalg.norm(p - c) <= r / np.sin(np.radians(15.0) / 2)
    inside = bool(np.all(p >= lo) and np.all(p <= hi))
    if relation == "inside":
        return inside and near
    if relation == "around":
        return (not inside) and near
    if relation == "over":
        g = 0.05 * size[:2]
        return bool(p[2] > hi[2] and np.all(p[:2] >= lo[:2] - g) and np.all(p[:2] <= hi[:2] + g) and near)
    assert relation == "in_front" and front is not None
    f = front / np.linalg.norm(front)
    v = p - c
    along = float(v @ f)
    half = 0.5 * float(np.abs(f) @ size)
    angle = np.degrees(np.arccos(np.clip(along / np.linalg.norm(v), -1, 1)))
    return along > half and angle <= 45.0 + 1e-9 and not inside and near


def test_labels_agree_with_independent_truth(data):
    d, _, manifest = data
    rows = read_jsonl(d / "labels.jsonl")
    assert len(rows) == manifest["records"] > 20
    agree = [independent_truth(np.array(r["position"]), r["object"], r["relation"]) == r["label"] for r in rows]
    assert np.mean(agree) >= 0.99, f"{sum(agree)} of {len(agree)} labels agree"
    assert all(agree)  # in fact every one


def test_balanced_per_relation_and_every_relation_present(data):
    d, _, manifest = data
    rows = read_jsonl(d / "labels.jsonl")
    for rel in CFG.relations:
        lab = [r["label"] for r in rows if r["relation"] == rel]
        assert lab and sum(lab) == len(lab) - sum(lab), rel
        assert manifest["counts"][rel] == {"records": len(lab), "positive": sum(lab), "negative": len(lab) - sum(lab)}
    assert manifest["datapoints"] == CFG.points and manifest["images"] == 6 * CFG.points
    assert {r["scene"] for r in rows} == {"depot"}
    pos = np.array([r["position"] for r in rows])
    lo, hi = np.array([-18, -18, 0.8]), np.array([18, 18, 16])
    assert np.all((pos >= lo) & (pos <= hi))  # inside the flight region


def test_record_prompt_is_the_judge_prompt(data):
    d, glb, _ = data
    scene = load_scene(glb)
    recs = read_jsonl(d / "hf.jsonl")
    for rec in recs[:: max(1, len(recs) // 4)]:
        views = six_views(scene, rec["position"], CFG.render_size)
        (prompt, parser), = judge_calls(JudgeQuery(tuple(views), (POI(rec["poi"], rec["relation"]),), None,
                                                   tuple(rec["position"])), "per_poi", CFG.image_size)
        system, text, images, answer = prompt_parts(rec["messages"])
        assert system == prompt.system and text == prompt.text
        assert images == [rec["composite"]]
        saved = np.asarray(Image.open(d / images[0]).convert("RGB"))
        assert np.array_equal(saved, prompt.images[0])
        for path, v in zip(rec["images"], views):
            assert np.array_equal(np.asarray(Image.open(d / path).convert("RGB")), v.rgb)
        j, = parser(answer)  # the answer is a reply the toolkit parses
        assert j.relation_ok == rec["label"] and j.visible == rec["visible"]
        assert parse_judge_reply(answer, [POI(rec["poi"], rec["relation"])])[0].relation_ok == rec["label"]
        if rec["visible"]:
            assert j.best_view is not None and j.box is not None


def test_openai_lines_match_records(data):
    d, _, _ = data
    recs = read_jsonl(d / "hf.jsonl")
    lines = read_jsonl(d / "openai.jsonl")
    assert len(lines) == len(recs)
    for rec, line in zip(recs[:3], lines[:3]):
        assert set(line) == {"messages"}
        sys_m, user, asst = line["messages"]
        assert sys_m == {"role": "system", "content": rec["messages"][0]["content"]}
        assert user["content"][0] == {"type": "text", "text": rec["messages"][1]["content"][0]["text"]}
        url = user["content"][1]["image_url"]["url"]
        assert url.startswith("data:image/png;base64,")
        img = np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB"))
        assert np.array_equal(img, np.asarray(Image.open(d / rec["composite"]).convert("RGB")))
        assert asst == {"role": "assistant", "content": rec["messages"][2]["content"]}


def test_manifest_names_scene_seed_and_files(data):
    d, glb, manifest = data
    on_disk = json.loads((d / "manifest.json").read_text())
    assert on_disk == manifest
    s, = manifest["scenes"]
    assert s["name"] == "depot" and s["spec"] == str(glb) and s["source"]
    assert manifest["seed"] == CFG.seed and manifest["mode"] == "per_poi"
    assert manifest["files"] == {"labels": "labels.jsonl", "hf": "hf.jsonl", "openai": "openai.jsonl"}


def test_bad_inputs_fail_before_work(tmp_path):
    with pytest.raises(ValueError, match="unknown relation.*valid: over"):
        SftDataConfig(relations=("above",))
    with pytest.raises(ValueError, match="unknown format 'csv'; valid: hf, openai, both"):
        generate_sft_data(["harbor"], tmp_path, CFG, fmt="csv")
    assert not (tmp_path / "manifest.json").exists()
