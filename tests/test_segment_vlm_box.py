"""The vlm-box segmenter: the judge's box cut to the nearest surface by depth, and its saliency."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from vlmplan.render import Camera, render_view
from vlmplan.scenes import SceneBuilder
from vlmplan.segment.ground_truth import GroundTruthSegmenter
from vlmplan.segment.vlm_box import VlmBoxSegmenter, box_pixels
from vlmplan.vlm import Judgement

SIZE = 128
SEG = VlmBoxSegmenter()


def scene():
    """A 1 m cube at (0, 0, 1) in front of a far wall at y = 20."""
    b = SceneBuilder("cube_wall")
    b.add(trimesh.creation.box((1.0, 1.0, 1.0)).apply_translation((0, 0, 1)), color=(200, 40, 40), object="cube")
    b.add(trimesh.creation.box((40.0, 0.2, 20.0)).apply_translation((0, 20, 1)), color=(90, 90, 90), object="wall")
    return b.build()


SCENE = scene()
VIEW = render_view(SCENE, Camera.look_at((0, -4, 1), (0, 0, 1), fov_y_deg=90.0, width=SIZE, height=SIZE))
CUBE = VIEW.object_id == SCENE.object("cube").index


def _tight_box(mask, pad=0):
    rows, cols = np.nonzero(mask)
    h, w = mask.shape
    return [(cols.min() - pad) / w, (rows.min() - pad) / h, (cols.max() + 1 + pad) / w, (rows.max() + 1 + pad) / h]


def jd(box, view=0):
    return Judgement("cube", True, True, box=box, best_view=view)


def test_a_tight_box_gives_the_object_mask():
    s = SEG.segment(VIEW, "cube", judgement=jd(_tight_box(CUBE)), view_index=0)
    iou = (s.mask & CUBE).sum() / (s.mask | CUBE).sum()
    assert iou > 0.95 and s.saliency > 0.9


def test_a_loose_box_drops_the_background_behind():
    s = SEG.segment(VIEW, "cube", judgement=jd(_tight_box(CUBE, pad=12)), view_index=0)
    assert (s.mask & ~CUBE).sum() == 0           # the wall 20 m behind is not in the mask
    assert (s.mask & CUBE).sum() == CUBE.sum()   # the whole cube is
    assert s.saliency < 0.9                      # the box mostly frames background: less salient


def test_only_the_judged_view_is_segmented():
    assert SEG.segment(VIEW, "cube", judgement=jd(_tight_box(CUBE), view=3), view_index=0).saliency == 0
    assert SEG.segment(VIEW, "cube", judgement=Judgement("cube", True, True, best_view=0), view_index=0).area == 0
    assert SEG.segment(VIEW, "cube", judgement=None, view_index=0).area == 0


def test_needs_no_annotations():
    bare = SceneBuilder("bare")
    bare.add(trimesh.creation.box((1.0, 1.0, 1.0)).apply_translation((0, 0, 1)))
    sc = bare.build()
    v = render_view(sc, Camera.look_at((0, -4, 1), (0, 0, 1), fov_y_deg=90.0, width=SIZE, height=SIZE))
    assert not sc.objects
    s = SEG.segment(v, "the box", sc, jd(_tight_box(np.isfinite(v.depth))), 0)
    assert s.saliency > 0.9
    with pytest.raises(Exception, match="annotated"):
        GroundTruthSegmenter().check_scene(sc)


@pytest.mark.parametrize("box", [None, [0.5, 0.5, 0.5, 0.5], [np.nan, 0, 1, 1], [0, 0, 2, 1], "left", [0, 0, 1]])
def test_bad_boxes_are_no_mask(box):
    assert box_pixels(box, (SIZE, SIZE)) is None
    assert SEG.segment(VIEW, "cube", judgement=jd(box), view_index=0).saliency == 0


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=4, max_size=4))
def test_saliency_is_a_fraction_and_the_mask_stays_in_the_box(b):
    s = SEG.segment(VIEW, "cube", judgement=jd(b), view_index=0)
    assert 0.0 <= s.saliency <= 1.0
    px = box_pixels(b, (SIZE, SIZE))
    if px is None:
        assert s.area == 0
    else:
        x0, y0, x1, y1 = px
        outside = s.mask.copy()
        outside[y0:y1, x0:x1] = False
        assert not outside.any()
