"""The check from the camera that will fly (vlmplan.flown_check): the judge is asked about each
POI's flown keyframe, a 'no' is evidence and the plan is verified, routed and flown again."""

from __future__ import annotations

import numpy as np
import pytest

import vlmplan as vp
from vlmplan.flown_check import check_flown, flown_views
from vlmplan.metrics import ground_truth_visits
from vlmplan.task import POI, Task
from vlmplan.vlm.oracle import OracleJudge
from vlmplan.vlm.prompts import JUDGE_SYSTEM, PHOTO_SYSTEM, judge_calls, views_image
from vlmplan.vlm.types import Judgement, JudgeQuery

TASK = Task((POI("boat", "over"), POI("sign", "in_front")))


def _config(**kw):
    return vp.PlanConfig.from_dict({"roadmap": {"n_samples": 200}, "perceive": {"render_size": 48}, **kw})


class PhotoSkeptic(OracleJudge):
    """The oracle on the six views; about a photo of the flown camera it says no for ``poi`` the
    first ``times`` times it is asked (a judge that disbelieves the first flown picture)."""

    def __init__(self, poi: str, times: int = 1):
        super().__init__()
        self.poi, self.times, self.photos = poi, times, []

    def truth(self, views, poi, scene):
        jd = super().truth(views, poi, scene)
        if len(views) != 1:
            return jd
        self.photos.append((poi.name, np.asarray(views[0].camera.position, float)))
        if poi.name == self.poi and sum(n == poi.name for n, _ in self.photos) <= self.times:
            return Judgement(poi.name, True, False, "not from this camera", "(skeptic)", 0)
        return jd


@pytest.fixture(scope="module")
def plain(toy_scene):
    return vp.plan(toy_scene, task=TASK, vlm="oracle", config=_config(), progress=False)


def test_the_flown_keyframes_are_the_graded_camera(toy_scene, plain):
    views = flown_views(toy_scene, plain.visit_positions, plain.visit_directions, (64, 48), 50.0)
    assert [v.rgb.shape for v in views] == [(48, 64, 3)] * len(TASK.pois)
    for v, pos in zip(views, plain.visit_positions):
        assert np.allclose(v.camera.position, pos) and v.camera.fov_y_deg == 50.0
    judge = OracleJudge()
    answers = check_flown(toy_scene, TASK.pois, judge, plain.visit_positions, plain.visit_directions)
    assert judge.usage.calls == len(TASK.pois)  # one photo, one call per POI (no segmenter: all asked)
    truth = ground_truth_visits(toy_scene, TASK, plain.visit_positions, plain.visit_directions)
    assert [a.relation_ok for _, a in answers] == [g["relation_ok"] for g in truth]
    assert all(a.visible for _, a in answers) and all(g["seen"] for g in truth)


def test_a_keyframe_the_segmenter_does_not_find_the_poi_in_fails_without_a_call(toy_scene, plain):
    from vlmplan.segment import make_segmenter

    away = -np.asarray(plain.visit_directions)  # the camera turned around: the POIs are behind it
    judge = OracleJudge()
    answers = check_flown(toy_scene, TASK.pois, judge, plain.visit_positions, away,
                          segmenter=make_segmenter("ground-truth"))
    assert judge.usage.calls == 0 and all(s <= 0.5 and a is None for s, a in answers)
    ok = check_flown(toy_scene, TASK.pois, judge, plain.visit_positions, plain.visit_directions,
                     segmenter=make_segmenter("ground-truth"))
    assert judge.usage.calls == len(TASK.pois) and all(s > 0.5 and a.yes for s, a in ok)


def test_an_oracle_plan_passes_its_check_at_one_call_per_poi(plain):
    rounds = {a["round"] for a in plain.flown_check}
    assert rounds == {0} and all(a["yes"] for a in plain.flown_check)
    assert plain.metrics["vlm"]["calls_flown_check"] == len(TASK.pois)
    assert [v["flown_check"] for v in plain.to_dict()["visits"]] == [True, True]


