"""Stage I (vlmplan.perceive.perceive): candidates from the oracle on a toy scene, clones, call
counts per mode, NoCandidates, and every built-in scene's example requests."""

from __future__ import annotations

import functools
import importlib.util

import numpy as np
import pytest

from vlmplan.errors import NoCandidates, PerceptionError
from vlmplan.perceive import PerceiveConfig, perceive, refine
from vlmplan.prm import RoadmapConfig, build_roadmap
from vlmplan.relations import relation_holds
from vlmplan.render import six_views
from vlmplan.scenes import data_dir, load_builtin, scene_entry, scene_names
from vlmplan.segment.ground_truth import GroundTruthSegmenter
from vlmplan.task import POI, Task
from vlmplan.vlm import make_vlm

SIZE = 64
TASK = Task((POI("boat", "over"), POI("sign", "in_front")), (POI("buoy"),))  # buoy: arbitrary


@pytest.fixture(scope="module")
def toy_roadmap(toy_scene):
    return build_roadmap(toy_scene, RoadmapConfig(n_samples=200))


@pytest.fixture(scope="module")
def toy_refined(toy_scene, toy_roadmap):
    """Stage I with refinement: the toy boat's footprint is small, so 'over' needs the nodes that
    refinement adds above its located box (the plain roadmap has none there)."""
    vlm = make_vlm("oracle")
    first = perceive(toy_scene, toy_roadmap, TASK, vlm, PerceiveConfig(render_size=SIZE), progress=False,
                     require_all=False)
    roadmap, p = refine(toy_scene, toy_roadmap, first, vlm, PerceiveConfig(render_size=SIZE), rounds=3,
                        progress=False)
    return first, roadmap, p


@pytest.fixture(scope="module")
def toy_perception(toy_refined):
    return toy_refined[2]


def test_every_poi_gets_candidates(toy_perception):
    counts = toy_perception.counts()
    assert set(counts) == {"boat", "sign", "buoy"}
    assert all(c >= 1 for c in counts.values()), counts
    assert toy_perception.clusters == [[c.node for c in cs] for cs in toy_perception.candidates]


def test_candidates_satisfy_the_ground_truth(toy_scene, toy_refined, toy_perception):
    toy_roadmap = toy_refined[1]
    seg = GroundTruthSegmenter()
    for j, (poi, cands) in enumerate(zip(TASK.pois, toy_perception.candidates)):
        obj = toy_scene.object(poi.name)
        for c in cands:
            assert c.poi == poi.name and c.poi_index == j
            np.testing.assert_array_equal(c.position, toy_roadmap.nodes[c.node])
            assert relation_holds(c.position[None], obj, poi.relation)[0]
            assert c.judgement.visible and c.judgement.relation_ok
            assert c.saliency > 0.5
            # re-render the best view independently: the same saliency, and the POI is in it
            view = six_views(toy_scene, c.position, SIZE)[c.view]
            assert seg.segment(view, poi.name, toy_scene).saliency == pytest.approx(c.saliency)
            assert c.keyframe is not None and c.keyframe.shape == (SIZE, SIZE, 3)
            # the look-at target is a point of the object (mean of its visible surface points)
            lo, hi = obj.bounds
            assert np.all(c.target >= lo - 0.05) and np.all(c.target <= hi + 0.05)
            assert c.centroid_px is not None


def test_candidates_are_exactly_the_papers_indicator(toy_scene, toy_refined, toy_perception):
    """candidate <=> judged visible and relation holds and saliency > 0.5 (no node is missed),
    and the oracle's relation answers are the relation geometry at every node."""
    p = toy_perception
    toy_roadmap = toy_refined[1]
    for j, poi in enumerate(TASK.pois):
        expect = np.flatnonzero(p.visible[:, j] & p.relation_ok[:, j] & (p.saliency[:, j] > 0.5))
        assert sorted(c.node for c in p.candidates[j]) == expect.tolist()
        truth = relation_holds(toy_roadmap.nodes, toy_scene.object(poi.name), poi.relation)
        asked = p.extra["asked"][:, j]
        np.testing.assert_array_equal(p.relation_ok[asked, j], truth[asked])
        # gating: the judge is asked only where the segmenter found the POI salient
        assert (p.saliency[asked, j] > 0.5).all()
    # and some nodes are not candidates: the indicator is selective
    assert sum(len(c) for c in p.candidates) < len(TASK.pois) * toy_roadmap.n


def test_a_node_serving_two_pois_is_cloned(toy_perception):
    lists = [{c.node: c for c in cs} for cs in toy_perception.candidates]
    shared = [(a, b, n) for a in range(3) for b in range(a + 1, 3) for n in set(lists[a]) & set(lists[b])]
    assert shared, "no node serves two POIs in the toy scene"
    for a, b, n in shared:
        ca, cb = lists[a][n], lists[b][n]
        assert ca is not cb and ca.poi != cb.poi and (ca.poi_index, cb.poi_index) == (a, b)
        np.testing.assert_array_equal(ca.position, cb.position)
        assert n in toy_perception.clusters[a] and n in toy_perception.clusters[b]


