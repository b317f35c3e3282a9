"""Generated requests and the POI-extraction check (paper IV-E)."""

from __future__ import annotations

import sys
from pathlib import Path

from vlmplan.eval.extraction import extraction_check, same_task
from vlmplan.eval.requests import generate_requests
from vlmplan.scenes import load_scene
from vlmplan.task import POI, Task
from vlmplan.vlm import make_vlm

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import build_yard  # noqa: E402


def test_generated_requests_are_seeded_and_name_annotated_objects():
    scene = build_yard()
    a, b = generate_requests(scene, 12, seed=3), generate_requests(scene, 12, seed=3)
    assert [r.text for r in a] == [r.text for r in b] and len(a) == 12
    assert [r.text for r in a] != [r.text for r in generate_requests(scene, 12, seed=4)]
    names = set(scene.object_names)
    for r in a:
        assert {p.name for p in r.task.pois} <= names
        for p in r.task.pois:  # in_front only where the scene annotates a front
            assert p.relation != "in_front" or scene.find_object(p.name).front is not None
    assert any(r.task.ordered for r in a) and any(not r.task.ordered for r in a)


def test_the_oracle_extracts_the_intended_task_of_generated_requests():
    for scene in (build_yard(), load_scene("lab")):
        res = extraction_check(scene, make_vlm("oracle"), generate_requests(scene, 25, seed=0))
        assert res["n"] == 25 and res["rate"] == 1.0, res["failures"][:2]


def test_same_task_resolves_aliases_and_ignores_unordered_order():
    scene = build_yard()
    a = Task((POI("crate", "over"),), (POI("van", "in_front"), POI("tower", "around")))
    b = Task((POI("wooden crate", "over"),), (POI("water tower", "around"), POI("blue van", "in_front")))
    assert same_task(scene, a, b)
    assert not same_task(scene, a, Task((), (POI("crate", "over"), POI("van", "in_front"), POI("tower", "around"))))
    assert not same_task(scene, a, Task((POI("crate", "around"),), a.unordered))
