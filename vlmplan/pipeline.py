"""plan(): the stages of paper section III composed, keeping every intermediate.

    scene + request --extract--> Task --build_roadmap--> Roadmap --perceive (+ refine)--> Perception
      --build_route--> Route --smooth_route--> Smoothed --camera_targets, dwell_times-->
      --optimize_with_dwells--> trajectory --camera_schedule--> flown camera directions
      --check_flown (a 'no' is evidence: verify, route and fly again, at most flown_replans times)--> --metrics--> Plan

A notebook can call any stage itself and continue from its output; ``plan`` only composes them.
Ground truth enters only through the judge and segmenter the user chose by name (``oracle`` /
``sim:`` and ``ground-truth``); the metrics grade the result with the paper's definitions
(vlmplan.relations) whatever planned it.
"""

from __future__ import annotations

import dataclasses
import time
from contextlib import contextmanager

import numpy as np

from .constraints import (altitude_band, altitude_certificate, banded_scene, check_holds_fit, fenced_scene,
                          fit_duration, limited_vehicle, poi_holds_s, scale_limits, standoff_ok, standoff_text)
from .errors import NoCandidates, TaskError
from .flown_check import FlownAnswer, check_flown, choose_aims, flown_warnings
from .geometry import collider, flight_region
from .keep_out import check_ends_outside, locate_keep_outs, scene_with_columns
from .limit_grades import grade_limits
from .metrics import clip_scores, ground_truth_visits, keyframe_iou, plan_metrics
from .orient import camera_schedule, camera_targets, dwell_times, max_yaw_rate, with_turnaround_keys, yaw_rate_scale
from .perceive import perceive_roadmap, refine
from .plan_config import ABLATIONS, PlanConfig, check_seed, choose_vehicle, load_config, resolve_position
from .plan_result import PLAN_VERSION, Plan, load_plan
from .prm import build_roadmap, default_margin
from .render import VIEW_DIRS
from .route import build_route, route_warning
from .scene import Scene
from .scenes import load_scene
from .segment import Segmenter, default_segmenter_spec, seeded_segmenter
from .smooth import smooth_route
from .task import Task, check_request
from .trajopt import optimize_with_dwells
from .verify import LazyVerifier, lazy_applies, perceive_and_route, weigh_eager
from .vehicles import get_vehicle
from .vlm import VLM, make_vlm

__all__ = ["plan", "Plan", "PlanConfig", "load_plan", "load_config", "ABLATIONS", "PLAN_VERSION", "make_judge"]


@contextmanager
def _timed(timings: dict, stage: str):
    t0 = time.perf_counter()
    yield
    timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - t0


def make_judge(vlm: VLM | str, seed: int = 0, **vlm_options) -> VLM:
    """A judge from a spec (a ``sim:`` judge seeded with the plan's seed) or an instance."""
    if not (vlm_options or isinstance(vlm, str)):
        return vlm
    opts = dict(vlm_options)
    if isinstance(vlm, str) and vlm.startswith("sim:"):
        opts.setdefault("seed", seed)
    return make_vlm(vlm, **opts)


def extract_task(vlm: VLM, request: str | None, task: Task | None, scene: Scene, scene_hint: bool = False) -> Task:
    """The task: given, or extracted from the request by the judge; checked against what the judge
    can answer (a ground-truth judge needs every POI annotated) before any work.

    scene_hint: also tell a real judge the scene's annotated object names (the extraction
    prompt's "Known objects"). Off by default: annotations reach a real judge only when the user
    asks (``plan(..., scene_hint=True)``, ``vlmplan plan --scene-hint``). Ground-truth judges read
    the annotations by design and always get them."""
    if task is None and request is None:
        raise TaskError("give a request (text) or a task")
    if request is not None:
        request = check_request(request)
    if task is None:
        extra = {"scene": scene} if vlm.needs_scene else {}
        hint = list(scene.object_names) if (vlm.needs_scene or scene_hint) else None
        task = vlm.extract(request, scene_hint=hint, **extra)
    check = getattr(vlm, "check_task", None)
    if check is not None:
        check(task, scene)
    return task