def test_a_flown_no_moves_the_visit_and_the_new_one_is_checked(toy_scene, plain):
    judge = PhotoSkeptic("boat")
    p = vp.plan(toy_scene, task=TASK, vlm=judge, config=_config(), progress=False)
    first = [a for a in p.flown_check if a["round"] == 0]
    again = [a for a in p.flown_check if a["round"] == 1]
    boat0 = next(a for a in first if a["poi"] == "boat")
    assert not boat0["yes"] and all(a["yes"] for a in again)
    boat1 = next(a for a in again if a["poi"] == "boat")
    assert boat1["node"] != boat0["node"]  # the turned-down viewpoint is not taken again
    visit = next(c for c in p.route.visits if c.poi == "boat")
    assert visit.node == boat1["node"]
    sign = [a for a in p.flown_check if a["poi"] == "sign"]  # asked again only if its visit moved
    moved = np.linalg.norm(np.subtract(sign[0]["position"], p.visit_positions[1]))
    same = next(c for c in p.route.visits if c.poi == "sign").node == sign[0]["node"]
    from vlmplan.pipeline import SAME_VISIT_FRAC

    assert len(sign) == (1 if same and moved <= SAME_VISIT_FRAC * p.roadmap.spacing else 2)
    assert p.metrics["vlm"]["calls_flown_check"] == len(p.flown_check) == len(first) + len(again)
    assert not any("flown check" in w for w in p.warnings)
    for g in p.ground_truth:
        assert g["seen"] and g["relation_ok"], g


def test_replans_are_bounded_and_a_last_no_is_reported(toy_scene):
    judge = PhotoSkeptic("boat", times=100)
    p = vp.plan(toy_scene, task=TASK, vlm=judge, config=_config(flown_replans=1), progress=False)
    assert max(a["round"] for a in p.flown_check) == 1  # one replan, then the plan is flown as checked
    boat = [a for a in p.flown_check if a["poi"] == "boat"]
    assert len(boat) == 2 and not any(a["yes"] for a in boat)
    assert sum("flown check" in w and "'boat'" in w for w in p.warnings) == 1
    assert next(v for v in p.to_dict()["visits"] if v["poi"] == "boat")["flown_check"] is False
    from vlmplan.cli import flown_summary

    line = flown_summary(p.flown_check)
    assert "1/2" in line and "'boat'" in line and "1 replan" in line


@pytest.mark.parametrize("kw", [{"flown_check": False}, {"perceive": {"render_size": 48, "evidence": "single"}},
                                {"perceive": {"render_size": 48, "lazy": False}}])
def test_the_check_runs_only_with_the_evidence_model(toy_scene, kw):
    judge = PhotoSkeptic("boat")
    p = vp.plan(toy_scene, task=TASK, vlm=judge, config=_config(**kw), progress=False)
    assert p.flown_check == [] and judge.photos == [] and p.metrics["vlm"]["calls_flown_check"] == 0


def test_a_photo_gets_its_own_prompt_and_keeps_its_aspect(toy_scene, plain):
    (view,) = flown_views(toy_scene, plain.visit_positions[:1], plain.visit_directions[:1], (128, 96))
    image = views_image([view], 64)
    assert image.shape == (48, 64, 3)
    (prompt, _), = judge_calls(JudgeQuery((view,), TASK.pois[:1]), "per_poi", 64)
    assert prompt.system == PHOTO_SYSTEM and "six" not in PHOTO_SYSTEM and "-Z" not in PHOTO_SYSTEM
    six = vp.render.six_views(toy_scene, plain.visit_positions[0], 32)
    (prompt6, _), = judge_calls(JudgeQuery(tuple(six), TASK.pois[:1]), "per_poi", 32)
    assert prompt6.system == JUDGE_SYSTEM and prompt6.key("b") != prompt.key("b")


