"""Grading against the intended task (vlmplan.eval.grading): a dropped or misread POI, a refused
plan and an unannotated name are failures; the intended relation is the one graded."""

from __future__ import annotations

import numpy as np
import pytest

from vlmplan.eval.grading import grade_intended, grade_refused, intended_task
from vlmplan.relations import Box, relation_holds
from vlmplan.task import POI, Task


@pytest.fixture(scope="module")
def yard():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from plan_scene import build_yard

    return build_yard()


def _above(scene, name):
    b = Box.of(scene.object(name))
    return np.array([*b.center[:2], b.bounds[1, 2] + 2.0])


def test_the_intended_relation_is_graded_not_the_extracted_one(yard):
    intended = Task((POI("crate", "over"), POI("tower", "around")))
    beside = Box.of(yard.object("crate")).center + np.array([4.0, 0.0, 0.0])
    misread = Task((POI("wooden crate", "around"), POI("tower", "around")))  # 'over' read as 'around'
    pos = np.array([beside, _above(yard, "tower") + np.array([4.0, 0.0, -6.0])])
    assert relation_holds(pos[:1], Box.of(yard.object("crate")), "around")[0]  # what the plan was graded on
    gt = [{"seen": True}, {"seen": True}]
    g = grade_intended(yard, intended, misread, gt, pos, {"wooden crate": 1.0, "tower": 2.0})
    assert [r["served"] for r in g["per_poi"]] == [False, True]
    assert g["per_poi"][0]["why"] == "relation fails at the visit" and g["success"] == 0.5 and g["order_ok"]
    ok = grade_intended(yard, intended, intended, gt, np.array([_above(yard, "crate"), pos[1]]))
    assert ok["served"] == 2 and ok["success"] == 1.0


def test_dropped_unseen_and_unknown_pois_fail_and_order_is_checked(yard):
    intended = Task((POI("crate", "over"), POI("van", "arbitrary")), (POI("helicopter"),))
    planned = Task((POI("van", "arbitrary"),))  # the crate dropped by extraction
    g = grade_intended(yard, intended, planned, [{"seen": False}], [Box.of(yard.object("van")).center + 5.0],
                       {"van": 3.0})
    why = {r["poi"]: r["why"] for r in g["per_poi"]}
    assert why == {"crate": "not in the planned task", "van": "not seen", "helicopter": "not an annotated object"}
    assert g["served"] == 0 and g["pois"] == 3 and g["order_ok"] is False
    late = grade_intended(yard, Task((POI("crate", "over"), POI("tower", "around"))),
                          Task((POI("crate", "over"), POI("tower", "around"))), [{"seen": True}] * 2,
                          [_above(yard, "crate"), _above(yard, "tower")], {"crate": 9.0, "tower": 2.0})
    assert late["served"] == 2 and late["order_ok"] is False  # both served, in the wrong order


def test_a_refused_plan_fails_every_intended_poi(yard):
    g = grade_refused(Task((POI("crate", "over"), POI("tower"))), yard)
    assert (g["pois"], g["served"], g["success"]) == (2, 0, 0.0)
    assert {r["why"] for r in g["per_poi"]} == {"the plan was refused"}
    assert grade_refused(None, yard) is None


def test_the_intended_task_of_a_builtin_request_is_its_rule_reading(yard):
    t = intended_task(yard, request=yard.requests[0])
    assert [(p.name, p.relation) for p in t.pois] == [("crate", "over"), ("tower", "around"), ("van", "in_front")]
    given = Task((POI("van"),)).to_dict()
    assert intended_task(yard, request=yard.requests[0], intended=given).pois == (POI("van"),)
    assert intended_task(yard, task=given).pois == (POI("van"),)
    assert intended_task(yard, request="fly over the helicopter") is None  # nothing the scene names
