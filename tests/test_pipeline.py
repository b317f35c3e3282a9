"""End to end on a user's own map (GLB + sidecar + task file): ordered POIs are visited in order,
every POI is seen in its relation from its visit, and the curve is certified collision-free;
plan.json follows the version-1 contract; the outputs exist; config and ablations."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import SMALL, write_yard  # noqa: E402

import vlmplan as vp
from vlmplan.errors import ConfigError, TaskError, UnknownObject
from vlmplan.geometry import collider


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return write_yard(tmp_path_factory.mktemp("yard"))


@pytest.fixture(scope="module")
def result(files, tmp_path_factory):
    glb, task, cfg = files
    scene = vp.load_scene(glb)
    plan = vp.plan(scene, task=vp.load_task(task), vlm="oracle", config=vp.load_config(cfg), progress=False)
    out = tmp_path_factory.mktemp("out")
    plan.save(out)
    return plan, out


def test_plan_meets_the_task(result):
    """Graded by hand-written geometry for this yard (not by vlmplan.relations, which the oracle
    plans with): over the crate = above its 3 m top within its 4 x 4 m footprint grown 5% a side;
    around the tower = outside its cylinder, close enough that it spans 15 degrees; in front of
    the van = beyond its +y face within 45 degrees of +y."""
    plan, _ = result
    task = plan.task
    t = [plan.visit_times[p.name] for p in task.ordered]
    assert t == sorted(t), "ordered POIs must be visited in order"
    assert plan.metrics["order_satisfied"]
    at = {p.name: plan.visit_positions[i] for i, p in enumerate(task.pois)}
    x, y, z = at["crate"]
    assert z > 3.0 and abs(x + 8) <= 2.2 and abs(y + 6) <= 2.2, at["crate"]
    tower_c, tower_r = np.array([8.0, 6.0, 6.0]), 0.5 * np.linalg.norm([3.0, 3.0, 12.0])
    d = np.linalg.norm(at["tower"] - tower_c)
    assert np.hypot(*(at["tower"][:2] - tower_c[:2])) > 1.5 or at["tower"][2] > 12.0
    assert d <= tower_r / np.sin(np.radians(7.5)), d
    v = at["van"] - np.array([6.0, -9.0, 1.1])
    assert v[1] > 1.1 and np.degrees(np.arccos(v[1] / np.linalg.norm(v))) <= 45.0, at["van"]
    for i, p in enumerate(task.pois):  # the flown camera points at each POI's box centre at its visit
        obj = plan.scene.object(p.name)
        c = obj.center - plan.visit_positions[i]
        d = plan.visit_directions[i]
        radius = 0.5 * np.linalg.norm(obj.bounds[1] - obj.bounds[0])
        if radius >= np.linalg.norm(c) * np.sin(np.radians(plan.config.keyframe_fov_deg) / 2):
            # closer than the whole object fits in the keyframe: the camera ray must meet its box
            t = [(obj.bounds[k] - plan.visit_positions[i]) / np.where(np.abs(d) < 1e-12, 1e-12, d) for k in (0, 1)]
            assert np.maximum(*t).min() >= max(np.minimum(*t).max(), 0.0), p
            continue
        assert np.degrees(np.arccos(c @ d / np.linalg.norm(c))) <= 25.0, p
        g = plan.ground_truth[i]
        assert g["poi"] == p.name and g["seen"], g


def test_trajectory_is_certified_collision_free(result):
    plan, _ = result
    assert plan.trajopt.certified
    traj = plan.trajectory
    t = np.linspace(0, traj.duration, 600)
    clearance = collider(plan.scene).clearance(traj.position(t))
    assert clearance.min() >= plan.roadmap.margin - 1e-6
    assert plan.metrics["min_clearance_m"] >= plan.roadmap.margin - 1e-6


def test_plan_json_contract(result):
    plan, out = result
    data = vp.load_plan(out)
    assert data["version"] == 1
    for key in ("scene", "request", "task", "config", "waypoints", "visits", "trajectory", "metrics", "vlm"):
        assert key in data
    assert data["task"] == plan.task.to_dict()
    traj = data["trajectory"]
    assert len(traj["t"]) >= 100 and len(traj["t"]) == len(traj["position"]) == len(traj["direction"])
    d = np.asarray(traj["direction"])
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)
    ts = [v["t"] for v in data["visits"]]
    assert ts == sorted(ts) and {v["poi"] for v in data["visits"]} == {p.name for p in plan.task.pois}
    assert all(len(w["position"]) == 3 and (w["poi"] is None or w["look_at"] is not None) for w in data["waypoints"])
    assert data["vlm"]["backend"] == "oracle"
    iou = data["metrics"]["iou"]  # the ground-truth segmenter's masks are the id buffer: 1.0 where the POI shows
    assert set(iou["per_poi"]) == {p.name for p in plan.task.pois} and iou["segmenter"] == "ground-truth"
    assert all(v == 1.0 for v in iou["per_poi"].values() if v is not None) and iou["mean"] == 1.0
    # the Bezier in the file reproduces the dense samples
    from vlmplan.trajectory import Trajectory

    tr = Trajectory.from_dict(traj["bezier"])
    np.testing.assert_allclose(tr.position(np.asarray(traj["t"])), traj["position"], atol=1e-9)


def test_outputs_written(result):
    _, out = result
    for name in ("plan.json", "scene.html", "plan.png", "profiles.png", "judge_heatmap.png"):
        assert (out / name).stat().st_size > 1000, name
    assert len(list((out / "keyframes").glob("*.png"))) >= 3


def _ray_hits_box(origin, direction, bounds) -> bool:
    """Does the ray origin + t direction (t >= 0) meet the axis-aligned box (slab test)?"""
    lo, hi = np.asarray(bounds, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - origin) / direction, (hi - origin) / direction
    t_near = np.nanmax(np.minimum(t1, t2))
    t_far = np.nanmin(np.maximum(t1, t2))
    return bool(t_far >= max(t_near, 0.0))


def test_camera_points_at_each_poi(result):
    """The camera's axis at each visit meets the POI's box, or points within 40 degrees of its
    centre (a close viewpoint above a crate's edge aims at its top, 43 degrees off the centre)."""
    plan, _ = result
    for i, p in enumerate(plan.task.pois):
        obj = plan.scene.object(p.name)
        to_obj = obj.center - plan.visit_positions[i]
        cos = to_obj @ plan.visit_directions[i] / np.linalg.norm(to_obj)
        hits = _ray_hits_box(plan.visit_positions[i], plan.visit_directions[i], obj.bounds)
        assert hits or cos > np.cos(np.radians(40)), \
            f"camera at {p.name} looks {np.degrees(np.arccos(cos)):.0f} deg away and misses its box"


def test_config_errors_and_ablations(tmp_path):
    bad = tmp_path / "c.json"
    bad.write_text(json.dumps({"roadmap": {"n_sample": 5}}))
    with pytest.raises(ConfigError, match="n_samples"):
        vp.load_config(bad)
    assert vp.load_config({"roadmap": {"n_samples": 123}}).roadmap.n_samples == 123  # the mapping itself
    with pytest.raises(ConfigError, match="n_samples"):
        vp.load_config({"roadmap": {"n_sample": 5}})
    with pytest.raises(ConfigError, match="a JSON/YAML file path or a mapping, not int"):
        vp.load_config(5)
    cfg = vp.PlanConfig()
    assert cfg.ablation("no_smoothing").smooth.smooth is False
    assert cfg.ablation("no_simplify_no_smoothing").smooth.simplify is False
    assert cfg.ablation("low_resolution").perceive.render_size == cfg.perceive.render_size // 2
    assert cfg.ablation("paper_mode").perceive.mode == "per_poi"
    with pytest.raises(ConfigError, match="valid"):
        cfg.ablation("nope")
    assert vp.PlanConfig.from_dict(cfg.to_dict()) == cfg


def test_user_mistakes_are_clear(files):
    glb, _, _ = files
    scene = vp.load_scene(glb)
    with pytest.raises(UnknownObject, match="crate"):
        vp.plan(scene, task=vp.Task((vp.POI("submarine", "over"),)), progress=False)
    with pytest.raises(TaskError):
        vp.plan(scene, progress=False)


def test_home_start_and_end(files):
    from vlmplan.plan_config import resolve_position as _position

    glb, _, _ = files
    scene = vp.load_scene(glb)  # the yard has no home
    with pytest.raises(ConfigError, match="no home"):
        _position(scene, "home", "start")
    with pytest.raises(ConfigError, match="'home'"):
        _position(scene, "garage", "end")
    lab = vp.load_scene("lab")
    np.testing.assert_allclose(_position(lab, "home", "start"), lab.home)
    np.testing.assert_allclose(_position(lab, (1.0, 2.0, 3.0), "start"), (1.0, 2.0, 3.0))
    assert vp.PlanConfig.from_dict({"start": "home", "end": [1, 2, 3]}).end == (1, 2, 3)
    # the default, "auto": home when the scene has one, else a free start / end
    assert vp.PlanConfig().start == vp.PlanConfig().end == "auto"
    np.testing.assert_allclose(_position(lab, "auto", "start"), lab.home)
    assert _position(scene, "auto", "end") is None and _position(lab, None, "end") is None
    with pytest.raises(ConfigError, match="x, y, z"):
        _position(lab, (1.0, np.nan, 3.0), "start")


def test_camera_yaw_rate_within_vehicle_limit(result):
    plan, _ = result
    assert plan.metrics["max_yaw_rate_deg_s"] <= plan.trajopt.vehicle.yaw_rate_max * 1.05


def test_yaw_rate_scale_slows_the_flight_enough(result):
    from vlmplan.orient import CameraSchedule, max_yaw_rate, yaw_rate_scale

    plan, _ = result
    traj, sched = plan.trajectory, plan.camera
    t = np.linspace(0, traj.duration, 1500)
    peak = max_yaw_rate(sched.directions(traj, t), t)
    if peak < 1.0:
        pytest.skip("the camera barely turns on this plan")
    limit = peak / 3.0
    s = yaw_rate_scale(traj, sched, limit)
    assert s > 2.9
    slow, slow_sched = traj.time_scaled(s), sched.scaled(s)
    ts = np.linspace(0, slow.duration, 1500)
    assert max_yaw_rate(slow_sched.directions(slow, ts), ts) <= limit * 1.01
    assert yaw_rate_scale(traj, sched, 10 * peak) == 1.0
    assert isinstance(sched, CameraSchedule)


def test_one_viewpoint_plan_is_a_hover(files, tmp_path):
    """Free start and end and one node serving every POI: the route is one waypoint and the flight a
    certified hover there (distance 0, a finite duration), written and read back like any plan."""
    glb, _, cfg = files
    scene = vp.load_scene(glb)
    plan = vp.plan(scene, task=vp.Task((), (vp.POI("tower", "around"),)), vlm="oracle", config=vp.load_config(cfg),
                   progress=False)
    assert len(plan.route.positions) == 1 and len(plan.smoothed.positions) == 1
    m = plan.metrics
    assert m["distance_m"] == 0.0 and m["steps"] == 0 and m["steps_roadmap"] == 0
    assert m["kappa"] == 0.0 and m["jerk"] == 0.0 and 0.0 < m["duration_s"] < np.inf
    assert m["certified"] and m["min_clearance_m"] >= plan.roadmap.margin - 1e-6
    assert m["poi_coverage"] == 1.0 and m["max_yaw_rate_deg_s"] < 1e-6
    n = len(plan.sample_t)
    np.testing.assert_allclose(plan.trajectory.position(plan.sample_t), np.repeat(plan.route.positions, n, axis=0),
                               rtol=0, atol=1e-9)
    data = vp.load_plan(plan.save(tmp_path / "hover", html=False))
    visit = data["visits"][0]
    assert [v["poi"] for v in data["visits"]] == ["tower"] and 0.0 <= visit["t"] <= m["duration_s"]
    np.testing.assert_allclose(data["trajectory"]["direction"], np.repeat([visit["direction"]], n, axis=0),
                               atol=1e-9)  # the camera holds the POI for the whole hover


def test_limits_reach_plan_json_graded(files, tmp_path):
    """A task's limits (issue 23) reach plan.json's task and its graded metrics["limits"], one row
    per limit; a task without limits has none."""
    glb, _, cfg = files
    task = vp.Task((), (vp.POI("tower", "around", distance_m=(None, 8.0)),), keep_out=(vp.KeepOut("van", 2.0),),
                   altitude_m=(None, 20.0))
    plan = vp.plan(vp.load_scene(glb), task=task, vlm="oracle", config=vp.load_config(cfg), progress=False)
    data = json.loads((plan.save(tmp_path / "limits", html=False) / "plan.json").read_text())
    assert data["task"]["unordered"][0]["distance_m"] == [None, 8.0] and data["task"]["altitude_m"] == [None, 20.0]
    assert data["task"]["keep_out"] == [{"name": "van", "margin_m": 2.0}]
    assert {r["limit"] for r in data["metrics"]["limits"]} == {"distance_m", "altitude_m", "keep_out"}
    plain = vp.plan(vp.load_scene(glb), task=vp.Task((), (vp.POI("tower", "around"),)), vlm="oracle",
                    config=vp.load_config(cfg), progress=False)
    assert plain.metrics["limits"] == []


def test_a_route_not_proven_optimal_says_so_in_plan_json(files, tmp_path, monkeypatch):
    """auto beyond the dp (here forced: DP_MAX_CLUSTERS = 0) runs lns; with its bound switched off
    nothing is proven, and plan.json's warnings say so in one line."""
    from vlmplan.route import bound, solve

    monkeypatch.setattr(solve, "DP_MAX_CLUSTERS", 0)
    monkeypatch.setattr(bound, "BOUND_ITERATIONS", 0)
    glb, _, cfg = files
    plan = vp.plan(vp.load_scene(glb), task=vp.Task((), (vp.POI("tower", "around"),)), vlm="oracle",
                   config=vp.load_config(cfg), progress=False)
    assert plan.route.solution.method == "lns" and not plan.route.solution.optimal
    data = json.loads((plan.save(tmp_path / "lns", html=False) / "plan.json").read_text())
    assert [w for w in data["warnings"] if w.startswith("route")] == ["route not proven optimal (lns, no lower bound)"]


def test_a_real_judge_gets_the_scene_s_names_only_when_asked(files):
    """pipeline.extract_task: the scene's annotated names reach a real judge's extraction prompt only
    with scene_hint=True (vlmplan plan --scene-hint); ground-truth judges read them by design."""
    from vlmplan.pipeline import extract_task
    from vlmplan.vlm import PromptedVLM

    class Recording(PromptedVLM):
        spec = "fake:recording"

        def __init__(self):
            super().__init__()
            self.texts = []

        def complete(self, prompt):
            self.texts.append(prompt.text)
            return '```json\n{"ordered": [{"name": "crate", "relation": "over"}], "unordered": []}\n```', {}

    scene = vp.load_scene(files[0])
    for hint in (False, True):
        judge = Recording()
        task = extract_task(judge, "fly over the crate", None, scene, scene_hint=hint)
        assert task.pois[0].name == "crate"
        assert ("Known objects in this scene" in judge.texts[0]) is hint


def test_a_low_confidence_warning_says_how_many_answers_it_had():
    """Settled after the budget: the budget is named; settled because refinement found nothing
    more to ask about after one answer: that one answer is, not a budget that never ran out."""
    from types import SimpleNamespace

    from vlmplan.perceive import PerceiveConfig
    from vlmplan.pipeline import confidence_warnings
    from vlmplan.vlm import Judgement

    cfg = PerceiveConfig()
    visit = SimpleNamespace(poi="logo", poi_index=0, low_confidence=True, confidence=0.01,
                            judgement=Judgement("logo", True, False, "", "", 0))
    route = SimpleNamespace(visits=[visit])
    spent, early = (confidence_warnings(route, cfg, answers=[n])[0] for n in (cfg.evidence_budget, 1))
    assert f"evidence budget of {cfg.evidence_budget} calls ran out" in spent
    assert "after 1 judge answer(s)" in early and "ran out" not in early
    assert "perhaps the POI is not in this scene" in early, "the judge said no there"
