"""Route expansion on the roadmap: every POI visited, ordered ones in order, edges real."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import build_yard  # noqa: E402

from vlmplan.errors import InfeasibleRoute
from vlmplan.perceive import PerceiveConfig, perceive_roadmap
from vlmplan.prm import RoadmapConfig, build_roadmap
from vlmplan.route import build_route
from vlmplan.task import POI, Task
from vlmplan.vlm.oracle import OracleJudge


@pytest.fixture(scope="module")
def setup():
    scene = build_yard()
    task = Task((POI("van", "in_front"), POI("crate", "over")), (POI("tower", "around"),))
    # seed 1: a node over the crate (seed 0 had one only while the field ignored the ground below
    # its grid and let nodes 1.0 m above it pass for twice the 0.58 m margin)
    roadmap = build_roadmap(scene, RoadmapConfig(n_samples=300, spacing_frac=0.09, seed=1))
    perception = perceive_roadmap(scene, roadmap, task, OracleJudge(), PerceiveConfig(render_size=64), progress=False)
    return scene, task, roadmap, perception


@pytest.mark.parametrize("method", ["dp", "mtz", "dfj", "greedy", "random"])
def test_route_visits_everything_in_order(setup, method):
    scene, task, roadmap, perception = setup
    rt = build_route(scene, roadmap, perception, method=method)
    order = [i for ps in rt.pois for i in ps]
    assert sorted(order) == list(range(len(task.pois)))
    ordered_pos = [order.index(i) for i in task.order]
    assert ordered_pos == sorted(ordered_pos)
    edges = {tuple(sorted(e)) for e in roadmap.edges.tolist()}
    for a, b in zip(rt.nodes[:-1], rt.nodes[1:]):
        assert tuple(sorted((int(a), int(b)))) in edges  # consecutive waypoints are roadmap edges
    # each POI waypoint is one of that POI's candidates
    for w, ps in enumerate(rt.pois):
        for i in ps:
            assert rt.nodes[w] in [c.node for c in perception.candidates[i]]
    assert rt.length == pytest.approx(rt.solution.cost, rel=1e-9, abs=1e-9)


def test_exact_methods_agree_and_beat_baselines(setup):
    scene, _, roadmap, perception = setup
    costs = {m: build_route(scene, roadmap, perception, method=m).solution.cost for m in ("dp", "mtz", "dfj", "greedy")}
    assert costs["mtz"] == pytest.approx(costs["dp"], rel=1e-6)
    assert costs["dfj"] == pytest.approx(costs["dp"], rel=1e-6)
    assert costs["greedy"] >= costs["dp"] - 1e-9


def test_start_and_end_positions(setup):
    scene, task, roadmap, perception = setup
    start, end = np.array([-15.0, 15.0, 2.0]), np.array([15.0, 15.0, 2.0])
    rt = build_route(scene, roadmap, perception, start=start, end=end)
    np.testing.assert_allclose(rt.positions[0], start)
    np.testing.assert_allclose(rt.positions[-1], end)
    assert rt.nodes[0] == -1 and rt.nodes[-1] == -1


def test_blocked_start_is_a_clear_error(setup):
    scene, _, roadmap, perception = setup
    with pytest.raises(InfeasibleRoute, match="start position"):
        build_route(scene, roadmap, perception, start=scene.object("crate").center)


def test_one_node_serving_every_poi_is_one_waypoint(setup):
    """Free start and end, one node serves every POI: the route is that node alone (no approach leg)."""
    scene, task, roadmap, perception = setup
    shared = perception.candidates[0][0]
    one = dataclasses.replace(perception, candidates=tuple(
        (dataclasses.replace(shared, poi=p.name, poi_index=i),) for i, p in enumerate(task.pois)))
    rt = build_route(scene, roadmap, one)
    assert rt.positions.shape == (1, 3) and rt.nodes.tolist() == [shared.node]
    np.testing.assert_array_equal(rt.positions[0], roadmap.nodes[shared.node])
    assert sorted(rt.pois[0]) == list(range(len(task.pois)))
    assert [i for i in rt.pois[0] if i in task.order] == list(task.order)  # clones keep the order
    assert rt.steps == 0 and rt.length == 0.0 and rt.solution.cost == 0.0