def test_a_sim_judge_errs_about_a_photo_independently(toy_scene):
    """Another picture, another question: the sim judge's photo errors come from fields of their own."""
    from vlmplan.vlm.simulated import SimulatedJudge

    judge = SimulatedJudge("p=0.5", seed=3)
    obj = toy_scene.object("boat")
    rng = np.random.default_rng(0)
    pts = obj.bounds.mean(axis=0) + rng.normal(0, 3, (200, 3))
    six = np.array([judge.field(obj, "over")(x[None])[0] for x in pts])
    photo = np.array([judge.field(obj, "over|photo")(x[None])[0] for x in pts])
    assert abs(np.corrcoef(six, photo)[0, 1]) < 0.3  # not the same field
    truth = Judgement("boat", True, True, "", "", 0)
    wrong6 = [not judge.answer(obj, "over", x, [500] * 6, (48, 48), truth).relation_ok for x in pts]
    wrongp = [not judge.answer(obj, "over", x, [500], (48, 48), truth, photo=True).relation_ok for x in pts]
    assert wrong6 != wrongp and 0.3 < np.mean(wrongp) < 0.7


def test_the_camera_aims_where_the_segmenter_finds_the_poi_in_the_flown_picture(toy_scene):
    """A located box off the POI (a mask that bled onto the sky) against the judged view's mask:
    the keyframe the segmenter finds the POI in wins; agreeing aims render nothing."""
    from vlmplan.flown_check import AIM_SPREAD_DEG, choose_aims
    from vlmplan.segment import make_segmenter

    seg = make_segmenter("ground-truth")
    boat = toy_scene.object("boat")
    c = np.asarray(boat.bounds, float).mean(axis=0)
    x = c + np.array([0.0, -12.0, 6.0])
    away = x + np.array([0.0, 0.0, 30.0])  # straight up: the boat is out of frame
    poi = POI("boat", "arbitrary")
    assert choose_aims(toy_scene, seg, [poi], x[None], [[away, c]]) == [1]
    assert choose_aims(toy_scene, seg, [poi], x[None], [[c, away]]) == [0]
    assert choose_aims(toy_scene, None, [poi], x[None], [[away, c]]) == [0], "no segmenter, no choice"
    tilt = c + np.array([0.0, 0.0, 0.9 * np.tan(np.radians(AIM_SPREAD_DEG)) * np.linalg.norm(c - x)])
    calls = []

    class Counting:
        def segment(self, *a, **k):
            calls.append(1)
            return seg.segment(*a, **k)

    assert choose_aims(toy_scene, Counting(), [poi], x[None], [[c, tilt]]) == [0] and not calls


def test_the_flight_flown_is_the_checked_one_with_most_passes_the_latest_on_a_tie():
    from vlmplan.pipeline import flight_to_fly

    assert flight_to_fly([]) is None
    assert flight_to_fly([1]) == 0
    assert flight_to_fly([2, 1]) == 0, "a replan that passes fewer pictures is not flown"
    assert flight_to_fly([1, 2, 2]) == 2 and flight_to_fly([0, 0, 0]) == 2
    assert flight_to_fly([1, 3, 2]) == 1


def test_a_replan_is_flown_only_where_it_moves_a_failed_poi_to_a_yes():
    """pipeline._worth_flying: a replan that moves the POI whose flown picture failed to a viewpoint
    the judge said yes to is flown; one that moves it only to noes, or moves only POIs that passed,
    is not (the flight checked stands)."""
    from types import SimpleNamespace as NS

    from vlmplan.pipeline import _worth_flying

    yes = {(0, 5), (1, 7)}  # (POI, node) pairs the judge said yes to
    verifier = NS(said_yes=lambda j, node: (j, node) in yes)
    route = lambda *pairs: NS(visits=[NS(poi_index=j, node=n) for j, n in pairs])  # noqa: E731
    old = route((0, 1), (1, 2))
    assert _worth_flying(verifier, old, route((0, 5), (1, 2)), failed=[0])
    assert not _worth_flying(verifier, old, route((0, 3), (1, 2)), failed=[0]), "only to a 'no'"
    assert not _worth_flying(verifier, old, route((0, 1), (1, 7)), failed=[0]), "only a POI that passed moves"
    assert _worth_flying(verifier, old, route((0, 3), (1, 7)), failed=[0, 1])
    assert not _worth_flying(verifier, old, old, failed=[0, 1])
