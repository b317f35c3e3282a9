"""The POI-extraction check of paper IV-E: does a backend's ``extract`` return the intended task?

A generated request (:mod:`vlmplan.eval.requests`) carries the task it was written from. The
extracted task *equals* the intended one when both name the same objects (each POI name resolved
to the scene's annotated object, so "the blue van" and "van" are one object) with the same
relations, the ordered POIs in the same order and the unordered ones as a set. The paper reports
100% for GPT-4o, GPT-4o-mini and Qwen2.5-VL-7B on its requests.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..errors import VlmplanError


def _canon(scene, task) -> tuple[tuple, frozenset]:
    def one(p):
        obj = scene.find_object(p.name)
        return (obj.name if obj is not None else p.name.lower(), p.relation)
    return tuple(one(p) for p in task.ordered), frozenset(one(p) for p in task.unordered)


def same_task(scene, extracted, intended) -> bool:
    """Same objects, relations, order (see the module docstring)."""
    return _canon(scene, extracted) == _canon(scene, intended)


def extraction_check(scene, vlm, requests: Sequence) -> dict:
    """``{"n", "correct", "rate", "failures"}`` for ``vlm.extract`` on generated ``requests``
    (``text``, ``task``); a request the backend cannot extract (an error) counts as wrong and is
    listed in ``failures`` with its error."""
    extra = {"scene": scene} if getattr(vlm, "needs_scene", False) else {}
    correct, failures = 0, []
    for r in requests:
        try:
            # never the scene's names for a real judge: that would grade the hint, not the model
            got = vlm.extract(r.text, scene_hint=list(scene.object_names) if vlm.needs_scene else None, **extra)
        except VlmplanError as e:
            failures.append({"text": r.text, "error": str(e).splitlines()[0]})
            continue
        if same_task(scene, got, r.task):
            correct += 1
        else:
            failures.append({"text": r.text, "got": got.to_dict(), "intended": r.task.to_dict()})
    n = len(requests)
    return {"n": n, "correct": correct, "rate": correct / n if n else float("nan"), "failures": failures}
