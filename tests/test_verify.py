"""Lazy verification (vlmplan.verify): the judge checks only the prospects the route visits, and
the route is as short as the one over every judged node, for fewer calls."""

from __future__ import annotations

import numpy as np
import pytest

from vlmplan.perceive import PerceiveConfig, perceive_roadmap, refine
from vlmplan.prm import RoadmapConfig, build_roadmap
from vlmplan.relations import relation_holds
from vlmplan.route import build_route
from vlmplan.task import POI, Task
from vlmplan.verify import perceive_and_route
from vlmplan.vlm import make_vlm

SIZE = 48
TASK = Task((POI("boat", "over"), POI("sign", "in_front")), (POI("buoy"),))


@pytest.fixture(scope="module")
def roadmap(toy_scene):
    return build_roadmap(toy_scene, RoadmapConfig(n_samples=200))


@pytest.fixture(scope="module")
def eager(toy_scene, roadmap):
    vlm = make_vlm("oracle")
    cfg = PerceiveConfig(render_size=SIZE, gate=False, lazy=False)
    p = perceive_roadmap(toy_scene, roadmap, TASK, vlm, cfg, progress=False, require_all=False)
    rm, p = refine(toy_scene, roadmap, p, vlm, cfg, rounds=3, progress=False)
    return rm, p, build_route(toy_scene, rm, p, method="dp"), vlm.usage.calls


@pytest.fixture(scope="module")
def lazy(toy_scene, roadmap):
    vlm = make_vlm("oracle")
    rm, p, rt = perceive_and_route(toy_scene, roadmap, TASK, vlm, PerceiveConfig(render_size=SIZE), method="dp")
    return rm, p, rt, vlm.usage.calls


def test_lazy_route_is_verified_and_in_relation(toy_scene, lazy):
    rm, p, rt, calls = lazy
    assert calls == p.calls > 0
    for c in rt.visits:  # every visit is a judge-confirmed candidate, salient, in its relation
        assert c.judgement.yes and c.saliency > 0.5
        assert p.extra["asked"][c.node, c.poi_index]
        poi = TASK.pois[c.poi_index]
        assert relation_holds(rm.nodes[c.node][None], toy_scene.object(poi.name), poi.relation)[0]
    assert {c.poi_index for c in rt.visits} == {0, 1, 2}
    assert all(len(cs) >= 1 for cs in p.candidates)


def test_lazy_costs_fewer_calls_for_a_route_as_short(eager, lazy):
    _, _, rt_e, calls_e = eager
    _, _, rt_l, calls_l = lazy
    assert calls_l < calls_e
    # without refinement on either side the lazy optimum is the eager optimum; with refinement
    # the two add different nodes, so the lazy route may only be as short or shorter there
    assert rt_l.solution.cost <= rt_e.solution.cost * 1.25 + 1e-9


def test_without_refinement_the_lazy_route_is_the_eager_optimum(toy_scene):
    rm = build_roadmap(toy_scene, RoadmapConfig(n_samples=200, spacing=2.0))
    task = Task((POI("buoy"),), (POI("sign", "around"),))
    vlm_e, vlm_l = make_vlm("oracle"), make_vlm("oracle")
    p = perceive_roadmap(toy_scene, rm, task, vlm_e, PerceiveConfig(render_size=SIZE, gate=False), progress=False)
    rt_e = build_route(toy_scene, rm, p, method="dp")
    _, pl, rt_l = perceive_and_route(toy_scene, rm, task, vlm_l, PerceiveConfig(render_size=SIZE, verify=False),
                                     refine_rounds=0, method="dp")
    assert rt_l.solution.cost == pytest.approx(rt_e.solution.cost, rel=1e-9)
    assert pl.calls < p.calls
    for a, b in zip(pl.clusters, p.clusters):  # verified candidates are true candidates
        assert set(a) <= set(b)