def plan(scene: Scene | str, request: str | None = None, task: Task | None = None, vlm: VLM | str = "oracle",
         config: PlanConfig = PlanConfig(), seed: int = 0, progress: bool = True,
         segmenter: Segmenter | str | None = None, select=None, scene_hint: bool = False, **vlm_options) -> Plan:
    """Plan an inspection flight for ``request`` (or a ready ``task``) in ``scene``.

    vlm: a backend spec or instance (vlmplan.vlm); vlm_options go to make_vlm. segmenter: a spec
    or instance (vlmplan.segment); by default ``ground-truth`` for the oracle and sim judges and
    ``groundedsam`` (its weights must be on disk) for real ones. By default the flight takes off
    from and lands at the scene's home when it has one (``config.start`` / ``config.end``).
    select: optional ``select(scene, perception) -> perception`` applied after Stage I, before
    routing; the planner never sets it (evaluation baselines do, e.g. vlmplan.eval.baselines'
    oracle-waypoints, which keeps one ground-truth viewpoint per POI as a user would choose).
    scene_hint: give a real judge the scene's annotated object names for extraction (off: see
    :func:`extract_task`).
    """
    timings: dict[str, float] = {}
    seed = check_seed(seed)
    scene = load_scene(scene) if isinstance(scene, str) else scene
    vlm = make_judge(vlm, seed, **vlm_options)
    segmenter = seeded_segmenter(segmenter if segmenter is not None else default_segmenter_spec(vlm.spec), seed)
    segmenter.check_scene(scene)
    config = dataclasses.replace(config, roadmap=dataclasses.replace(config.roadmap, seed=seed))
    start = resolve_position(scene, config.start, "start")
    end = resolve_position(scene, config.end, "end")
    warnings: list[str] = []
    with _timed(timings, "extract"):
        task = extract_task(vlm, request, task, scene, scene_hint)
    check_holds_fit(task)  # before any judge call about a viewpoint
    plan_scene, scene = scene, _within_limits(scene, task, config, start, end)  # the altitude band
    config = _roadmap_band(config, task, scene)
    with _timed(timings, "roadmap"):
        roadmap = build_roadmap(scene, config.roadmap)
    keep_outs = []
    if task.keep_out:  # located like POIs, then obstacles the flight cannot see (vlmplan.keep_out)
        with _timed(timings, "keep_out"):
            keep_outs = locate_keep_outs(scene, roadmap, task, vlm, segmenter, config.perceive.render_size,
                                         config.perceive.saliency_threshold, request, seed)
            check_ends_outside(keep_outs, (start, end))
            scene = scene_with_columns(scene, keep_outs)
            roadmap = build_roadmap(scene, config.roadmap)
    fenced = fenced_scene(scene, task, keep=(start, end))  # Stage III's obstacles: the band's planes too
    verifier = None
    if config.perceive.lazy and config.perceive.gate and select is None:
        with _timed(timings, "perceive"):  # perception and routing together (vlmplan.verify)
            if lazy_applies(config.perceive, segmenter):
                verifier = LazyVerifier(scene, roadmap, task, vlm, config.perceive, segmenter, request,
                                        config.refine_rounds, start=start, end=end, method=config.route_method,
                                        seed=seed, distinct_viewpoints=config.one_viewpoint_per_poi)
                roadmap, perception, rt = verifier.run()
            else:
                roadmap, perception, rt = perceive_and_route(
                    scene, roadmap, task, vlm, config.perceive, segmenter, request, config.refine_rounds,
                    start=start, end=end, method=config.route_method, seed=seed,
                    distinct_viewpoints=config.one_viewpoint_per_poi, progress=progress)
    else:
        with _timed(timings, "perceive"):
            perception = perceive_roadmap(scene, roadmap, task, vlm, config.perceive, segmenter, request=request,
                                  progress=progress, require_all=False)
            if config.refine_rounds > 0:
                roadmap, perception = refine(scene, roadmap, perception, vlm, config.perceive, config.refine_rounds,
                                             segmenter=segmenter, request=request, progress=progress, seed=seed)
            for p, cs in zip(task.pois, perception.candidates):
                if not cs:
                    raise NoCandidates(p.name, p.relation, roadmap.n)
            if select is not None:
                perception = select(scene, perception)
                for p, cs in zip(task.pois, perception.candidates):
                    if not cs:
                        raise NoCandidates(p.name, p.relation, roadmap.n)
            else:  # no decision on one answer: the evidence model weighs the eager pass's candidates too
                perception = weigh_eager(perception, roadmap, vlm, config.perceive)
            perception = _within_standoff(perception, config.perceive)
        with _timed(timings, "route"):
            rt = build_route(scene, roadmap, perception, start=start, end=end, method=config.route_method, seed=seed,
                             distinct_viewpoints=config.one_viewpoint_per_poi)
    smooth_answers: dict = {}  # the same place is asked once, whichever flight smooths through it
    flight = _fly(scene, task, vlm, config, roadmap, perception, rt, segmenter, request, start, end, timings,
                  smooth_answers, fenced)
    flown: list[FlownAnswer] = []
    checks = (config.flown_replans + 1) if (config.flown_check and verifier is not None
                                             and config.perceive.evidence == "combined") else 0
    smooth_calls = flight.smoothed.calls
    last: dict[int, FlownAnswer] = {}  # per POI, its latest flown answer
    checked: list = []  # per flight checked: (passes, round, roadmap, perception, route, flight, answers)
    r = 0
    while r < checks:
        nodes = {c.poi_index: c.node for c in rt.visits}
        ask = [j for j in range(len(task.pois)) if not (j in last and _same_visit(last[j], nodes.get(j), flight, j,
                                                                                 roadmap.spacing))]
        with _timed(timings, "flown_check"):
            asked = check_flown(scene, [task.pois[j] for j in ask], vlm, flight.visit_pos[ask],
                                flight.visit_dirs[ask], config.keyframe_size, config.keyframe_fov_deg, request,
                                segmenter, config.perceive.saliency_threshold)
        for j, (sal, a) in zip(ask, asked):
            last[j] = FlownAnswer(task.pois[j].name, r, nodes.get(j), tuple(float(x) for x in flight.visit_pos[j]),
                                  sal, a is not None and a.visible, a is not None and a.relation_ok, a is not None,
                                  "" if a is None else a.reason, config.perceive.saliency_threshold)
            flown.append(last[j])
            if nodes.get(j) is not None:
                verifier.add_flown(j, nodes[j], last[j].yes)
        answers = [last[j] for j in range(len(task.pois))]
        passed = all(a.yes for a in answers)
        checked.append((sum(a.yes for a in answers), r, roadmap, perception, rt, flight, dict(last)))
        if r == checks - 1 and not passed:
            break  # out of replans: fly the checked plan, its flown 'no's reported
        failed = [j for j, a in last.items() if not a.yes]
        with _timed(timings, "perceive"):  # the answers are evidence: verify and route again
            try:
                roadmap_new, perception_new, rt_new = verifier.run()
                worth = _worth_flying(verifier, rt, rt_new, failed)
                while not passed and r < checks - 1 and not worth:
                    r += 1  # a replan spent searching on: it only moved failed POIs to viewpoints turned down
                    if not verifier.reopen([c.poi_index for c in rt_new.visits if c.poi_index in failed]):
                        break
                    roadmap_new, perception_new, rt_new = verifier.run()
                    worth = _worth_flying(verifier, rt, rt_new, failed)
            except NoCandidates:  # cannot happen after a checked plan (settling keeps a viewpoint); be safe
                break
        same = [(c.poi_index, c.node) for c in rt_new.visits] == [(c.poi_index, c.node) for c in rt.visits]
        if same:  # the flight stands; its visits carry the confidence they have now
            roadmap, perception, rt = roadmap_new, perception_new, rt_new
        if same or passed or r >= checks - 1 or not worth:
            break
        roadmap, perception, rt = roadmap_new, perception_new, rt_new
        flight = _fly(scene, task, vlm, config, roadmap, perception, rt, segmenter, request, start, end, timings,
                      smooth_answers, fenced)
        smooth_calls += flight.smoothed.calls
        r += 1
    flown_now = flown
    b = flight_to_fly([c[0] for c in checked])  # the flight is always the last checked one
    if b is not None and b != len(checked) - 1:  # a replan passed fewer pictures: fly the better one
        passes, r_best, roadmap, perception, rt, flight, kept = checked[b]
        flown_now = list(kept.values())
        warnings.append(f"flown check: the flight of replan {r_best} is flown: its pictures passed {passes} of "
                        f"{len(task.pois)} POIs, more than any later replan's")
    warnings += flight.warnings + confidence_warnings(rt, config.perceive, eager=verifier is None,
                                                  answers=perception.extra.get("answers_per_poi")) \
        + flown_warnings(flown_now) + standoff_warnings(task, flight.visit_pos, perception, config.perceive)
    scene = plan_scene  # the plan keeps the scene as given (the band is the task's, in plan.json)
    sm, targets, tres, schedule = flight.smoothed, flight.targets, flight.trajopt, flight.schedule
    sample_t, dirs, visit_pos, visit_dirs = flight.sample_t, flight.dirs, flight.visit_pos, flight.visit_dirs
    visit_times = {p.name: float(t) for p, t in zip(task.pois, schedule.visit_times)}
    out = Plan(scene, request, task, roadmap, perception, rt, sm, tres, dirs, sample_t, visit_times, visit_pos,
               visit_dirs, vlm, config, seed, timings, camera=schedule, targets=targets, segmenter=segmenter.spec,
               start=start, end=end, warnings=warnings)
    out.flown_check = [a.to_dict() for a in flown]
    with _timed(timings, "metrics"):
        if scene.objects:
            out.ground_truth = ground_truth_visits(scene, task, visit_pos, visit_dirs, config.keyframe_size,
                                                   config.keyframe_fov_deg)
        out.metrics = plan_metrics(out)
        out.metrics["vlm"]["calls_smooth"] = smooth_calls
        out.metrics["vlm"]["calls_flown_check"] = sum(a.asked for a in flown)
        out.metrics["vlm"]["segmenter"] = segmenter.spec
        out.metrics["limits"] = grade_limits(scene, task, tres.trajectory, schedule, visit_pos, perception.located,
                                             config.perceive.sensor, flight.band_certified, keep_outs)
        out.metrics["vlm"]["calls_keep_out"] = sum(v.calls for v in keep_outs)
        out.metrics["iou"] = (keyframe_iou(scene, task, out.ground_truth, segmenter, rt.visits,
                                           config.perceive.render_size) if scene.objects else None)
        per_poi = clip_scores(out, config.clip_model) if config.clip_model else None
        out.metrics["clip_per_poi"] = per_poi
        out.metrics["clip"] = float(np.nanmean(list(per_poi.values()))) if per_poi else None
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class _Flight:
    """Stages II-b and III for one route: what plan() keeps of them."""

    smoothed: object
    targets: list
    trajopt: object
    schedule: object
    sample_t: np.ndarray
    dirs: np.ndarray
    visit_pos: np.ndarray
    """(k, 3) metres: the flown position at each POI's visit time (Task.pois order)."""
    visit_dirs: np.ndarray
    """(k, 3): the flown camera direction there."""
    warnings: list
    band_certified: bool | None = None
    """Whether the control points keep the task's altitude band (None: the task has none)."""


