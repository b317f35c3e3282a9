"""Locating a POI from mask points (vlmplan.locate): a robust box that survives a mask that bleeds
and a mask of the wrong object, which the plain trimmed box does not."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from vlmplan.locate import PointPool, locate, locate_robust

TRUE = np.array([[0.0, 0.0, 0.0], [4.0, 2.0, 3.0]])


def _face_views(rng, n_views: int = 10, per_view: int = 300) -> list[np.ndarray]:
    """Surface points of the TRUE box as views from around it would see them: each view the two or
    three faces turned towards its direction."""
    views = []
    for k in range(n_views):
        a = 2 * np.pi * k / n_views
        d = np.array([np.cos(a), np.sin(a), 0.6])
        pts = rng.uniform(TRUE[0], TRUE[1], (per_view * 3, 3))
        axis = rng.integers(0, 3, len(pts))
        side = np.where(d[axis] > 0, TRUE[1, axis], TRUE[0, axis])
        pts[np.arange(len(pts)), axis] = side
        views.append(pts[:per_view])
    return views


def _pool(views) -> PointPool:
    pool = PointPool(1, seed=0)
    for v in views:
        pool.add(0, v)
    return pool


def test_a_bleeding_mask_and_the_wrong_object_do_not_move_the_box():
    rng = np.random.default_rng(0)
    clean = _face_views(rng)
    bleed = np.concatenate([clean[0][:150], rng.uniform([-6, -6, 0], [10, 8, 9], (150, 3)),  # the background behind
                            np.c_[rng.uniform(-5, 9, (150, 2)), np.zeros(150)]])  # and the ground around it
    wrong = rng.uniform([20, 20, 0], [23, 22, 6], (300, 3))  # another object, 20 m away
    views = clean + [bleed, wrong]
    plain = locate(np.concatenate(views))
    robust = _pool(views).boxes()[0]
    assert np.abs(robust.bounds - TRUE).max() < 0.3, robust.bounds
    assert np.abs(plain.bounds - TRUE).max() > 5.0  # control: the trimmed box is pulled away
    assert np.abs(_pool(clean).boxes()[0].bounds - TRUE).max() < 0.3  # and clean views keep it


def test_too_few_views_to_vote_is_the_plain_box():
    rng = np.random.default_rng(1)
    views = _face_views(rng, n_views=2)
    pts = np.concatenate(views)
    ids = np.repeat([0, 1], [len(v) for v in views])
    assert np.array_equal(locate_robust(pts, ids).bounds, locate(pts).bounds)
    assert locate_robust(np.zeros((5, 3)), np.arange(5)) is None  # too few points


@settings(max_examples=25, deadline=None)
@given(st.integers(3, 12), st.integers(0, 10_000))
def test_the_robust_box_of_clean_views_is_about_the_plain_one(n_views, seed):
    rng = np.random.default_rng(seed)
    views = _face_views(rng, n_views, 120)
    pts = np.concatenate(views)
    ids = np.concatenate([np.full(len(v), k) for k, v in enumerate(views)])
    robust, plain = locate_robust(pts, ids), locate(pts)
    tol = 0.02 * plain.size + 1e-9  # both are trimmed boxes (1% a side), so the subset's may reach a little out
    assert np.all(robust.bounds[0] >= plain.bounds[0] - tol) and np.all(robust.bounds[1] <= plain.bounds[1] + tol)
    assert np.all(robust.size >= 0.8 * plain.size)  # corroborated points cover the object


def test_the_pool_keeps_views_apart_and_caches_boxes():
    pool = PointPool(2, capacity=500, seed=0)
    rng = np.random.default_rng(2)
    for v in _face_views(rng, 4, 200):
        pool.add(0, v)
    assert pool.views == [4, 0] and len(pool.points[0]) == len(pool.view_ids[0]) == 500
    assert set(np.unique(pool.view_ids[0])) == {0, 1, 2, 3}
    first = pool.boxes()
    assert pool.boxes()[0] is first[0] and first[1] is None  # unchanged pool: the same box object
    pool.add(0, rng.uniform(0, 1, (50, 3)))
    assert pool.boxes()[0] is not first[0]