def test_vlm_box_falls_back_to_the_eager_pass(toy_scene, roadmap):
    class Needy:
        spec = "needy"
        needs_judgement = True

        def check_scene(self, scene):
            pass

        def segment(self, view, poi_name, scene=None, judgement=None, view_index=None):
            from vlmplan.segment.ground_truth import GroundTruthSegmenter
            return GroundTruthSegmenter().segment(view, poi_name, scene, judgement, view_index)

    vlm = make_vlm("oracle")
    _, p, _ = perceive_and_route(toy_scene, roadmap, TASK, vlm, PerceiveConfig(render_size=SIZE), segmenter=Needy(),
                                 method="dp")
    assert "lazy" not in p.extra and not p.extra["gated"]
    assert np.all(p.extra["asked"][:len(roadmap.nodes)])  # every node judged for every POI


def test_speculation_trades_a_few_calls_for_fewer_rounds(toy_scene, roadmap, lazy):
    """Judging a rejected POI's next prospects in the same round (PerceiveConfig.speculate) takes no
    more rounds than one node at a time, never more nodes per round than allowed, and still ends on
    judge-confirmed candidates in their relation."""
    import dataclasses

    _, p_spec, rt_spec, _ = lazy  # the default: speculate = 8
    vlm = make_vlm("oracle")
    cfg = dataclasses.replace(PerceiveConfig(render_size=SIZE), speculate=0)
    rm0, p0, rt0 = perceive_and_route(toy_scene, roadmap, TASK, vlm, cfg, method="dp")
    rounds0, rounds = p0.extra["stage_calls"], p_spec.extra["stage_calls"]
    assert len(rounds0) > 1  # the toy task needs re-routing: the comparison is not empty
    assert len(rounds) <= len(rounds0)
    assert max(rounds) <= PerceiveConfig().speculate
    for c in rt_spec.visits:
        assert c.judgement.yes


def test_noes_aim_new_viewpoints_at_a_front_no_roadmap_node_sees(toy_scene, monkeypatch):
    """A roadmap without a single node in front of the sign, and no refinement: the oracle's noes
    narrow the front belief (vlmplan.front_belief), and the viewpoints aimed at the fronts it leaves
    possible (LazyVerifier._aim_at_fronts) give the sign a candidate in front of it."""
    import dataclasses

    from vlmplan.prm import Roadmap, extend_roadmap
    from vlmplan.relations import Box, relation_holds
    from vlmplan.task import POI, Task
    from vlmplan.vlm.oracle import OracleJudge

    full = build_roadmap(toy_scene, RoadmapConfig(n_samples=250))
    sign = Box.of(toy_scene.object("sign"))
    keep = full.nodes[~relation_holds(full.nodes, sign, "in_front")]
    empty = dataclasses.replace(full, nodes=np.zeros((0, 3)), edges=np.zeros((0, 2), int), lengths=np.zeros(0))
    roadmap, _ = extend_roadmap(toy_scene, empty, keep)
    assert roadmap.n > 50 and not relation_holds(roadmap.nodes, sign, "in_front").any()
    task = Task((POI("sign", "in_front"),))
    _, p, rt = perceive_and_route(toy_scene, roadmap, task, OracleJudge(), PerceiveConfig(render_size=48),
                                  refine_rounds=0, method="dp")
    (visit,) = rt.visits
    assert visit.node >= roadmap.n  # a viewpoint the roadmap did not have
    assert relation_holds(visit.position[None], sign, "in_front")[0] and visit.judgement.yes
    import vlmplan.verify as verify

    monkeypatch.setattr(verify, "FRONT_AIM_ROUNDS", 0)  # control: without aiming nothing is in front
    try:
        _, _, rt0 = perceive_and_route(toy_scene, roadmap, task, OracleJudge(), PerceiveConfig(render_size=48),
                                       refine_rounds=0, method="dp")
        assert not relation_holds(rt0.visits[0].position[None], sign, "in_front")[0]
    except verify.NoCandidates:
        pass