def flight_to_fly(passes: list[int]) -> int | None:
    """Of the flights the flown check saw (``passes``: per flight in order, the POIs whose picture
    passed), the one to fly: the most passes, the latest on a tie (it has the most evidence
    behind it); None without any. A replan can move a visit that passed to fix one that did not
    and lose both; what was checked and passed is not thrown away for it."""
    if not passes:
        return None
    return max(range(len(passes)), key=lambda k: (passes[k], k))


def _aims_seen(scene, task, segmenter, config: PlanConfig, sm, rt, targets: dict) -> dict:
    """Each POI's camera target: the located box's centre (vlmplan.orient.camera_targets) or its
    judged view's mask, whichever the flown keyframe from its waypoint shows it more salient in
    (vlmplan.flown_check.choose_aims; the segmenter only, no judge call)."""
    where = {i: w for w, serves in enumerate(sm.pois) for i in serves}
    by_poi = {c.poi_index: c for c in rt.visits}
    idx = [i for i in sorted(targets) if i in where and i in by_poi]
    if not idx or segmenter is None:
        return targets
    mask = {i: by_poi[i].target if sm.poi_targets.get(i) is None else sm.poi_targets[i] for i in idx}
    alts = [[targets[i], mask[i]] for i in idx]
    pick = choose_aims(scene, segmenter, [task.pois[i] for i in idx], sm.positions[[where[i] for i in idx]], alts,
                       config.keyframe_size, config.keyframe_fov_deg)
    return {**targets, **{i: np.asarray(a[k], float) for i, a, k in zip(idx, alts, pick)}}


