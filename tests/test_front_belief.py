"""vlmplan.front_belief: what the judge's 'in front' answers say about where an object faces."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vlmplan.front_belief import FrontBelief, fibonacci_directions
from vlmplan.relations import Box, relation_holds


def _scene(rng, yaw, size):
    true = Box(np.array([-size / 2, size / 2]) + np.array([0.0, 0.0, size[2] / 2]),
               np.array([np.cos(yaw), np.sin(yaw), 0.0]))
    r = 3.0 * true.radius / np.sin(np.radians(7.5)) / 4
    pts = true.center + rng.uniform(-r, r, (300, 3)) * np.array([1, 1, 0.4])
    pts[:, 2] = np.abs(pts[:, 2])
    return true, pts


def test_directions_cover_the_sphere_within_the_margin():
    d = fibonacci_directions(400)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    probe = fibonacci_directions(5000)
    gap = np.degrees(np.arccos((probe @ d.T).max(axis=1).min()))
    assert gap < FrontBelief().margin_deg  # the true front is always within the margin of one


def _ring(box, angles_deg, dist, z=0.0):
    a = np.radians(np.asarray(angles_deg, float))
    return box.center + np.stack([dist * np.cos(a), dist * np.sin(a), np.full(len(a), z)], axis=1)


@settings(max_examples=40, deadline=None)
@given(st.floats(0, 2 * np.pi), st.floats(2, 20), st.floats(2, 20), st.floats(1, 10), st.floats(0.6, 1.0),
       st.integers(1, 2), st.integers(0, 10_000))
def test_consistent_answers_never_rule_out_a_true_front_viewpoint(yaw, sx, sy, sz, shrink, votes, seed):
    """With answers from the definition itself (the oracle), every viewpoint that is in front stays
    possible, whatever was asked and however much smaller the located box (same centre) is."""
    rng = np.random.default_rng(seed)
    true, pts = _scene(rng, yaw, np.array([sx, sy, sz]))
    located = Box(true.center + (true.bounds - true.center) * shrink)
    yes = relation_holds(pts, true, "in_front")
    belief = FrontBelief(votes=votes)
    for p, y in zip(pts[:150], yes[:150]):
        belief.observe(p, bool(y))
    assert belief.possible(pts[yes], located).all()


def test_answers_from_behind_rule_out_the_back_and_keep_the_front():
    true = Box(np.array([[-3.0, -3.0, 0.0], [3.0, 3.0, 4.0]]), np.array([1.0, 0.0, 0.0]))
    belief = FrontBelief()
    asked = np.concatenate([_ring(true, np.arange(60, 301, 10), d, z) for d in (20, 30) for z in (0.0, 8.0)])
    behind = _ring(true, np.arange(120, 241, 15), 25.0)
    front = _ring(true, [-20, 0, 20], 25.0)
    assert belief.possible(behind, true).all()
    for p in asked:
        belief.observe(p, bool(relation_holds(p[None], true, "in_front")[0]))  # all no: none within 45 deg
    assert not belief.possible(behind, true).any()
    assert belief.possible(front, true).all()
    assert belief.chance(front, true).min() > belief.chance(_ring(true, [90, 270], 25.0), true).max()


def test_a_yes_narrows_the_front_to_its_cone():
    true = Box(np.array([[-2.0, -2.0, 0.0], [2.0, 2.0, 3.0]]))
    belief = FrontBelief(votes=1)
    belief.observe(true.center + (15.0, 0.0, 0.0), True)
    assert belief.possible(_ring(true, [0, 30, -30, 90], 15.0), true).all()  # a front 45 deg off still fits 90
    assert not belief.possible(_ring(true, [120, 180, 240], 15.0), true).any()


def test_contradictions_give_up_rather_than_rule_everything_out():
    true = Box(np.array([[-2.0, -2.0, 0.0], [2.0, 2.0, 3.0]]))
    belief = FrontBelief(votes=1)
    for p in _ring(true, np.arange(0, 360, 30), 15.0):  # a yes on every side: no front fits them all
        belief.observe(p, True)
    assert belief.alive(true).all()
    assert belief.possible(_ring(true, np.arange(0, 360, 45), 15.0), true).all()


def test_one_wrong_no_does_not_rule_out_the_front_with_two_votes():
    true = Box(np.array([[-2.0, -2.0, 0.0], [2.0, 2.0, 3.0]]))
    for votes, kept in ((2, True), (1, False)):
        belief = FrontBelief(votes=votes)
        plus_x = int(np.argmax(belief.directions() @ np.array([1.0, 0.0, 0.0])))
        belief.observe(true.center + (15.0, 0.0, 0.0), False)  # a judge's mistake if the front is +x
        assert bool(belief.alive(true)[plus_x]) is kept


def test_likely_fronts_are_kept_directions_spread_over_what_is_left():
    true = Box(np.array([[-3.0, -3.0, 0.0], [3.0, 3.0, 4.0]]), np.array([1.0, 0.0, 0.0]))
    belief = FrontBelief()
    assert belief.likely_fronts(true) is None  # no answer yet: nothing to aim at
    for p in np.concatenate([_ring(true, np.arange(60, 301, 10), d) for d in (20, 30)]):
        belief.observe(p, bool(relation_holds(p[None], true, "in_front")[0]))
    fronts = belief.likely_fronts(true, k=8)
    assert 1 < len(fronts) <= 8
    np.testing.assert_allclose(np.linalg.norm(fronts, axis=1), 1.0)
    kept = belief.directions()[belief.alive(true)]
    assert all(np.min(np.linalg.norm(kept - f, axis=1)) < 1e-12 for f in fronts)  # only kept directions
    assert np.degrees(np.arccos(fronts @ true.front)).max() < 90  # none behind, where every answer said no
    assert np.degrees(np.arccos(fronts @ true.front)).min() < 20  # and the true front among them


def test_viewpoints_aimed_at_likely_fronts_are_in_front_of_one_of_them():
    from vlmplan.relations import sample_region

    box = Box(np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]]))
    sides = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    pts = sample_region(box, "in_front", 60, np.random.default_rng(0), sides=sides)
    ok = np.zeros(len(pts), bool)
    for f in sides:
        ok |= relation_holds(pts, Box(box.bounds, f), "in_front")
    assert ok.all()
