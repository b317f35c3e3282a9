"""Grading a plan against the task the user meant, not the one the judge extracted.

A plan's own metrics (vlmplan.metrics) grade its visits against the task it planned, the
extracted one: a judge that drops a POI or mistakes "over" for "around" would then be graded on
its own mistake. Here every POI of the **intended** task counts, from the scene's annotations:

* served: the plan has a visit of the same object (names resolved through the scene's
  annotations, so "the blue van" and "van" are one), the flown keyframe there sees it (the
  paper's saliency > 0.5 on the ground-truth mask) and the **intended** relation holds at the
  visit position;
* a POI the plan never visits, whose name does not resolve to an annotated object, or whose
  relation is undefined for it (in front of an object without an annotated front) is a failure;
* order: the intended ordered POIs are visited in their order (each the first time it is served);
* a refused plan (no visits) fails every intended POI.

The intended task is a generated request's own task (vlmplan.eval.requests), a task file's task,
or, for a built-in request, the rule-based parser's reading of it against the scene's names
(the parser vlmplan's built-in requests are tested with; ``intended_task``).
"""

from __future__ import annotations

import numpy as np

from ..errors import VlmplanError
from ..relations import Box, relation_truth
from ..task import Task


def intended_task(scene, request: str | None = None, task: dict | None = None,
                  intended: dict | None = None) -> Task | None:
    """The task the user meant (module docstring), or None where none is known (no annotations)."""
    if intended is not None:
        return Task.from_dict(intended)
    if task is not None:
        return Task.from_dict(task)
    if request is None or not scene.objects:
        return None
    from ..vlm.rules import parse_request

    try:
        return parse_request(request, [(a, o.name) for o in scene.objects for a in o.names])
    except VlmplanError:
        return None


def grade_intended(scene, intended: Task, planned: Task | None, ground_truth: list[dict] | None,
                   visit_positions, visit_times: dict | None = None) -> dict:
    """Per intended POI whether the plan serves it, with counts (module docstring).

    planned: the task the plan planned (None for a refused run); ground_truth: its per-POI
    ground truth (vlmplan.metrics.ground_truth_visits, in ``planned.pois`` order); visit_positions
    (k, 3) metres in the same order; visit_times: POI name -> seconds (for the order check)."""
    rows = []
    where: dict[str, int] = {}
    if planned is not None:
        for i, p in enumerate(planned.pois):
            obj = scene.find_object(p.name)
            if obj is not None:
                where.setdefault(obj.name, i)
    pos = np.zeros((0, 3)) if visit_positions is None else np.asarray(visit_positions, float).reshape(-1, 3)
    for q in intended.pois:
        obj = scene.find_object(q.name)
        row = {"poi": q.name, "relation": q.relation, "visited": False, "seen": False, "relation_ok": False,
               "served": False, "why": ""}
        if obj is None:
            row["why"] = "not an annotated object"
        elif obj.name not in where:
            row["why"] = "not in the planned task" if planned is not None else "the plan was refused"
        else:
            i = where[obj.name]
            g = (ground_truth or [{}] * (i + 1))[i]
            truth = relation_truth(pos[i][None], Box.of(obj), q.relation)
            row.update(visited=True, seen=bool(g.get("seen")), relation_ok=bool(truth is not None and truth[0]))
            row["served"] = row["seen"] and row["relation_ok"]
            row["why"] = ("" if row["served"] else "relation undefined for it" if truth is None
                          else "not seen" if not row["seen"] else "relation fails at the visit")
        rows.append(row)
    order_ok = None
    if planned is not None and visit_times and intended.ordered:
        t = []
        for q in intended.ordered:
            obj = scene.find_object(q.name)
            i = where.get(obj.name) if obj is not None else None
            t.append(None if i is None else visit_times.get(planned.pois[i].name))
        order_ok = all(x is not None for x in t) and all(a <= b for a, b in zip(t, t[1:]))
    served = sum(r["served"] for r in rows)
    return {"pois": len(rows), "served": served, "success": served / len(rows) if rows else float("nan"),
            "order_ok": order_ok, "per_poi": rows}


def grade_plan(scene, intended: Task | None, plan) -> dict | None:
    """:func:`grade_intended` for a finished vlmplan.Plan (None without an intended task)."""
    if intended is None:
        return None
    return grade_intended(scene, intended, plan.task, plan.ground_truth, plan.visit_positions, plan.visit_times)


def grade_refused(intended: Task | None, scene) -> dict | None:
    """A refused run: every intended POI fails."""
    if intended is None:
        return None
    return grade_intended(scene, intended, None, None, None)