def _fly(scene, task, vlm, config: PlanConfig, roadmap, perception, rt, segmenter, request, start, end,
         timings: dict, answers: dict | None = None, fenced: Scene | None = None) -> _Flight:
    """Smooth the route, optimise the trajectory and schedule the camera (paper II-b, III).
    answers: the smoothing's judge answers by place, shared by every flight of one plan. fenced:
    the scene Stage III avoids (vlmplan.constraints.fenced_scene: the altitude band's planes)."""
    warnings = route_warning_lines(rt)
    with _timed(timings, "smooth"):
        sm = smooth_route(scene, rt, task, vlm, roadmap.margin, config.smooth, config.perceive, segmenter,
                          request=request, located=perception.located,
                          evidence=perception.extra.get("evidence_state"), answers=answers,
                          surface=perception.mask_points or None)
    tcfg = config.trajopt
    vehicle = limited_vehicle(get_vehicle(choose_vehicle(scene, config.vehicle) if tcfg.vehicle is None
                                          else tcfg.vehicle), task)  # the task's speed limit, if lower
    tcfg = dataclasses.replace(tcfg, vehicle=vehicle, margin=roadmap.margin if tcfg.margin is None else tcfg.margin)
    yaw_max = vehicle.yaw_rate_max
    holds = poi_holds_s(task)  # the task's dwell_s: the camera holds those POIs that long
    with _timed(timings, "trajopt"):
        targets, missing = camera_targets(sm.positions, sm.pois, sm.poi_targets, rt.visits, VIEW_DIRS,
                                          perception.located)
        warnings += missing
        targets = _aims_seen(scene, task, segmenter, config, sm, rt, targets)
        dwell = dwell_times(sm.positions, sm.pois, targets, yaw_max, config.camera, holds)
        tres = optimize_with_dwells(collider(fenced if fenced is not None else scene), sm.positions, sm.is_poi,
                                    dwell, tcfg)
    with _timed(timings, "camera"):
        schedule = camera_schedule(tres.waypoint_times, sm.positions, sm.pois, targets, dwell, len(task.pois),
                                   yaw_max, config.camera, holds)
        schedule = with_turnaround_keys(schedule, tres.trajectory)  # an out-and-back: turn, do not flip
        scale = yaw_rate_scale(tres.trajectory, schedule, yaw_max)
        if scale > 1.0:  # the camera may not turn faster than the vehicle allows: fly the same path slower
            tres = _slowed(tres, scale)
            schedule = schedule.scaled(scale)
        fit = fit_duration(tres.trajectory.duration, _min_scale(tres.trajectory, schedule, vehicle, tcfg, task),
                           task)
        if fit < 1.0:  # the task's flight time: the same path, faster, within every limit
            tres = _slowed(tres, fit, "sped up x{:.2f} for the task's flight time".format(1.0 / fit))
            schedule = schedule.scaled(fit)
        traj = tres.trajectory
        band_ok = None if task.altitude_m is None else altitude_certificate(
            traj.control_points, task, _climb_pieces(traj, tres.waypoint_times, sm.is_poi))
        if band_ok is False:
            warnings.append(f"the trajectory's control points leave the altitude band {list(task.altitude_m)} m, "
                            "so the band is not certified (the dense samples in the metrics say where)")
        sample_t = np.linspace(0.0, traj.duration, config.trajectory_samples)
        dirs = schedule.directions(traj, sample_t)
        visit_pos = traj.position(schedule.visit_times)
        visit_dirs = schedule.directions(traj, schedule.visit_times)
    return _Flight(sm, targets, tres, schedule, sample_t, dirs, visit_pos, visit_dirs, warnings, band_ok)