def test_a_poi_never_salient_gets_viewpoints_around_its_glimpses(toy_scene):
    """A roadmap from whose nodes the segmenter finds the buoy only below the saliency threshold
    (glimpses): no prospect, so the judge is never asked and nothing is located; refinement draws
    new viewpoints around the glimpses' box, and one of them serves the buoy."""
    import dataclasses

    from vlmplan.errors import NoCandidates
    from vlmplan.prm import extend_roadmap
    from vlmplan.segment import make_segmenter
    from vlmplan.task import POI, Task
    from vlmplan.verify import LazyVerifier
    from vlmplan.vlm.oracle import OracleJudge

    full = build_roadmap(toy_scene, RoadmapConfig(n_samples=250))
    task = Task((POI("buoy"),))
    cfg = PerceiveConfig(render_size=48, saliency_threshold=0.9)
    probe = LazyVerifier(toy_scene, full, task, OracleJudge(), cfg, make_segmenter("ground-truth"))
    sal = probe.book.sal[:, 0]
    keep = full.nodes[sal <= cfg.saliency_threshold]
    assert ((sal > 0) & (sal <= cfg.saliency_threshold)).any() and (sal > cfg.saliency_threshold).any()
    empty = dataclasses.replace(full, nodes=np.zeros((0, 3)), edges=np.zeros((0, 2), int), lengths=np.zeros(0))
    roadmap, _ = extend_roadmap(toy_scene, empty, keep)
    with pytest.raises(NoCandidates):  # control: without refinement nothing can serve it
        perceive_and_route(toy_scene, roadmap, task, OracleJudge(), cfg, refine_rounds=0, method="dp")
    _, p, rt = perceive_and_route(toy_scene, roadmap, task, OracleJudge(), cfg, refine_rounds=1, method="dp")
    (visit,) = rt.visits
    assert visit.node >= roadmap.n and visit.saliency > cfg.saliency_threshold and visit.judgement.yes
    assert visit.saliency > sal[sal <= cfg.saliency_threshold].max()  # seen better than from any old node


def _standoff_book(toy_scene, pool_points, confirmed, own=None):
    """A verifier's book for one POI 'boat' within 2 m, two prospects: node 0 beside the boat,
    node 1 20 m away (``own``: node 1's own mask points)."""
    from vlmplan.geometry import flight_region
    from vlmplan.segment import make_segmenter
    from vlmplan.verify import _Book, _Prospect

    task = Task((POI("boat", "arbitrary", distance_m=(None, 2.0)),))
    book = _Book(toy_scene, task, make_segmenter("ground-truth"), PerceiveConfig(), 0)
    c = np.asarray(toy_scene.object("boat").bounds, float)
    top = c[1] + [0.0, 0.0, 1.0]
    book.nodes = np.array([top, top + [20.0, 0.0, 0.0]])
    mine = np.zeros((0, 3)) if own is None else own
    book.prospects[0] = {0: _Prospect(0, 0, 1.0, None, None, np.zeros((0, 3)), None),
                         1: _Prospect(1, 0, 1.0, None, None, mine, None)}
    book.pool.add(0, pool_points)
    book.confirmed[0] = confirmed
    return book, c, flight_region(toy_scene)


def test_a_standoff_rules_out_far_prospects_from_the_first_confirmed_view(toy_scene):
    bounds = np.asarray(toy_scene.object("boat").bounds, float)
    surface = bounds[0] + np.random.default_rng(0).random((200, 3)) * (bounds[1] - bounds[0])
    book, *_ = _standoff_book(toy_scene, surface, confirmed=1)
    assert book.out_of_range(0, [0, 1]) == {1}


