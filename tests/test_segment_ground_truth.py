"""Ground-truth segmentation and saliency (vlmplan.segment)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from vlmplan.render import Camera, render_view, six_views
from vlmplan.scenes import SceneBuilder
from vlmplan.errors import SegmenterError
from vlmplan.segment import best_view, segmentation_from_mask
from vlmplan.segment.ground_truth import GroundTruthSegmenter, object_samples

SIZE = 128
SEG = GroundTruthSegmenter()


def plate_scene(occluded: bool):
    """A 2 x 0.1 x 2 m plate centred at (0, 0, 1), facing -y; optionally a screen at y = -2 that
    covers exactly the half x < 0 as seen from any camera in the plane x = 0."""
    b = SceneBuilder("plate")
    b.add(trimesh.creation.box((2.0, 0.1, 2.0)).apply_translation((0, 0, 1)), color=(200, 40, 40), object="plate")
    b.add(trimesh.creation.box((0.3, 0.3, 0.3)).apply_translation((30, 30, 0)), color=(90, 90, 90), object="pebble")
    if occluded:
        b.add(trimesh.creation.box((4.0, 0.1, 8.0)).apply_translation((-2.0, -2.0, 1.0)), color=(40, 40, 200),
              object="screen")
    return b.build()


CLEAR = plate_scene(False)
HALF = plate_scene(True)


def view_from(scene, eye, target=(0, 0, 1), size=SIZE):
    return render_view(scene, Camera.look_at(eye, target, fov_y_deg=90.0, width=size, height=size))


def test_full_view_is_salient():
    v = view_from(CLEAR, (0, -4, 1))
    s = SEG.segment(v, "plate", CLEAR)
    assert s.area > SEG.min_area_frac * SIZE * SIZE  # big enough that the size factor is 1
    assert s.saliency > 0.9  # unoccluded (the hidden back face is self-occlusion, which does not count)


def test_cube_seen_from_a_corner_is_salient():
    """Self-occlusion does not lower saliency: half of a cube's surface faces away."""
    b = SceneBuilder("cube")
    b.add(trimesh.creation.box((2, 2, 2)), object="cube")
    scene = b.build()
    v = view_from(scene, (4, -4, 4), target=(0, 0, 0))
    assert SEG.segment(v, "cube", scene).saliency > 0.85


def test_half_occluded_is_about_half():
    clear = SEG.segment(view_from(CLEAR, (0, -4, 1)), "plate", CLEAR)
    half_view = view_from(HALF, (0, -4, 1))
    half = SEG.segment(half_view, "plate", HALF)
    assert half.saliency == pytest.approx(0.5 * clear.saliency, abs=0.08)
    assert half.area == pytest.approx(0.5 * clear.area, rel=0.1)
    # the visible half is the right one (x > 0 is image right for a camera looking +y, z up)
    cols = np.nonzero(half.mask)[1]
    assert cols.min() >= SIZE // 2 - 1
    # and the screen is fully visible
    assert SEG.segment(half_view, "screen", HALF).saliency > 0.9


def test_occlusion_fraction_follows_the_screen():
    """Moving the camera sideways moves the screen's shadow: saliency changes monotonically."""
    sal = [SEG.segment(view_from(HALF, (x, -4, 1), target=(x, 0, 1)), "plate", HALF).saliency
           for x in (-0.5, 0.0, 0.5)]
    # from x = -0.5 the screen edge hides more of the plate than from x = 0 or x = 0.5
    assert sal[0] < sal[1] < sal[2]


def test_small_distant_object_has_low_saliency():
    """Saliency is capped by the size factor: pixels / (min_area_frac x H x W)."""
    far = view_from(CLEAR, (0, -40, 1))
    s = SEG.segment(far, "plate", CLEAR)
    assert 0 < s.area < SEG.min_area_frac * SIZE * SIZE
    assert s.saliency <= s.area / (SEG.min_area_frac * SIZE * SIZE) + 1e-9
    assert s.saliency < 0.5
    # closer is more salient, until the size factor saturates
    sal = [SEG.segment(view_from(CLEAR, (0, -d, 1)), "plate", CLEAR).saliency for d in (40, 20, 10, 4)]
    assert sal == sorted(sal) and sal[-1] > 0.9


def test_out_of_view_and_mask_consistency():
    v = view_from(CLEAR, (0, -4, 1), target=(0, -8, 1))  # looking away
    s = SEG.segment(v, "plate", CLEAR)
    assert s.area == 0 and s.box is None and s.centroid is None and s.saliency == 0.0
    v = view_from(CLEAR, (1.5, -4, 2))
    s = SEG.segment(v, "plate", CLEAR)
    plate = CLEAR.object("plate")
    np.testing.assert_array_equal(s.mask, v.object_id == plate.index)
    _check_consistent(s)


def _check_consistent(seg):
    rows, cols = np.nonzero(seg.mask)
    x0, y0, x1, y1 = seg.box
    assert (x0, y0, x1, y1) == (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1)  # tight
    u, v = seg.centroid
    assert u == pytest.approx(cols.mean() + 0.5) and v == pytest.approx(rows.mean() + 0.5)
    assert x0 <= u <= x1 and y0 <= v <= y1
    assert seg.area == len(rows)


@settings(max_examples=100, deadline=None)
@given(arrays(bool, st.tuples(st.integers(1, 24), st.integers(1, 24))), st.floats(0, 1))
def test_segmentation_from_any_mask(mask, saliency):
    seg = segmentation_from_mask(mask, saliency)
    if not mask.any():
        assert seg.box is None and seg.centroid is None and seg.saliency == 0.0
    else:
        _check_consistent(seg)
        assert seg.saliency == saliency


def test_best_view_of_six():
    views = six_views(CLEAR, (0, -4, 1), 48)
    i, seg = best_view(SEG, views, "plate", CLEAR)
    assert views[i].name == "+Y" and seg.saliency > 0.5  # the plate is straight ahead along +y
    assert all(SEG.segment(v, "plate", CLEAR).saliency <= seg.saliency for v in views)


def test_object_samples_lie_on_the_object_and_are_seeded():
    plate = CLEAR.object("plate")
    pts = object_samples(CLEAR, plate.index, 300)
    assert pts.shape == (300, 3)
    assert np.all(pts >= plate.bounds[0] - 1e-9) and np.all(pts <= plate.bounds[1] + 1e-9)
    # on the surface: on one of the six faces of the box
    lo, hi = plate.bounds
    on_face = np.isclose(pts, lo, atol=1e-9) | np.isclose(pts, hi, atol=1e-9)
    assert on_face.any(axis=1).all()
    again = object_samples(plate_scene(False), plate.index, 300)  # a fresh scene: same seed, same points
    np.testing.assert_allclose(again, pts)


def test_segmenter_needs_the_scene():
    with pytest.raises(SegmenterError, match="scene"):
        SEG.segment(view_from(CLEAR, (0, -4, 1)), "plate")