def _worth_flying(verifier, rt, rt_new, failed: list[int]) -> bool:
    """Is a replan worth flying and checking again? Only where it moves some POI whose flown
    picture the judge turned down (``failed``) to a viewpoint the judge said yes to: one that can
    only move them to viewpoints turned down too (the budget spent, the most confident 'no' next:
    an object the judge never sees) would spend a flown check and a round on pictures the judge
    has as good as answered (measured: city_block 1, sim:gpt-4o seed 0, the red car 'over': four
    replans, each to another 'no'). The plan then searches on instead (LazyVerifier.reopen: half
    a budget more, as a flown 'no' gives), a replan spent each time, and flies only a route worth
    it."""
    old = {c.poi_index: c.node for c in rt.visits}
    return any(verifier.said_yes(c.poi_index, c.node) for c in rt_new.visits
               if c.poi_index in failed and old.get(c.poi_index) != c.node)


BAND_ROOM = 2.0
"""Viewpoints keep this many vehicle margins inside the altitude band: one for the fence plane's
clearance in Stage III, one for the curve's room to bend."""


def _band_margin(scene: Scene, config: PlanConfig) -> float:
    return BAND_ROOM * (default_margin(scene) if config.roadmap.margin is None else float(config.roadmap.margin))


def _within_limits(scene: Scene, task: Task, config: PlanConfig, start, end) -> Scene:
    """The scene the stages plan in: its flight region cut to the task's altitude band."""
    return banded_scene(scene, task, _band_margin(scene, config), keep=(start, end))


