"""Metrics graded with the paper's definitions, whatever planned: hand-picked visits on the toy scene."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from vlmplan.metrics import clip_scores, ground_truth_visits, order_satisfied
from vlmplan.orient import poi_directions
from vlmplan.task import POI, Task


def _visits(scene, task, positions):
    targets = np.array([scene.object(p.name).center for p in task.pois])
    return ground_truth_visits(scene, task, positions, poi_directions(positions, targets), (160, 120), 60.0)


def test_relation_and_sight_are_graded_at_the_visit(toy_scene):
    """The boat (1.5 x 1 x 1 m box centred at (2, 0, 1), front +x): from 2.5 m above it is over it;
    from 3 m in front of its +x face it is not; both see it."""
    task = Task((), (POI("boat", "over"), POI("the boat", "over")))
    gt = _visits(toy_scene, task, np.array([[2.0, 0.0, 4.0], [5.75, 0.0, 1.0]]))
    assert [g["relation_ok"] for g in gt] == [True, False]
    assert all(g["seen"] for g in gt)
    assert gt[0]["distance_m"] == pytest.approx(2.5) and gt[1]["distance_m"] == pytest.approx(3.0)
    assert gt[0]["apparent_size_deg"] > gt[1]["apparent_size_deg"] > 15.0


def test_in_front_without_a_front_is_unknown(toy_scene):
    """The buoy has no annotated front: in_front is unknown (None), not 'around'."""
    task = Task((), (POI("buoy", "in_front"),))
    gt = _visits(toy_scene, task, np.array([[-2.0, 4.0, 1.0]]))
    assert gt[0]["relation_ok"] is None and gt[0]["seen"]


def test_a_camera_looking_away_does_not_cover_the_poi(toy_scene):
    task = Task((), (POI("boat", "around"),))
    p = np.array([[5.0, 0.0, 1.0]])
    away = poi_directions(p, p + [[1.0, 0.0, 0.0]])
    gt = ground_truth_visits(toy_scene, task, p, away, (160, 120), 60.0)
    assert gt[0]["relation_ok"] and not gt[0]["seen"]


def test_order_uses_visit_times_then_route_order():
    task = Task((POI("a"), POI("b")), ())
    assert order_satisfied(task, {"a": 1.0, "b": 2.0})
    assert not order_satisfied(task, {"a": 3.0, "b": 2.0})


def test_clip_pairs_each_poi_with_its_own_views(monkeypatch):
    """Visiting order differs from task order: each POI still gets its own keyframe and candidate view."""
    import vlmplan.clip_score as cs

    seen = {}
    monkeypatch.setattr(cs, "poi_clip_scores", lambda views, path: seen.update(views) or {k: 0.0 for k in views})
    img = {n: np.full((2, 2, 3), i, np.uint8) for i, n in enumerate(("a", "b"))}
    plan = SimpleNamespace(
        ground_truth=[{"poi": "a", "view": SimpleNamespace(rgb=img["a"])}, {"poi": "b", "view": SimpleNamespace(rgb=img["b"])}],
        route=SimpleNamespace(visits=[SimpleNamespace(poi="b", keyframe=img["b"] + 10),
                                      SimpleNamespace(poi="a", keyframe=img["a"] + 10)]))
    clip_scores(plan, "/nowhere")
    for n in ("a", "b"):
        assert all(int(v[0, 0, 0]) % 10 == int(img[n][0, 0, 0]) for v in seen[n])
