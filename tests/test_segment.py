"""The segmenter registry (vlmplan.segment): specs, defaults per judge, weights lookup, errors."""

from __future__ import annotations

import pytest

from vlmplan.errors import SegmenterError, UnknownSegmenter
from vlmplan.segment import available_segmenters, default_segmenter_spec, find_groundedsam_weights, make_segmenter
from vlmplan.segment.ground_truth import GroundTruthSegmenter
from vlmplan.segment.vlm_box import VlmBoxSegmenter


@pytest.fixture
def empty_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "hub"))
    monkeypatch.delenv("VLMPLAN_GROUNDING_DINO", raising=False)
    monkeypatch.delenv("VLMPLAN_SAM", raising=False)
    return tmp_path / "hub"


def test_specs_make_their_segmenters():
    assert isinstance(make_segmenter("ground-truth"), GroundTruthSegmenter)
    assert isinstance(make_segmenter("vlm-box"), VlmBoxSegmenter)
    seg = VlmBoxSegmenter()
    assert make_segmenter(seg) is seg
    assert {s.split(":")[0] for s in available_segmenters()} == {"ground-truth", "groundedsam", "vlm-box", "sim"}


@pytest.mark.parametrize("spec", ["", "sam", "ground-truth:x", "vlm-box:1", "grounded-sam"])
def test_unknown_spec_names_the_choices(spec):
    with pytest.raises(UnknownSegmenter, match="ground-truth.*groundedsam.*vlm-box"):
        make_segmenter(spec)


def test_ground_truth_judges_default_to_ground_truth_or_its_simulated_mistakes(empty_cache):
    assert default_segmenter_spec("oracle") == "ground-truth"
    assert default_segmenter_spec("sim:gpt-4o") == "sim"  # a simulated world as unkind as a real one


@pytest.mark.parametrize("judge", ["openai:gpt-4o", "hf:/models/qwen", "replay:run/transcript.jsonl"])
def test_a_real_judge_never_defaults_to_ground_truth(judge, empty_cache):
    with pytest.raises(SegmenterError) as e:
        default_segmenter_spec(judge)
    msg = str(e.value)
    assert "\n" not in msg and all(s in msg for s in ("groundedsam:DINO_DIR,SAM_DIR", "vlm-box", "ground-truth"))


def _fake_snapshot(hub, repo):
    d = hub / f"models--{repo.replace('/', '--')}" / "snapshots" / "abc123"
    d.mkdir(parents=True)
    (d / "config.json").write_text("{}")
    (d / "model.safetensors").write_bytes(b"")
    return d


def test_groundedsam_weights_are_found_in_the_local_cache_only(empty_cache):
    assert find_groundedsam_weights() is None
    dino = _fake_snapshot(empty_cache, "IDEA-Research/grounding-dino-tiny")
    assert find_groundedsam_weights() is None  # SAM still missing
    sam = _fake_snapshot(empty_cache, "facebook/sam-vit-base")
    assert find_groundedsam_weights() == (dino, sam)
    assert default_segmenter_spec("openai:gpt-4o") == "groundedsam"


def test_groundedsam_spec_errors_are_one_line(empty_cache):
    with pytest.raises(SegmenterError, match="no GroundingDINO and SAM weights"):
        make_segmenter("groundedsam")
    with pytest.raises(SegmenterError, match="two directories"):
        make_segmenter("groundedsam:only_one")


def test_ground_truth_segmenter_refuses_an_unannotated_scene():
    from types import SimpleNamespace

    with pytest.raises(SegmenterError, match="annotated objects.*vlm-box"):
        GroundTruthSegmenter().check_scene(SimpleNamespace(name="scan", objects=()))
    VlmBoxSegmenter().check_scene(SimpleNamespace(name="scan", objects=()))  # any scene will do
