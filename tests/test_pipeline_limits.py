"""plan() within a task's limits (issue 23), on the yard of tests/plan_scene.py, graded by
hand-written geometry (the tower is a cylinder of radius 1.5 m about (8, 6), 12 m tall) and by
dense samples of the flown trajectory, not by the planner's own tests (vlmplan.constraints) or
its grader (vlmplan.limit_grades), which the last test compares with these."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import SMALL, build_posts, build_yard  # noqa: E402

import vlmplan as vp
from vlmplan.errors import TaskError
from vlmplan.pipeline import PlanConfig
from vlmplan.truth import min_surface_distance_m

TOWER_AXIS, TOWER_R, TOWER_TOP = np.array([8.0, 6.0]), 1.5, 12.0


def tower_distance(p: np.ndarray) -> float:
    """Metres from p (3,) to the tower's surface (a closed cylinder)."""
    radial = max(np.linalg.norm(p[:2] - TOWER_AXIS) - TOWER_R, 0.0)
    above = max(p[2] - TOWER_TOP, 0.0, -p[2])
    return float(np.hypot(radial, above))


def dense(plan, n: int = 6000):
    tr = plan.trajopt.trajectory
    t = np.linspace(0.0, tr.duration, n)
    return t, tr.position(t), tr.velocity(t)


@pytest.fixture(scope="module")
def yard():
    return build_yard()


@pytest.fixture(scope="module")
def plain(yard):
    task = vp.Task((vp.POI("crate", "over"), vp.POI("tower", "around")), (vp.POI("van", "in_front"),))
    return vp.plan(yard, task=task, vlm="oracle", config=PlanConfig.from_dict(SMALL), progress=False)


@pytest.fixture(scope="module")
def limited(yard):
    task = vp.Task((vp.POI("crate", "over"), vp.POI("tower", "around", distance_m=(None, 4.0))),
                   (vp.POI("van", "in_front", dwell_s=6.0),), altitude_m=(None, 6.0), max_speed_m_s=1.0)
    return vp.plan(yard, task=task, vlm="oracle", config=PlanConfig.from_dict(SMALL), progress=False)


def test_without_limits_the_flight_breaks_every_one_of_them(plain):
    """So that the next test can fail: the plain plan sees the tower from farther than 4 m, plans
    through viewpoints above 6 m (its route need not fly there: which one it takes depends on the
    search), flies faster than 1 m/s, and passes the van without stopping."""
    j = [p.name for p in plain.task.pois].index("tower")
    _, pos, vel = dense(plain)
    assert tower_distance(plain.visit_positions[j]) > 4.0
    assert (plain.roadmap.nodes[:, 2] > 6.0).mean() > 0.3 and np.linalg.norm(vel, axis=1).max() > 1.0
    assert plain.metrics["limits"] == []


def test_the_limited_plan_keeps_every_limit(limited):
    names = [p.name for p in limited.task.pois]
    assert tower_distance(limited.visit_positions[names.index("tower")]) <= 4.0
    t, pos, vel = dense(limited)
    assert pos[:, 2].max() <= 6.0 and limited.trajopt.certified
    assert limited.roadmap.nodes[:, 2].max() <= 6.0  # the band bounds the viewpoints, not only the curve
    assert np.linalg.norm(vel, axis=1).max() <= 1.0
    j = names.index("van")  # a hover of at least 6 s, the camera on the van throughout
    tv = limited.visit_times["van"]
    hold = limited.camera.visit_hold_s[j]
    assert hold >= 6.0
    ts = np.linspace(tv - 0.49 * hold, tv + 0.49 * hold, 50)
    here = limited.trajopt.trajectory.position(ts)
    assert np.ptp(here, axis=0).max() < 1e-6
    d = limited.camera.directions(limited.trajopt.trajectory, ts)
    np.testing.assert_allclose(d, np.repeat(d[:1], len(ts), 0), atol=1e-6)


