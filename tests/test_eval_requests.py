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


def test_requests_ask_only_for_relations_a_vehicle_can_fly():
    """Over a door set in the lab's wall there is no free point (the region above it is a few
    centimetres wide): generated requests never ask for it, and every relation they ask for has a
    free viewpoint where it holds, checked here with the exact collision test of the soak."""
    import numpy as np

    from vlmplan.eval.requests import flyable_relations
    from vlmplan.experiments.mesh_check import inside_solid, mesh_distance, mesh_index
    from vlmplan.prm import default_margin
    from vlmplan.relations import Box, sample_region

    lab = load_scene("lab")
    index = mesh_index(lab.vertices, lab.faces)
    assert "over" not in flyable_relations(lab, lab.object("door"))
    assert "over" in flyable_relations(lab, lab.object("table"))
    rng = np.random.default_rng(0)
    for r in generate_requests(lab, 30, seed=3):
        for p in r.task.pois:
            assert p.relation in flyable_relations(lab, lab.object(p.name), 3)
            pts = sample_region(Box.of(lab.object(p.name)), p.relation, 256, rng)
            free = (mesh_distance(pts, index) >= default_margin(lab)) & ~inside_solid(pts, lab)
            assert free.any(), (p.name, p.relation)