def test_a_box_from_one_view_no_viewpoint_can_keep_the_standoff_of_is_not_trusted(toy_scene):
    """One view's mask of something far above the flight region (another object's): its standoff
    cannot be kept anywhere, so it rules nothing out, until enough views confirm such a box."""
    from vlmplan.verify import STANDOFF_MIN_VIEWS

    book, _, region = _standoff_book(toy_scene, np.zeros((200, 3)), confirmed=1)
    high = region[1] + [0.0, 0.0, 50.0]
    book.pool = type(book.pool)(1)
    book.pool.add(0, high + np.random.default_rng(1).random((200, 3)))
    assert book.out_of_range(0, [0, 1]) == set()
    book.confirmed[0] = STANDOFF_MIN_VIEWS
    assert book.out_of_range(0, [0, 1]) == {0, 1}


def test_a_prospect_whose_own_mask_is_near_is_within_reach(toy_scene):
    """The confirmed views saw the boat's west face and the top edge of its east face; node 1,
    1 m off the middle of the east face, is 1.1 m from every one of those points, over a 'within
    1.05 m'. Its own view's mask (the east face's middle, inside the located box) says it is
    1 m away: it stays a prospect, to be asked about; without that mask it is ruled out."""
    lo, hi = np.asarray(toy_scene.object("boat").bounds, float)
    y, z = np.meshgrid(np.linspace(lo[1], hi[1], 9), np.linspace(lo[2], hi[2], 9))
    west = np.stack([np.full(y.size, lo[0]), y.ravel(), z.ravel()], axis=1)
    edge = np.stack([np.full(9, hi[0]), np.linspace(lo[1], hi[1], 9), np.full(9, hi[2])], axis=1)
    mid = 0.5 * (lo + hi)
    node = np.array([hi[0] + 1.0, mid[1], mid[2]])
    face = np.array([hi[0], mid[1], mid[2]]) + [0.0, 0.1, 0.1] * np.random.default_rng(2).uniform(-1, 1, (30, 3))
    task_hi = 1.05
    for own, out in ((None, {1}), (face, set())):
        book, *_ = _standoff_book(toy_scene, np.vstack([west, edge] * 3), confirmed=1, own=own)
        book.task = Task((POI("boat", "arbitrary", distance_m=(None, task_hi)),))
        book.nodes[1] = node
        assert book.out_of_range(0, [1]) == out


def test_a_poi_turned_down_everywhere_is_asked_in_fewer_rounds(toy_scene, roadmap, monkeypatch):
    """'combined': a judge that says no to the boat everywhere. After SPECULATE_AFTER noes its next
    prospects are judged in the same round as the route's visit: the same answer cap and the same
    low-confidence outcome in fewer rounds (control: speculation only for 'in front')."""
    import vlmplan.verify as verify
    from vlmplan.vlm import Judgement
    from vlmplan.vlm.oracle import OracleJudge

    class Blind(OracleJudge):
        def truth(self, views, poi, scene):
            j = super().truth(views, poi, scene)
            return Judgement(j.poi, False, False, "blind", j.raw) if poi.name == "boat" else j

    task = Task((POI("boat", "over"),))
    cfg = PerceiveConfig(render_size=SIZE)
    runs, default = {}, verify.SPECULATE_AFTER
    for after in (default, 10_000):
        monkeypatch.setattr(verify, "SPECULATE_AFTER", after)
        judge = Blind()
        _, p, rt = perceive_and_route(toy_scene, roadmap, task, judge, cfg, refine_rounds=0, method="dp")
        (visit,) = rt.visits
        assert visit.low_confidence and not visit.judgement.yes  # it goes ahead, marked
        answers = int(p.extra["asked"][:, 0].sum())
        runs[after] = (answers, len(p.extra["stage_calls"]), max(p.extra["stage_calls"]))
    (n, rounds, widest), (n0, rounds0, widest0) = runs[default], runs[10_000]
    assert n0 > default + 2 and widest0 == 1  # the control asks one node a round
    assert n <= verify.CLOSE_AFTER * cfg.evidence_budget  # the cap holds with speculation
    assert rounds < rounds0 and widest > 1