def test_gating_keeps_the_candidates_and_saves_calls(toy_scene):
    """The indicator is a conjunction: judging only where the segmenter finds a POI salient
    finds exactly the candidates of judging every node, for fewer calls."""
    rm = build_roadmap(toy_scene, RoadmapConfig(n_samples=100, spacing=3.0))
    every = perceive(toy_scene, rm, TASK, make_vlm("oracle"), PerceiveConfig(render_size=32, gate=False),
                     progress=False, require_all=False)
    gated = perceive(toy_scene, rm, TASK, make_vlm("oracle"), PerceiveConfig(render_size=32, verify=False),
                     progress=False, require_all=False)
    assert gated.clusters == every.clusters
    assert every.calls == rm.n and gated.calls < every.calls
    verified = perceive(toy_scene, rm, TASK, make_vlm("oracle"), PerceiveConfig(render_size=32), progress=False,
                        require_all=False)
    assert verified.calls <= gated.calls
    for a, b in zip(verified.clusters, every.clusters):  # the verifier only skips nodes that cannot serve
        assert set(a) <= set(b)


def test_per_poi_makes_k_times_the_calls(toy_scene):
    rm = build_roadmap(toy_scene, RoadmapConfig(n_samples=100, spacing=3.0))
    cfg = PerceiveConfig(render_size=32, gate=False)
    batched = perceive(toy_scene, rm, TASK, make_vlm("oracle"), cfg, progress=False, require_all=False)
    per_poi = perceive(toy_scene, rm, TASK, make_vlm("oracle"), PerceiveConfig(render_size=32, mode="per_poi", gate=False),
                       progress=False, require_all=False)
    assert batched.calls == rm.n
    assert per_poi.calls == len(TASK.pois) * batched.calls
    assert per_poi.mode == "per_poi" and batched.mode == "batched"
    assert per_poi.counts() == batched.counts()  # same answers, only the bill differs
    # chunking changes nothing either
    chunked = perceive(toy_scene, rm, TASK, make_vlm("oracle"), PerceiveConfig(render_size=32, chunk=3, gate=False),
                       progress=False, require_all=False)
    assert chunked.clusters == batched.clusters


def test_a_poi_nobody_sees_raises_no_candidates(toy_scene):
    """Inside the 1 m buoy (a closed solid) there is no free node, so nobody sees it 'inside'."""
    rm = build_roadmap(toy_scene, RoadmapConfig(n_samples=100, spacing=3.0))
    task = Task((POI("boat"),), (POI("buoy", "inside"),))
    with pytest.raises(NoCandidates) as e:
        perceive(toy_scene, rm, task, make_vlm("oracle"), PerceiveConfig(render_size=32), progress=False)
    msg = str(e.value)
    assert "'buoy'" in msg and "'inside'" in msg and f"judged {rm.n} nodes" in msg
    assert isinstance(e.value, PerceptionError)
    p = perceive(toy_scene, rm, task, make_vlm("oracle"), PerceiveConfig(render_size=32), progress=False,
                 require_all=False)
    assert p.counts()["buoy"] == 0 and p.counts()["boat"] >= 1


# ---- every built-in scene ----------------------------------------------------------------------

def _missing(name):
    entry = scene_entry(name)
    if entry.builder and importlib.util.find_spec(f"vlmplan.scenes.{entry.builder}") is None:
        return f"scene {name!r}: builder module vlmplan.scenes.{entry.builder} does not exist yet"
    if entry.data_file and not (data_dir() / entry.data_file).exists():
        return f"scene {name!r}: data file {data_dir() / entry.data_file} does not exist yet"
    return None


def _request_params():
    out = []
    for name in scene_names():
        why = _missing(name)
        if why:
            out.append(pytest.param(name, -1, marks=pytest.mark.skip(reason=why), id=f"{name}-missing"))
            continue
        for i in range(len(load_builtin(name).requests)):
            marks = [pytest.mark.slow]
            out.append(pytest.param(name, i, marks=marks, id=f"{name}-request{i}"))
    return out


@functools.lru_cache(maxsize=None)
def _scene_perception(name):
    """One perception per scene covering every POI of all its requests. A name that comes with
    two relations is asked twice under two names ("boat" and "the boat"; both resolve to the
    object), so one pass over the nodes judges every (object, relation) pair."""
    scene = load_builtin(name)
    oracle = make_vlm("oracle")
    pois, index = [], {}
    for i, request in enumerate(scene.requests):
        for poi in oracle.extract(request, scene=scene).pois:
            key = (poi.name, poi.relation)
            if key not in index:
                taken = {p.name for p in pois}
                label = poi.name if poi.name not in taken else f"the {poi.name}"
                assert scene.object(label).name == poi.name
                index[key] = len(pois)
                pois.append(POI(label, poi.relation))
    roadmap = build_roadmap(scene, RoadmapConfig(n_samples=400))
    config = PerceiveConfig(render_size=128)
    perception = perceive(scene, roadmap, Task((), tuple(pois)), oracle, config, progress=False, require_all=False)
    # as plan() does: judge-guided refinement where a POI has no candidate (the single Poisson
    # pass leaves too few nodes near small objects: e.g. the stadium's goals, the city's red car)
    roadmap, perception = refine(scene, roadmap, perception, oracle, config, rounds=3, progress=False)
    return scene, perception, index


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:roadmap of")  # a dropped stray component is reported by test_prm
@pytest.mark.parametrize("name, i", _request_params())
def test_oracle_finds_candidates_for_every_builtin_request(name, i):
    scene, perception, index = _scene_perception(name)
    task = make_vlm("oracle").extract(scene.requests[i], scene=scene)
    counts = [len(perception.candidates[index[(p.name, p.relation)]]) for p in task.pois]
    missing = [f"{p.name} ({p.relation})" for p, c in zip(task.pois, counts) if c == 0]
    assert not missing, f"{name}: no candidate for {missing} in {scene.requests[i]!r}"
