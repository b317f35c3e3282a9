"""GroundedSAM (GroundingDINO box -> SAM mask, predicted IoU as saliency) on tiny random models.

Proves the plumbing (loading, PIL processors, box prompt, mask post-processing to the view's size,
IoU choice); the tiny weights cannot say anything about segmentation quality.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
pytest.importorskip("torch")
pytest.importorskip("transformers")

try:
    from tests.tiny_models import make_tiny_grounding_dino, make_tiny_sam
except ImportError:  # tests/ not a package on sys.path
    from tiny_models import make_tiny_grounding_dino, make_tiny_sam

from vlmplan.errors import BackendUnavailable
from vlmplan.segment import Segmentation

pytestmark = pytest.mark.usefixtures("torch_one_thread")


@pytest.fixture(scope="session")
def dino_dir(tmp_path_factory):
    return make_tiny_grounding_dino(tmp_path_factory.mktemp("tiny_gdino"))


@pytest.fixture(scope="session")
def sam_dir(tmp_path_factory):
    return make_tiny_sam(tmp_path_factory.mktemp("tiny_sam"))


@pytest.fixture(scope="session")
def segmenter(dino_dir, sam_dir):
    from vlmplan.segment.groundedsam import GroundedSAMSegmenter

    # random weights: accept every box so the SAM half always runs
    return GroundedSAMSegmenter(dino_dir, sam_dir, box_threshold=0.0, text_threshold=0.0, device="cpu")


@pytest.fixture(scope="session")
def view():
    import trimesh

    from vlmplan.render import six_views
    from vlmplan.scenes import SceneBuilder

    b = SceneBuilder("seg_toy")
    b.add(trimesh.creation.box((1.0, 1.0, 1.0)), color=(200, 30, 30), object="crate")
    return six_views(b.build(), (2.5, 0.0, 0.5), size=64)[1]  # the -X view looks at the crate


def test_grounding_text():
    from vlmplan.segment.groundedsam import grounding_text

    assert grounding_text("Water_Tank") == "water tank."
    assert grounding_text("red  box.") == "red box."


def test_segment_real_code_path(segmenter, view):
    boxes, scores = segmenter.detect(view.rgb, "red crate")
    assert boxes.shape[1:] == (4,) and len(boxes) == len(scores) > 0
    assert np.all(np.diff(scores) <= 0)  # best first

    seg = segmenter.segment(view, "red crate")
    assert isinstance(seg, Segmentation)
    assert seg.mask.shape == view.rgb.shape[:2] and seg.mask.dtype == bool
    assert 0.0 <= seg.saliency <= 1.0
    if seg.area:
        x0, y0, x1, y1 = seg.box
        assert 0 <= x0 < x1 <= 64 and 0 <= y0 < y1 <= 64
        assert seg.centroid.shape == (2,)
    # the SAM image embedding is computed once per view and reused for the next POI
    assert len(segmenter._embeddings) == 1
    seg2 = segmenter.segment(view.rgb, "tower")
    assert len(segmenter._embeddings) == 1 and seg2.mask.shape == (64, 64)

    mask, iou = segmenter.segment_box(view.rgb, boxes[0])
    assert np.array_equal(mask, seg.mask) and 0.0 <= iou <= 1.0 and (seg.saliency == iou or seg.area == 0)


def test_non_square_view_mask_has_the_view_shape(segmenter):
    rgb = np.random.default_rng(0).integers(0, 255, (48, 80, 3), dtype=np.uint8)
    seg = segmenter.segment(rgb, "box")
    assert seg.mask.shape == (48, 80) and 0.0 <= seg.saliency <= 1.0


def test_no_box_gives_empty_mask(dino_dir, sam_dir, view):
    from vlmplan.segment.groundedsam import GroundedSAMSegmenter

    strict = GroundedSAMSegmenter(dino_dir, sam_dir, box_threshold=1.0, device="cpu")
    seg = strict.segment(view, "red crate")
    assert seg.area == 0 and seg.saliency == 0.0 and seg.box is None and seg.centroid is None
    assert seg.mask.shape == (64, 64)


def test_missing_paths_are_backend_unavailable(tmp_path, dino_dir, sam_dir):
    from vlmplan.segment.groundedsam import GroundedSAMSegmenter

    with pytest.raises(BackendUnavailable, match="GroundingDINO"):
        GroundedSAMSegmenter(tmp_path / "nope", sam_dir)
    with pytest.raises(BackendUnavailable, match="SAM"):
        GroundedSAMSegmenter(dino_dir, tmp_path / "nope")
    with pytest.raises(BackendUnavailable, match="no model path"):
        GroundedSAMSegmenter(None, sam_dir)