def test_the_graded_limits_agree_with_the_hand_geometry(limited):
    rows = {(r["limit"], r.get("poi")): r for r in limited.metrics["limits"]}
    assert set(rows) == {("distance_m", "tower"), ("dwell_s", "van"), ("max_speed_m_s", None), ("altitude_m", None)}
    assert all(r["ok"] for r in rows.values())
    j = [p.name for p in limited.task.pois].index("tower")
    assert rows["distance_m", "tower"]["measured"] == pytest.approx(tower_distance(limited.visit_positions[j]), abs=0.05)
    assert rows["distance_m", "tower"]["by"] == "ground truth"
    _, pos, vel = dense(limited)
    assert rows["max_speed_m_s", None]["measured"] == pytest.approx(np.linalg.norm(vel, axis=1).max(), rel=0.01)
    assert rows["altitude_m", None]["measured"][1] == pytest.approx(pos[:, 2].max(), abs=0.01)
    assert rows["altitude_m", None]["certified"] is True


def test_holds_longer_than_the_flight_time_stop_before_any_judge_call(yard):
    judge = vp.make_vlm("oracle")
    task = vp.Task((vp.POI("crate", "over", dwell_s=40.0), vp.POI("tower", "around", dwell_s=30.0)), max_duration_s=60)
    with pytest.raises(TaskError, match="70 s in all, longer than its flight time of 60 s"):
        vp.plan(yard, task=task, vlm=judge, config=PlanConfig.from_dict(SMALL), progress=False)
    assert judge.usage.calls == 0


def test_a_flight_time_too_short_is_refused_naming_the_shortest(yard, plain):
    """The plain flight takes d seconds at the vehicle's limits (or slower, for the camera's yaw
    rate): a budget of a tenth of d is one line naming the shortest duration (about d), one of
    1.1 d plans unchanged. (Flying a slower-than-necessary flight faster: test_constraints.)"""
    d = plain.trajopt.trajectory.duration
    task = vp.Task(plain.task.ordered, plain.task.unordered, max_duration_s=0.1 * d)
    with pytest.raises(TaskError, match=r"the shortest this route can fly .* is \d+\.\d s") as err:
        vp.plan(yard, task=task, vlm="oracle", config=PlanConfig.from_dict(SMALL), progress=False)
    shortest = float(str(err.value).split(" is ")[-1].split(" s")[0])
    assert 0.5 * d <= shortest <= d + 0.1
    ok = vp.Task(plain.task.ordered, plain.task.unordered, max_duration_s=1.1 * d)
    p = vp.plan(yard, task=ok, vlm="oracle", config=PlanConfig.from_dict(SMALL), progress=False)
    assert p.trajopt.trajectory.duration <= 1.1 * d
    assert [r["ok"] for r in p.metrics["limits"]] == [True]


def test_a_keep_out_between_two_pois_is_flown_around_with_its_margin():
    """The shed stands on the straight line from the red post to the blue one: the plain flight
    passes within 6 m of it; with the shed kept out by 6 m, the whole certified flight keeps
    6 m from the shed's mesh (exact distance over dense samples), and the grade says the same."""
    posts = build_posts()
    cfg = PlanConfig.from_dict(SMALL)
    pois = (vp.POI("red post"), vp.POI("blue post"))
    plain = vp.plan(posts, task=vp.Task(pois), vlm="oracle", config=cfg, progress=False)
    kept = vp.plan(posts, task=vp.Task(pois, keep_out=(vp.KeepOut("shed", 6.0),)), vlm="oracle", config=cfg,
                   progress=False)
    assert min_surface_distance_m(posts, "shed", dense(plain)[1])[0] < 6.0
    clearance, _ = min_surface_distance_m(posts, "shed", dense(kept)[1])
    assert clearance >= 6.0 and kept.trajopt.certified
    assert all(g["seen"] for g in kept.ground_truth)
    (row,) = kept.metrics["limits"]
    assert row["limit"] == "keep_out" and row["ok"] and row["measured"] == pytest.approx(clearance, abs=0.01)
    assert 1 <= kept.metrics["vlm"]["calls_keep_out"] <= 3