def _roadmap_band(config: PlanConfig, task: Task, scene: Scene) -> PlanConfig:
    """``config`` with the roadmap's sampling band narrowed to the task's altitude band."""
    band = altitude_band(task, tuple(flight_region(scene)[:, 2]), 0.0)
    if band is None:
        return config
    if config.roadmap.altitude is not None:
        band = (max(band[0], config.roadmap.altitude[0]), min(band[1], config.roadmap.altitude[1]))
        if not band[0] < band[1]:
            raise TaskError(f"the task's altitude band {list(task.altitude_m)} m and config.roadmap.altitude "
                            f"{list(config.roadmap.altitude)} do not overlap")
    return dataclasses.replace(config, roadmap=dataclasses.replace(config.roadmap, altitude=band))


def _within_standoff(perception, config):
    """The eager pass's candidates kept to each POI's standoff for its located box (all of them
    where none is within: the standoff warning on the flown pose then says so)."""
    cands = []
    for j, (p, cs) in enumerate(zip(perception.task.pois, perception.candidates)):
        box = perception.located[j] if perception.located else None
        surface = perception.mask_points[j] if perception.mask_points else None
        ok = [c for c in cs if standoff_ok(c.position, box, p, config.sensor, surface)[0]]
        cands.append(tuple(ok) if ok else tuple(cs))
    return dataclasses.replace(perception, candidates=tuple(cands))


def standoff_warnings(task: Task, visit_pos: np.ndarray, perception, config) -> list[str]:
    """One line per POI whose flown visit lies outside its standoff for its located box."""
    out = []
    for j, p in enumerate(task.pois):
        box = perception.located[j] if perception.located else None
        surface = perception.mask_points[j] if perception.mask_points else None
        if box is not None and not standoff_ok(visit_pos[j], box, p, config.sensor, surface)[0]:
            out.append(f"{p.name!r} is seen from outside its standoff ({standoff_text(p, config.sensor)}) at its "
                       "visit, by the box located for it: no viewpoint within it was accepted")
    return out


