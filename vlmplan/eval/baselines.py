"""The baselines of paper Table III, named for what they are, swept like the ablations.

* ``oracle-waypoints`` (the paper's Oracle): one viewpoint per POI chosen from ground truth as a
  user would choose it: among the roadmap nodes where the ``oracle`` judge (annotations) sees the
  POI with its relation holding (paper IV-A, :mod:`vlmplan.relations`), the one with the best
  view (highest ground-truth saliency, then the nearest); then our routing over those fixed
  waypoints, Stage II-b (smoothing, the oracle re-checking) and Stage III.
* ``prm-vlm`` (the paper's PRM+VLM): Stage I only, with the run's judge. Every candidate the
  judge and segmenter accept is visited, in a random order that keeps the ordered POIs in order
  (all candidates of an ordered POI before those of the next), along roadmap shortest paths,
  from the start to the end; no simplification, no smoothing, no trajectory optimisation. Its
  kappa and jerk are those of the unconstrained minimum-snap curve through the path's vertices
  (rest to rest, first-guess timing: what the path is before any optimisation); steps and
  distance are the roadmap path's. Each POI is graded at its first visit.
* ``greedy``: our pipeline with the nearest-next-candidate route (``route_method="greedy"``).
* ``ours``: our pipeline (``PlanConfig()``).

LM-Nav, VoroNav and UniGoal are other systems (front-view navigation); they are not here.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..errors import ConfigError, InfeasibleRoute, VlmplanError
from ..geometry import collider
from ..metrics import ground_truth_visits, integrated_jerk, mean_curvature
from ..render import VIEW_DIRS
from ..relations import Box, relation_truth
from .ablate import cached_scene, intended_of, judge_for, make_specs, plan_row, refused, run_config, task_of
from .grading import grade_intended, grade_plan
from .sweep import RunResult, RunSpec, SweepConfig, run_sweep
from .tables import write_tables

BASELINES = ("oracle-waypoints", "prm-vlm", "greedy", "ours")


def best_viewpoints(scene, perception):
    """``perception`` with one candidate per POI: a ground-truth one (its relation holds at the
    node by paper IV-A) with the highest saliency, ties to the nearest to the object."""
    keep = []
    for poi, cands in zip(perception.task.pois, perception.candidates):
        obj = scene.find_object(poi.name)
        if obj is None or not cands:
            keep.append(cands[:1])
            continue
        pos = np.array([c.position for c in cands])
        truth = relation_truth(pos, Box.of(obj), poi.relation)
        ok = np.ones(len(cands), bool) if truth is None else np.asarray(truth, bool)
        dist = np.linalg.norm(pos - obj.center, axis=1)
        score = [(bool(o), c.saliency, -d) for o, c, d in zip(ok, cands, dist)]
        keep.append((cands[max(range(len(cands)), key=score.__getitem__)],))
    return dataclasses.replace(perception, candidates=tuple(keep))


def run_baseline(spec: RunSpec) -> RunResult:
    """One baseline run (``spec.variant`` names the baseline)."""
    from ..pipeline import plan

    t0 = time.perf_counter()
    if spec.variant not in BASELINES:
        raise ConfigError(f"unknown baseline {spec.variant!r}; valid: {', '.join(BASELINES)}")
    if spec.variant == "prm-vlm":
        try:
            return _prm_vlm(spec, t0)
        except VlmplanError as e:
            return refused(spec, cached_scene(spec.scene), e, time.perf_counter() - t0)
    scene = cached_scene(spec.scene)
    config = run_config(spec, "full")
    select = None
    if spec.variant == "oracle-waypoints":
        vlm = judge_for(dataclasses.replace(spec, vlm="oracle"))
        select = best_viewpoints
    else:
        vlm = judge_for(spec)
        if spec.variant == "greedy":
            config = dataclasses.replace(config, route_method="greedy")
    try:
        p = plan(scene, request=spec.request, task=task_of(spec), vlm=vlm, config=config, seed=spec.seed,
                 progress=False, segmenter=spec.segmenter, select=select)
    except VlmplanError as e:
        return refused(spec, scene, e, time.perf_counter() - t0)
    graded = grade_plan(scene, intended_of(spec, scene), p)
    data = p.to_dict()
    data["eval"] = {"baseline": spec.variant, "request_id": spec.request_id, "intended": spec.intended,
                    "graded_intended": graded}
    return RunResult(plan_row(p.metrics, time.perf_counter() - t0, graded=graded), data)


def stage_one(scene, spec: RunSpec, config):
    """Stage I as ``plan()`` runs it (extraction, roadmap, perception and refinement):
    (vlm, task, roadmap, perception)."""
    from ..perceive import perceive_roadmap, refine
    from ..pipeline import extract_task
    from ..prm import build_roadmap
    from ..segment import default_segmenter_spec, seeded_segmenter

    vlm = judge_for(spec)
    segmenter = seeded_segmenter(spec.segmenter or default_segmenter_spec(vlm.spec), spec.seed)
    config = dataclasses.replace(config, roadmap=dataclasses.replace(config.roadmap, seed=spec.seed))
    task = extract_task(vlm, spec.request, task_of(spec), scene)
    roadmap = build_roadmap(scene, config.roadmap)
    perception = perceive_roadmap(scene, roadmap, task, vlm, config.perceive, segmenter, request=spec.request,
                          progress=False, require_all=False)
    if config.refine_rounds > 0:
        roadmap, perception = refine(scene, roadmap, perception, vlm, config.perceive, config.refine_rounds,
                                     segmenter=segmenter, request=spec.request, progress=False, seed=spec.seed)
    return vlm, task, roadmap, perception


def random_feasible_order(task, perception, rng: np.random.Generator) -> list:
    """Every candidate once, in a random order in which each ordered POI's candidates all come
    before the next ordered POI's (unordered POIs' candidates anywhere)."""
    items = [c for cs in perception.candidates for c in cs]
    perm = [items[i] for i in rng.permutation(len(items))]
    n_ord = len(task.ordered)
    slots = [i for i, c in enumerate(perm) if c.poi_index < n_ord]
    ordered = sorted((perm[i] for i in slots), key=lambda c: c.poi_index)  # stable: random within a POI
    for i, c in zip(slots, ordered):
        perm[i] = c
    return perm


def _attach(scene, roadmap, position) -> int:
    col = collider(scene)
    k = min(20, roadmap.n)
    _, idx = cKDTree(roadmap.nodes).query(position, k=k)
    idx = np.atleast_1d(idx)
    ok = col.segments_free(np.broadcast_to(position, (k, 3)), roadmap.nodes[idx], roadmap.margin)
    if not ok.any():
        raise InfeasibleRoute(f"no roadmap node is reachable in a straight line from {np.round(position, 2).tolist()}")
    return int(idx[np.flatnonzero(ok)[0]])


def _prm_vlm(spec: RunSpec, t0: float) -> RunResult:
    from ..metrics import order_satisfied
    from ..plan_config import choose_vehicle, resolve_position
    from ..trajopt import min_snap_through, segment_durations

    scene = cached_scene(spec.scene)
    config = run_config(spec, "full")
    vlm, task, roadmap, perception = stage_one(scene, spec, config)
    missing = [p.name for p, cs in zip(task.pois, perception.candidates) if not cs]
    if missing:
        raise InfeasibleRoute(f"Stage I found no candidate for {', '.join(missing)}")
    order = random_feasible_order(task, perception, np.random.default_rng(spec.seed))
    start = resolve_position(scene, config.start, "start")
    end = resolve_position(scene, config.end, "end")
    stops = [c.node for c in order]
    nodes: list[int] = []
    first = _attach(scene, roadmap, start) if start is not None else stops[0]
    last = _attach(scene, roadmap, end) if end is not None else stops[-1]
    seq = [first] + stops + [last]
    _, pred = roadmap.shortest_paths(sorted(set(seq)))
    row_of = {s: i for i, s in enumerate(sorted(set(seq)))}
    for a, b in zip(seq, seq[1:]):
        leg = roadmap.path(a, b, pred[row_of[a]])
        nodes += leg if not nodes else leg[1:]
    pts = [roadmap.nodes[n] for n in nodes]
    if start is not None:
        pts.insert(0, np.asarray(start, float))
    if end is not None:
        pts.append(np.asarray(end, float))
    path = _dedupe(np.array(pts))
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    vehicle = choose_vehicle(scene, config.vehicle)
    if len(path) >= 2:
        durations = segment_durations(seg, vehicle)
        _, curve = min_snap_through(path, durations, config.trajopt.degree, config.trajopt.continuity)
        kappa, jerk, duration = mean_curvature(curve), integrated_jerk(curve), float(durations.sum())
    else:
        kappa = jerk = duration = 0.0
    firsts = {}
    for c in order:
        firsts.setdefault(c.poi_index, c)
    visit_pos = np.array([firsts[i].position for i in range(len(task.pois))])
    visit_dir = np.array([_direction(firsts[i]) for i in range(len(task.pois))])
    metrics = {"kappa": kappa, "jerk": jerk, "steps": int(len(path) - 1), "distance_m": float(seg.sum()),
               "duration_s": duration, "vlm": {"backend": vlm.spec, "calls": vlm.usage.calls}, "clip": None}
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    visit_t = {p.name: float(cum[_index_of(path, firsts[i].position)]) for i, p in enumerate(task.pois)}
    metrics["order_satisfied"] = order_satisfied(task, visit_t)
    gt = None
    if scene.objects:
        gt = ground_truth_visits(scene, task, visit_pos, visit_dir, config.keyframe_size, config.keyframe_fov_deg)
        known = [g for g in gt if g["seen"] is not None]
        rel = [g["relation_ok"] for g in known if g["relation_ok"] is not None]
        metrics["poi_coverage"] = float(np.mean([g["seen"] for g in known])) if known else None
        metrics["relation_satisfaction"] = float(np.mean(rel)) if rel else None
    fs = perception.faces_seen
    metrics["coverage_roadmap"] = float(fs.mean()) if fs is not None and fs.size else None
    data = {"version": 1, "baseline": "prm-vlm", "scene": {"name": scene.name}, "request": spec.request,
            "task": task.to_dict(), "waypoints": [{"position": p.tolist(), "poi": None, "look_at": None} for p in path],
            "visits": [{"poi": p.name, "position": visit_pos[i].tolist()} for i, p in enumerate(task.pois)],
            "metrics": metrics, "vlm": metrics["vlm"],
            "eval": {"baseline": "prm-vlm", "request_id": spec.request_id, "intended": spec.intended,
                     "candidates_visited": len(order)}}
    intended = intended_of(spec, scene)
    graded = None if intended is None else grade_intended(scene, intended, task, gt, visit_pos, visit_t)
    data["eval"]["graded_intended"] = graded
    return RunResult(plan_row(metrics, time.perf_counter() - t0, graded=graded), data)


def _direction(c) -> np.ndarray:
    if c.target is not None and np.linalg.norm(np.asarray(c.target) - c.position) > 1e-6:
        d = np.asarray(c.target, float) - c.position
        return d / np.linalg.norm(d)
    return np.asarray(VIEW_DIRS[c.view], float)


def _dedupe(path: np.ndarray) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-9])
    return path[keep]


def _index_of(path: np.ndarray, p) -> int:
    return int(np.argmin(np.linalg.norm(path - np.asarray(p), axis=1)))


def baselines(scenes: Sequence[str], vlm: str, out: str | Path, methods: Sequence[str] = BASELINES,
              seeds: Sequence[int] = (0,), task_file: str | None = None, n_requests: int | None = None,
              config: dict | None = None, segmenter: str | None = None, cache: str | None = None,
              sweep: SweepConfig = SweepConfig()):
    """Run (or resume) the Table III sweep under ``out``; write baselines.csv / .md / .png."""
    bad = [m for m in methods if m not in BASELINES]
    if bad:
        raise ConfigError(f"unknown baseline {bad[0]!r}; valid: {', '.join(BASELINES)}")
    specs = make_specs(scenes, vlm, methods, seeds, task_file, n_requests, config, segmenter, cache)
    report = run_sweep(specs, run_baseline, out, sweep, desc=f"baselines ({vlm})")
    write_tables(report.rows, out, "baselines", methods, vlm)
    return report
