"""CLIP score (cosine similarity of CLIP embeddings) on a tiny random CLIP built here."""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

from vlmplan.errors import BackendUnavailable




def _tiny():
    try:
        from tests.tiny_models import make_tiny_clip
    except ImportError:  # tests/ not a package on sys.path
        from tiny_models import make_tiny_clip
    return make_tiny_clip

pytestmark = pytest.mark.usefixtures("torch_one_thread")


@pytest.fixture(scope="session")
def clip_dir(tmp_path_factory):
    pytest.importorskip("torch")
    pytest.importorskip("transformers")
    return _tiny()(tmp_path_factory.mktemp("tiny_clip"))


@pytest.fixture(scope="session")
def images():
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (40 + 8 * i, 56, 3), dtype=np.uint8) for i in range(5)]


def test_scores_shape_and_range(clip_dir, images):
    from vlmplan.clip_score import clip_score

    s = clip_score(images, ["a red box", "a tower", "a photo of the car"], clip_dir, device="cpu")
    assert s.shape == (5, 3) and s.dtype == np.float32
    assert np.all(s >= -1.0) and np.all(s <= 1.0) and np.all(np.isfinite(s))
    assert np.ptp(s) > 0  # not a constant
    # batching over images does not change the scores
    s2 = clip_score(images, ["a red box", "a tower", "a photo of the car"], clip_dir, device="cpu", batch_size=2)
    np.testing.assert_allclose(s, s2, atol=1e-5)
    # cosine similarity: the same as normalising the model's own embeddings
    import torch
    from transformers import CLIPModel, CLIPProcessor

    model = CLIPModel.from_pretrained(clip_dir).eval()
    proc = CLIPProcessor.from_pretrained(clip_dir)
    from PIL import Image

    with torch.no_grad():
        out = model(**proc(text=["a tower"], images=[Image.fromarray(images[0])], return_tensors="pt", padding=True))
    ref = torch.nn.functional.cosine_similarity(out.image_embeds, out.text_embeds).item()
    assert abs(ref - s[0, 1]) < 1e-4
    assert clip_score([], ["x"], clip_dir).shape == (0, 1)


def test_poi_scores_max_over_views(clip_dir, images):
    import trimesh

    from vlmplan.clip_score import clip_score, poi_clip_scores
    from vlmplan.render import six_views
    from vlmplan.scenes import SceneBuilder

    b = SceneBuilder("clip_toy")
    b.add(trimesh.creation.box((1.0, 1.0, 1.0)), color=(200, 30, 30), object="crate")
    views = six_views(b.build(), (2.5, 0.0, 0.5), size=32)
    got = poi_clip_scores({"crate": views, "tower": images[:2], "car": []}, clip_dir, device="cpu")
    assert set(got) == {"crate", "tower", "car"} and np.isnan(got["car"])
    per_view = clip_score([v.rgb for v in views], ["crate"], clip_dir, device="cpu")[:, 0]
    assert got["crate"] == pytest.approx(float(per_view.max()), abs=1e-6)
    assert got["tower"] == pytest.approx(float(clip_score(images[:2], ["tower"], clip_dir)[:, 0].max()), abs=1e-6)
    t = poi_clip_scores({"crate": views}, clip_dir, template="a photo of a {}", device="cpu")
    per_view_t = clip_score(views, ["a photo of a crate"], clip_dir, device="cpu")[:, 0]
    assert t["crate"] == pytest.approx(float(per_view_t.max()), abs=1e-6)


def test_availability_and_missing_weights(tmp_path, clip_dir, images):
    from vlmplan.clip_score import clip_available, clip_score, poi_clip_scores

    assert clip_available(clip_dir)
    assert not clip_available(tmp_path / "nope") and not clip_available(None)
    (tmp_path / "empty").mkdir()
    assert not clip_available(tmp_path / "empty")
    with pytest.raises(BackendUnavailable, match="CLIP weights not found at .*nope.*openai/clip-vit-base-patch32"):
        clip_score(images, ["x"], tmp_path / "nope")
    with pytest.raises(BackendUnavailable, match="CLIP weights not found"):
        poi_clip_scores({"crate": images}, tmp_path / "empty")
