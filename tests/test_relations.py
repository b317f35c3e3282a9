"""The paper's spatial relations (section IV-A) on hand-built boxes, their invariants, and the
region sampler the planner uses around located boxes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vlmplan.relations import (
    RELATION_NAMES,
    RELATION_TEXT,
    Box,
    RelationConfig,
    box_distance,
    close_enough,
    inspect_range,
    relation_defined,
    relation_holds,
    relation_truth,
    sample_region,
)
from vlmplan.scene import SceneObject

# A 2 x 2 x 1 m crate on the ground, front facing +x. Its diagonal is 3 m, so the bounding
# sphere has radius 1.5 m and subtends 15 degrees at 1.5 / sin(7.5 deg) = 11.49 m.
BOUNDS = np.array([[0.0, 0.0, 0.0], [2.0, 2.0, 1.0]])
CENTRE = np.array([1.0, 1.0, 0.5])
RANGE = 1.5 / np.sin(np.radians(7.5))


def box(bounds=BOUNDS, front=(1.0, 0.0, 0.0)) -> Box:
    f = None if front is None else np.asarray(front, float) / np.linalg.norm(front)
    return Box(np.asarray(bounds, float), f)


def holds(points, relation, b=None, cfg=RelationConfig()):
    return relation_holds(np.asarray(points, float), b or box(), relation, cfg)


def test_inspect_range_is_set_by_the_camera_angle():
    assert inspect_range(box()) == pytest.approx(RANGE)
    assert inspect_range(box(), RelationConfig(min_subtended_deg=30.0)) == pytest.approx(1.5 / np.sin(np.radians(15)))
    big = box(BOUNDS * 10)
    assert inspect_range(big) == pytest.approx(10 * RANGE)  # scales with the object, nothing else


def test_close_enough_at_the_range_edge():
    d = np.array([1.0, 0.0, 0.0])
    assert close_enough([CENTRE + (RANGE - 0.01) * d], box())[0]
    assert not close_enough([CENTRE + (RANGE + 0.01) * d], box())[0]


def test_box_distance():
    d = box_distance(np.array([[1, 1, 0.5], [5, 1, 0.5], [3, 3, 2], [-1, 1, 0.5]]), BOUNDS)
    np.testing.assert_allclose(d, [0.0, 3.0, np.sqrt(3.0), 1.0])


def test_scene_object_and_box_agree():
    obj = SceneObject("crate", 0, np.arange(12), BOUNDS.copy(), (), np.array([1.0, 0, 0]))
    pts = np.random.default_rng(0).uniform(-10, 12, (500, 3))
    for rel in RELATION_NAMES:
        np.testing.assert_array_equal(relation_holds(pts, obj, rel), holds(pts, rel))


# ---- over: above the top, within the footprint grown by 5% a side ------------------------------

def test_over():
    pts = [(1, 1, 1.5), (0, 0, 1.2), (2.09, 1.0, 3.0), (-0.09, 1.9, 2.0), (1, 1, 0.5 + RANGE - 0.1)]
    assert holds(pts, "over").all()


def test_not_over():
    pts = [
        (2.11, 1, 3.0),   # 0.11 m outside the footprint: beyond the 5% (0.1 m) growth
        (3, 1, 3.0),      # beside, above: what the old 45-degree cone accepted
        (1, 1, 1.0),      # on the top surface: not above it
        (1, 1, 0.5),      # inside
        (1, 1, -2.0),     # below
        (1, 1, 0.5 + RANGE + 0.1),  # above, too far to inspect
    ]
    assert not holds(pts, "over").any()


def test_footprint_growth_is_configurable():
    p = [(2.3, 1, 3.0)]
    assert not holds(p, "over").any()
    assert holds(p, "over", cfg=RelationConfig(footprint_growth=0.2)).all()


# ---- inside ------------------------------------------------------------------------------------

def test_inside():
    assert holds([(1, 1, 0.5), (0, 0, 0), (2, 2, 1), (1.99, 0.01, 0.99)], "inside").all()
    assert not holds([(2.01, 1, 0.5), (1, 1, 1.01), (1, -0.01, 0.5), (5, 5, 5)], "inside").any()


def test_inside_a_huge_box_is_always_close_enough():
    stadium = box(np.array([[-100, -60, 0], [100, 60, 30.0]]))
    assert holds([(90, 50, 1), (0, 0, 15)], "inside", stadium).all()


# ---- in front: front side, within 45 degrees of the front direction -----------------------------

def _at_angle(deg, dist, z=0.5):
    return CENTRE + dist * np.array([np.cos(np.radians(deg)), np.sin(np.radians(deg)), 0.0]) + [0, 0, z - 0.5]


def test_in_front():
    pts = [(5, 1, 0.5), (2.5, 1, 0.5), _at_angle(40, 5), _at_angle(-44, 5), (5, 1, 2.5), _at_angle(0, RANGE - 0.1)]
    assert holds(pts, "in_front").all()


def test_not_in_front():
    pts = [
        (-3, 1, 0.5),          # behind
        (1, 5, 0.5),           # beside (90 degrees)
        _at_angle(50, 5),      # front side, outside the 45-degree cone
        _at_angle(0, RANGE + 0.1),  # straight ahead, too far
        (1, 1, 0.5),           # inside
        (1.9, 1, 0.5),         # inside, on the front half
        (1, 1, 9.0),           # above the front
    ]
    assert not holds(pts, "in_front").any()


def test_in_front_follows_the_annotated_direction():
    back = box(front=(-1, 0, 0))
    assert holds([(-3, 1, 0.5)], "in_front", back).all()
    assert not holds([(5, 1, 0.5)], "in_front", back).any()
    diag = box(front=(1, 1, 0))
    assert holds([(5, 5, 0.5)], "in_front", diag).all()
    assert not holds([(5, -3, 0.5)], "in_front", diag).any()


def test_in_front_without_a_front_is_unknown_not_around():
    b = box(front=None)
    assert not relation_defined(b, "in_front")
    assert relation_truth([(5, 1, 0.5)], b, "in_front") is None
    with pytest.raises(ValueError, match="front"):
        holds([(5, 1, 0.5)], "in_front", b)
    assert relation_defined(b, "around") and relation_truth([(5, 1, 0.5)], b, "around").all()


# ---- around and arbitrary ------------------------------------------------------------------

def test_around():
    assert holds([(5, 1, 0.5), (-3, 1, 0.5), (1, 1, 4), _at_angle(130, RANGE - 0.1)], "around").all()
    assert not holds([(1, 1, 0.5), _at_angle(130, RANGE + 0.1), (30, 30, 30)], "around").any()


def test_arbitrary_needs_only_range():
    assert holds([(1, 1, 0.5), (5, 1, 0.5), (-3, 1, -3)], "arbitrary").all()
    assert not holds([(1000, -1000, 5)], "arbitrary").any()


def test_unknown_relation_raises_naming_the_valid_ones():
    with pytest.raises(ValueError, match="beside.*over, inside, in_front, around, arbitrary"):
        holds([(0, 0, 0)], "beside")


def test_every_relation_has_prompt_wording():
    assert set(RELATION_TEXT) == set(RELATION_NAMES)
    assert "footprint" in RELATION_TEXT["over"] and "45 degrees" in RELATION_TEXT["in_front"]


# ---- invariants (hypothesis) --------------------------------------------------------------------

coord = st.floats(-30, 30, allow_nan=False)
size = st.floats(0.1, 10, allow_nan=False)


@st.composite
def boxes(draw):
    lo = np.array([draw(coord), draw(coord), draw(coord)])
    hi = lo + np.array([draw(size), draw(size), draw(size)])
    front = draw(st.one_of(st.none(), st.tuples(coord, coord, coord).filter(lambda f: np.linalg.norm(f) > 1e-3)))
    return box(np.stack([lo, hi]), front)


@settings(max_examples=200, deadline=None)
@given(boxes(), st.lists(st.tuples(coord, coord, coord), min_size=1, max_size=30))
def test_relation_invariants(b, pts):
    pts = np.array(pts, float)
    r = {rel: holds(pts, rel, b) for rel in RELATION_NAMES if relation_defined(b, rel)}
    near = close_enough(pts, b)
    assert not (r["inside"] & r["around"]).any()
    assert not (r["over"] & r["inside"]).any()
    assert (~r["over"] | r["around"]).all()            # over is a kind of around
    np.testing.assert_array_equal(r["inside"] | r["around"], near)
    np.testing.assert_array_equal(r["arbitrary"], near)
    assert (pts[r["over"], 2] > b.bounds[1, 2]).all()
    if "in_front" in r:
        assert (~r["in_front"] | r["around"]).all()    # in front is a kind of around


@settings(max_examples=100, deadline=None)
@given(boxes(), st.sampled_from(RELATION_NAMES), st.integers(0, 2**31))
def test_sampled_regions_satisfy_the_relation(b, rel, seed):
    pts = sample_region(b, rel, 40, np.random.default_rng(seed))
    assert pts.shape == (40, 3) and np.isfinite(pts).all()
    if relation_defined(b, rel):
        assert holds(pts, rel, b).all()
    else:  # in_front of a box without a front: in front of one of the four horizontal sides
        ok = np.zeros(len(pts), bool)
        for side in np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0.0]]):
            ok |= holds(pts, rel, Box(b.bounds, side))
        assert ok.all()