def _climb_pieces(traj, waypoint_times: np.ndarray, is_poi: np.ndarray) -> tuple[int, ...]:
    """Pieces flown before the first POI waypoint and after the last (take-off and landing)."""
    t = np.asarray(waypoint_times, float)[np.asarray(is_poi, bool)]
    if not len(t):
        return tuple(range(traj.n_pieces))
    knots = traj.knot_times
    return tuple(int(i) for i in range(traj.n_pieces) if knots[i + 1] <= t.min() + 1e-9 or knots[i] >= t.max() - 1e-9)


SAME_VISIT_FRAC = 0.02
"""A replanned flight's visit counts as the one already checked (and passed) when it is served
from the same node and flown within this fraction of the roadmap spacing of the checked pose."""


def _same_visit(answer: FlownAnswer, node, flight: _Flight, j: int, spacing: float) -> bool:
    """Did the flown check already pass POI j's visit as this flight flies it (same node, same place)?"""
    moved = float(np.linalg.norm(np.subtract(answer.position, flight.visit_pos[j])))
    return answer.yes and answer.node == node and moved <= SAME_VISIT_FRAC * spacing


def route_warning_lines(rt) -> list[str]:
    """The route solver's note (e.g. lns beyond the dp's reach), as a list."""
    note = route_warning(rt.solution)
    return [] if note is None else [note]


def confidence_warnings(route, config, eager: bool = False, answers: list | None = None) -> list[str]:
    """One line per visit the evidence left below ``min_confidence`` (vlmplan.evidence): after the
    evidence budget ran out or refinement found no more viewpoints to ask about (``answers``: the
    judge's answers per POI, as perception.extra['answers_per_poi']), or, for the eager pass
    (``eager``), among the candidates it judged."""
    def why(j: int) -> str:
        if eager:
            return ("none of the candidates the eager pass judged reached it; check it, or plan with lazy "
                    "verification (which asks for more evidence)")
        n = answers[j] if answers is not None and j < len(answers) else None
        if n is None or n >= config.evidence_budget:
            return f"after the evidence budget of {config.evidence_budget} calls ran out; "
        return (f"after {n} judge answer(s), when refinement found no other viewpoint to ask about "
                f"(budget {config.evidence_budget}); ")
    return [f"low confidence: {c.poi!r} is visited at the most confident viewpoint the judge was asked about "
            f"(confidence {c.confidence:.2f} < min_confidence {config.min_confidence:g}) " + why(c.poi_index)
            + ("" if eager else "check it, or give the judge more budget" if c.judgement.yes else
               "the judge said no there too, and nowhere yes with more confidence: perhaps the POI is not in "
               "this scene or goes by another name; check it")
            for c in route.visits if getattr(c, "low_confidence", False) and c.confidence is not None]


def _min_scale(traj, schedule, vehicle, tcfg, task: Task) -> float:
    """The fastest uniform retiming of ``traj`` (vlmplan.constraints.scale_limits)."""
    t = np.linspace(0.0, traj.duration, 1500)
    peak = max_yaw_rate(schedule.directions(traj, t), t)
    ratio = max([p.dwell_s / max(float(schedule.visit_hold_s[j]), 1e-12)
                 for j, p in enumerate(task.pois) if p.dwell_s is not None], default=0.0)
    return scale_limits(traj, vehicle, tcfg.limit_fraction, 1.02 * peak, ratio)


def _slowed(tres, scale: float, note: str | None = None):
    """The trajectory result flown ``scale`` times slower (same path)."""
    return dataclasses.replace(
        tres, trajectory=tres.trajectory.time_scaled(scale), poi_times=np.asarray(tres.poi_times) * scale,
        waypoint_times=np.asarray(tres.waypoint_times) * scale, max_speed=tres.max_speed / scale,
        max_acceleration=tres.max_acceleration / scale**2,
        dwell_s=None if tres.dwell_s is None else np.asarray(tres.dwell_s) * scale,
        notes=tuple(tres.notes) + (note or f"slowed x{scale:.2f} for the camera's yaw rate",))
