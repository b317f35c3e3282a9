"""The hf: backend end to end on a tiny random Qwen2.5-VL built here (no downloads).

What this proves: loading through make_vlm, the torchvision-free processor, chat template,
composite images into generate, batching, the LoRA adapter, caching and the strict parser on
real (noisy) model output. What it cannot: that any real model answers well.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
pytest.importorskip("torch")
pytest.importorskip("transformers")

try:
    from tests.tiny_models import make_tiny_lora_adapter, make_tiny_qwen25vl
except ImportError:  # tests/ not a package on sys.path
    from tiny_models import make_tiny_lora_adapter, make_tiny_qwen25vl

from vlmplan.errors import BackendUnavailable, ReplyParseError, VlmError
from vlmplan.task import POI
from vlmplan.vlm import JudgeQuery, make_vlm, prompts

OPTS = dict(image_size=32, max_new_tokens=8, device="cpu", cache=False, on_parse_failure="raise")

pytestmark = pytest.mark.usefixtures("torch_one_thread")


@pytest.fixture(scope="session")
def qwen_dir(tmp_path_factory):
    return make_tiny_qwen25vl(tmp_path_factory.mktemp("tiny_qwen"))


@pytest.fixture(scope="session")
def lora_dir(tmp_path_factory, qwen_dir):
    return make_tiny_lora_adapter(qwen_dir, tmp_path_factory.mktemp("tiny_lora"))


@pytest.fixture(scope="session")
def vlm(qwen_dir):
    return make_vlm("hf:" + str(qwen_dir), **OPTS)


@pytest.fixture(scope="session")
def scene():
    import trimesh

    from vlmplan.scenes import SceneBuilder

    b = SceneBuilder("hf_toy")
    b.add(trimesh.creation.box((1.0, 1.0, 1.0)), color=(200, 30, 30), object="crate")
    b.add(trimesh.creation.box((0.4, 0.4, 2.0)).apply_translation((0, 2.0, 1.0)), color=(30, 30, 200), object="tower")
    return b.build()


@pytest.fixture(scope="session")
def viewpoints(scene):
    from vlmplan.render import six_views

    return [six_views(scene, p, size=64) for p in ((3.0, 0.0, 1.0), (0.0, -3.0, 2.5), (0.5, 0.5, 4.0))]


def _usage(vlm):
    return {k: getattr(vlm.usage, k) for k in ("calls", "cache_hits", "images", "prompt_tokens",
                                               "completion_tokens", "parse_failures")}


def _delta(vlm, before):
    now = _usage(vlm)
    return {k: now[k] - before[k] for k in ("calls", "cache_hits", "images", "prompt_tokens",
                                            "completion_tokens", "parse_failures")}


def test_loads_through_registry(vlm, qwen_dir):
    from vlmplan.vlm.hf import HFVLM
    from vlmplan.vlm.hf_processor import DEFAULT_CHAT_TEMPLATE

    assert isinstance(vlm, HFVLM)
    assert type(vlm.model).__name__ == "Qwen2_5_VLForConditionalGeneration"
    assert "Pil" in type(vlm.processor.image_processor).__name__ or "Fast" not in type(vlm.processor.image_processor).__name__
    assert not hasattr(vlm.processor, "video_processor")
    assert vlm.chat_template_source == "default" and vlm.chat_template == DEFAULT_CHAT_TEMPLATE
    assert vlm.device == "cpu" and str(vlm.dtype) == "torch.float32"
    assert str(qwen_dir) in vlm.backend_id and "max_new_tokens=8" in vlm.backend_id
    assert vlm.generation_config.do_sample is False


def test_judge_runs_generate_and_noise_is_a_parse_failure(vlm, viewpoints):
    views = viewpoints[0]
    image = prompts.views_image(views, vlm.image_size)
    enc = vlm.encode([prompts.judge_prompt([POI("crate", "over")], image)])
    n_image_tokens = int((enc["input_ids"] == vlm.processor.image_token_id).sum())
    assert enc["image_grid_thw"].shape == (1, 3)
    assert n_image_tokens == int(enc["image_grid_thw"].prod()) // 4 > 0
    assert int(enc["mm_token_type_ids"].sum()) == n_image_tokens  # 3-D rope positions get computed

    before = _usage(vlm)
    with pytest.raises(ReplyParseError) as err:
        vlm.judge(views, [POI("crate", "over"), POI("tower", "around")], request="inspect")
    d = _delta(vlm, before)
    assert d["calls"] == 1 and d["images"] == 1 and d["parse_failures"] == 1
    assert d["prompt_tokens"] > 1000 and 1 <= d["completion_tokens"] <= 8
    assert isinstance(err.value.raw, str)

    before = _usage(vlm)
    with pytest.raises(ReplyParseError):
        vlm.judge(views, [POI("crate", "over"), POI("tower", "around")], mode="per_poi")
    d = _delta(vlm, before)
    assert d["calls"] == 2 and d["parse_failures"] == 2  # both per-POI prompts generated (one batch), both fail


def test_noise_is_a_counted_no_by_default(qwen_dir, viewpoints, tmp_path):
    """With the default on_parse_failure='no', the tiny model's noise becomes a 'no' per POI,
    counted and never cached; extraction still raises (there is no safe default task)."""
    v = make_vlm("hf:" + str(qwen_dir), **{**OPTS, "on_parse_failure": "no", "cache": tmp_path / "c"})
    out = v.judge(viewpoints[0], [POI("crate", "over"), POI("tower", "around")], request="inspect")
    assert [(j.poi, j.yes) for j in out] == [("crate", False), ("tower", False)]
    assert all(j.reason.startswith("unparseable reply: ") and j.raw == out[0].raw for j in out)
    assert (v.usage.calls, v.usage.parse_failures, v.usage.unparsed_answers, v.usage.retries) == (1, 1, 2, 0)
    assert len(v.cache) == 0 and v.transcript == []
    with pytest.raises(ReplyParseError):
        v.extract("first fly over the crate, then look at the tower", scene_hint=["crate", "tower"])


def test_extract_goes_through_the_same_parser(vlm):
    before = _usage(vlm)
    with pytest.raises(ReplyParseError):
        vlm.extract("first fly over the crate, then look at the tower", scene_hint=["crate", "tower"])
    d = _delta(vlm, before)
    assert d["calls"] == 1 and d["images"] == 0 and d["parse_failures"] == 1


def _short_prompts(vlm, viewpoints):
    """Prompts of very different lengths (a real ~2300-token judge prompt among short ones), with
    none, one or two images."""
    from vlmplan.vlm import Prompt

    imgs = [prompts.views_image(v, vlm.image_size) for v in viewpoints]
    return [Prompt("You judge views.", "Is the crate visible?", (imgs[0],)),
            Prompt("You judge views.", "Is the tower visible from here, and is the drone over it? " * 3, (imgs[1],)),
            Prompt("", "Name the objects.", ()),
            Prompt("You judge views.", "Compare these two viewpoints.", (imgs[2], imgs[0])),
            prompts.judge_prompt([POI("crate", "over")], imgs[2], "inspect the crate")]


def test_batched_equals_sequential(vlm, viewpoints):
    ps = _short_prompts(vlm, viewpoints)
    sequential = [vlm.complete(p) for p in ps]
    old = vlm.batch_size
    try:
        vlm.batch_size = len(ps)
        enc = vlm.encode(ps)
        assert enc["image_grid_thw"].shape[0] == 5
        assert (enc["attention_mask"][:, 0] == 0).any()  # left padding is exercised
        batched = vlm.complete_many(ps)
    finally:
        vlm.batch_size = old
    assert batched == sequential
    assert len({t for t, _ in sequential}) > 1  # replies depend on the prompt, so the check means something


def test_judge_many_batches_match_sequential_and_noise_is_not_cached(qwen_dir, viewpoints, tmp_path):
    v = make_vlm("hf:" + str(qwen_dir), **{**OPTS, "cache": tmp_path / "cache"}, batch_size=4)
    batches = []
    real = v.complete_many

    def spy(ps):
        out = real(ps)
        batches.append(list(zip(ps, out)))
        return out

    v.complete_many = spy
    queries = [JudgeQuery(vp, (POI("crate", "over"), POI("tower", "around")), "inspect") for vp in viewpoints]
    with pytest.raises(ReplyParseError):
        v.judge_many(queries, mode="per_poi")
    assert [len(b) for b in batches] == [4, 2]  # 6 prompts, batch_size 4
    assert v.usage.calls == 6 and v.usage.parse_failures == 6 and v.usage.retries == 0
    assert len(v.cache) == 0 and v.transcript == []  # replies that do not parse are never cached or recorded
    for p, (text, info) in (pair for b in batches for pair in b):  # batched reply == one-at-a-time reply
        assert real([p]) == [(text, info)]
    with pytest.raises(ReplyParseError):  # nothing cached, so a second run generates again
        v.judge_many(queries[:1], mode="per_poi")
    assert v.usage.calls == 8 and v.usage.cache_hits == 0


def test_judge_many_maps_parseable_replies_back_to_queries(vlm, viewpoints, monkeypatch, tmp_path):
    """The glue around generate: replies go back to their query and POI in order, parseable ones
    are cached and recorded, a bad reply is counted without stopping the other queries."""
    import json
    import re

    from vlmplan.vlm.cache import DiskCache

    asked = []

    def fake(ps):
        asked.append(len(ps))
        out = []
        for p in ps:
            names = [d["name"] for d in json.loads(re.search(r"POIs to judge from this point: (\[.*?\])\n", p.text)[1])]
            bad = "BAD-REQUEST" in p.text
            out.append(("sorry" if bad else json.dumps({"pois": [{"name": n, "visible": n == "crate", "relation_ok": True,
                                                                  "best_view": "-Z"} for n in names]}), {}))
        return out

    monkeypatch.setattr(vlm, "complete_many", fake)
    monkeypatch.setattr(vlm, "cache", DiskCache(tmp_path / "cache"))
    monkeypatch.setattr(vlm, "batch_size", 2)
    qs = [JudgeQuery(vp, (POI("crate", "over"), POI("tower", "around")), "ok") for vp in viewpoints]
    want = [[("crate", True, 5), ("tower", False, 5)]] * 3
    for mode, n_prompts in (("batched", 3), ("per_poi", 6)):
        before, asked[:] = _usage(vlm), []
        res = vlm.judge_many(qs, mode=mode)
        assert [[(j.poi, j.visible, j.best_view) for j in r] for r in res] == want
        assert sum(asked) == n_prompts and max(asked) <= 2 and _delta(vlm, before)["calls"] == n_prompts
    before, asked[:] = _usage(vlm), []
    assert vlm.judge_many(qs, mode="per_poi") == res and asked == []  # all from the cache
    assert _delta(vlm, before)["cache_hits"] == 6 and len(vlm.cache) == 9

    before, asked[:] = _usage(vlm), []
    qs[1] = JudgeQuery(viewpoints[1], qs[1].pois, "BAD-REQUEST")
    with pytest.raises(ReplyParseError, match="sorry"):
        vlm.judge_many(qs)
    d = _delta(vlm, before)
    assert d["parse_failures"] == 1 and d["calls"] == 1 and d["cache_hits"] == 2  # others parsed from cache
    monkeypatch.setattr(vlm, "reparse_retries", 1)  # the base class's re-ask rule, if a backend wants it
    before, before_retries = _usage(vlm), vlm.usage.retries
    with pytest.raises(ReplyParseError):
        vlm.judge_many(qs)
    d = _delta(vlm, before)
    assert d["parse_failures"] == 2 and d["calls"] == 2 and vlm.usage.retries - before_retries == 1


def test_pixel_bounds_and_backend_id(qwen_dir, vlm, viewpoints):
    small = make_vlm("hf:" + str(qwen_dir), **OPTS, max_pixels=28 * 28 * 2, min_pixels=28 * 28)
    assert small.pixel_bounds == (28 * 28, 28 * 28 * 2)
    image = prompts.views_image(viewpoints[0], 64)
    p = prompts.judge_prompt([POI("crate")], image)
    assert int(small.encode([p])["image_grid_thw"].prod()) <= 8 < int(vlm.encode([p])["image_grid_thw"].prod())
    assert small.backend_id != vlm.backend_id
    with pytest.raises(VlmError, match="valid: auto, float32, bfloat16, float16"):
        make_vlm("hf:" + str(qwen_dir), **OPTS, dtype="float8")
    with pytest.raises(VlmError, match="unknown option.*temperature.*valid: adapter, dtype"):
        make_vlm("hf:" + str(qwen_dir), **OPTS, temperature=0.7)


def test_chat_template_from_model_dir(tmp_path, qwen_dir):
    from vlmplan.vlm.hf_processor import DEFAULT_CHAT_TEMPLATE

    marked = DEFAULT_CHAT_TEMPLATE.replace("<|im_start|>assistant\n", "<|im_start|>assistant\nMARK:")
    d = make_tiny_qwen25vl(tmp_path / "with_template", chat_template=marked)
    v = make_vlm("hf:" + str(d), **OPTS)
    assert v.chat_template_source != "default"
    text = v.format_prompt(prompts.extraction_prompt("look at the crate"))
    assert text.startswith("<|im_start|>system\n") and text.endswith("<|im_start|>assistant\nMARK:")
    # a processor-level chat_template.jinja in the dir wins over the tokenizer's
    d2 = tmp_path / "jinja"
    shutil.copytree(qwen_dir, d2)
    (d2 / "chat_template.jinja").write_text(marked.replace("MARK:", "JINJA:"))
    v2 = make_vlm("hf:" + str(d2), **OPTS)
    assert v2.chat_template_source.endswith("chat_template.jinja")
    assert v2.format_prompt(prompts.extraction_prompt("x")).endswith("JINJA:")


def test_lora_adapter(qwen_dir, lora_dir, vlm, viewpoints):
    import torch
    from peft import PeftModel
    from safetensors.torch import load_file

    va = make_vlm("hf:" + str(qwen_dir), **OPTS, adapter=str(lora_dir))
    assert isinstance(va.model, PeftModel)
    saved = load_file(str(lora_dir / "adapter_model.safetensors"))
    b_keys = [k for k in saved if "lora_B" in k]
    assert b_keys and all(saved[k].abs().sum() > 0 for k in b_keys)
    loaded = {n: p for n, p in va.model.named_parameters() if "lora_B" in n}
    assert len(loaded) == len(b_keys) and all(p.abs().sum() > 0 for p in loaded.values())
    a_key = b_keys[0].split("lora_B")[0]
    assert any(n.startswith("base_model.model." + a_key.removeprefix("base_model.model.")) for n in loaded)

    ps = _short_prompts(vlm, viewpoints)[:2]
    with torch.inference_mode():
        base_logits = vlm.model(**vlm.encode(ps[:1])).logits
        lora_logits = va.model(**va.encode(ps[:1])).logits
    assert not torch.allclose(base_logits, lora_logits, atol=1e-3)
    assert [t for t, _ in va.complete_many(ps)] != [t for t, _ in vlm.complete_many(ps)]
    assert "adapter=" in va.backend_id and str(lora_dir) in va.backend_id and va.backend_id != vlm.backend_id


def test_missing_model_or_adapter_is_backend_unavailable(tmp_path, qwen_dir):
    with pytest.raises(BackendUnavailable) as e:
        make_vlm("hf:" + str(tmp_path / "nope"))
    assert "no model directory" in str(e.value) and "\n" not in str(e.value)
    (tmp_path / "empty").mkdir()
    with pytest.raises(BackendUnavailable, match="holds no transformers model"):
        make_vlm("hf:" + str(tmp_path / "empty"))
    with pytest.raises(BackendUnavailable, match="no PEFT adapter"):
        make_vlm("hf:" + str(qwen_dir), adapter=str(tmp_path / "empty"))


def test_import_vlmplan_stays_light():
    code = ("import sys, vlmplan, vlmplan.vlm, vlmplan.vlm.hf, vlmplan.segment.groundedsam, vlmplan.clip_score; "
            "heavy = [m for m in ('torch', 'transformers', 'peft') if m in sys.modules]; "
            "assert not heavy, heavy")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
