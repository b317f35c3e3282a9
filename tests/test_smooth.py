"""Smoothing never lengthens the path, never collides, never keeps a POI waypoint the judge
rejects, and terminates; simplification keeps every POI waypoint."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import build_yard  # noqa: E402

from vlmplan.geometry import collider
from vlmplan.perceive import PerceiveConfig, check_position, perceive_roadmap
from vlmplan.prm import RoadmapConfig, build_roadmap
from vlmplan.route import build_route
from vlmplan.smooth import SmoothConfig, simplify, smooth_route, turning_angles
from vlmplan.task import POI, Task
from vlmplan.vlm.oracle import OracleJudge

PCFG = PerceiveConfig(render_size=64)


@pytest.fixture(scope="module")
def setup():
    scene = build_yard()
    task = Task((POI("crate", "over"), POI("tower", "around")), (POI("van", "in_front"),))
    # seed 1: a node over the crate (seed 0 had one only while the field ignored the ground below
    # its grid and let nodes 1.0 m above it pass for twice the 0.58 m margin)
    roadmap = build_roadmap(scene, RoadmapConfig(n_samples=300, spacing_frac=0.09, seed=1))
    judge = OracleJudge()
    perception = perceive_roadmap(scene, roadmap, task, judge, PCFG, progress=False)
    rt = build_route(scene, roadmap, perception, method="dp")
    return scene, task, roadmap, judge, rt


class Picky(OracleJudge):
    """The oracle, but it says 'no' everywhere except at the positions it was told to accept."""

    def __init__(self, accept):
        super().__init__()
        self.accept = [np.asarray(a, float) for a in accept]
        self.asked = 0

    def truth(self, views, poi, scene):
        self.asked += 1
        j = super().truth(views, poi, scene)
        pos = views[0].camera.position
        if not any(np.allclose(pos, a) for a in self.accept):
            return type(j)(j.poi, False, False, "picky", j.raw)
        return j


def _segments_clear(scene, pts, margin):
    col = collider(scene)
    dense = np.concatenate([np.linspace(a, b, 40) for a, b in zip(pts[:-1], pts[1:])])
    return float(col.clearance(dense).min()) >= margin - 1e-9


def test_full_smoothing_properties(setup):
    scene, task, roadmap, judge, rt = setup
    sm = smooth_route(scene, rt, task, judge, roadmap.margin, SmoothConfig(), PCFG)
    # never lengthens: monotone non-increasing lengths, final <= roadmap path
    assert all(a >= b - 1e-9 for a, b in zip(sm.lengths, sm.lengths[1:]))
    assert sm.length <= rt.length + 1e-9
    # never collides
    assert _segments_clear(scene, sm.positions, roadmap.margin)
    # every POI is still served, in the same order, and the judge accepts each POI waypoint
    served = [i for ps in sm.pois for i in ps]
    assert served == [i for ps in rt.pois for i in ps]
    for w, ps in enumerate(sm.pois):
        for i in ps:
            ok, *_ = check_position(scene, sm.positions[w], task.pois[i], judge, config=PCFG)
            assert ok, f"POI waypoint {w} for {task.pois[i].name} is not confirmed"
    # terminated before the sweep limit, and ends are fixed
    assert sm.sweeps < SmoothConfig().max_sweeps
    np.testing.assert_allclose(sm.positions[0], rt.positions[0])
    np.testing.assert_allclose(sm.positions[-1], rt.positions[-1])


def test_poi_waypoints_stay_where_the_judge_says_no(setup):
    scene, task, roadmap, _, rt = setup
    picky = Picky(accept=[])  # rejects every new position
    sm = smooth_route(scene, rt, task, picky, roadmap.margin, SmoothConfig(simplify=False), PCFG)
    orig = {tuple(p) for p, s in zip(rt.positions, rt.pois) if s}
    for p, s in zip(sm.positions, sm.pois):
        if s:
            assert tuple(p) in orig, "a POI waypoint moved although the judge rejected the move"
    if any(len(s) == 0 for s in rt.pois[1:-1]):
        assert sm.moves > 0 or sm.length <= rt.length  # connectors may still move without a call


def test_ablation_switches(setup):
    scene, task, roadmap, judge, rt = setup
    none = smooth_route(scene, rt, task, judge, roadmap.margin, SmoothConfig(simplify=False, smooth=False), PCFG)
    np.testing.assert_allclose(none.positions, rt.positions)
    assert none.calls == 0
    simp = smooth_route(scene, rt, task, judge, roadmap.margin, SmoothConfig(smooth=False), PCFG)
    assert len(simp.positions) <= len(rt.positions) and simp.length <= rt.length + 1e-9
    assert simp.calls == 0


def test_simplify_keeps_pois_and_is_free(setup):
    scene, _, roadmap, _, rt = setup
    keep = simplify(scene, rt.positions, rt.is_poi, roadmap.margin)
    assert set(np.flatnonzero(rt.is_poi)) <= set(keep.tolist())
    assert keep[0] == 0 and keep[-1] == len(rt.positions) - 1
    assert _segments_clear(scene, rt.positions[keep], roadmap.margin)


def test_turning_angles():
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [2, 1, 0.0]])
    a = turning_angles(p)
    np.testing.assert_allclose(a, [0, np.pi / 2, np.pi / 2, 0], atol=1e-12)
    assert turning_angles(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]]))[1] == pytest.approx(0)


# --- waves: the sweep's judge calls in rounds, the sequential result --------------------------------

from hypothesis import given, settings, strategies as st  # noqa: E402

from vlmplan.perceive import check_pois  # noqa: E402
from vlmplan.smooth import waves  # noqa: E402


@settings(max_examples=80, deadline=None)
@given(st.integers(3, 14).flatmap(lambda n: st.permutations(list(range(1, n)))))
def test_waves_are_independent_and_keep_every_adjacent_pair_in_order(order):
    ws = waves(list(order))
    assert sorted(w for wave in ws for w in wave) == sorted(order)
    where = {w: k for k, wave in enumerate(ws) for w in wave}
    for wave in ws:
        assert all(abs(a - b) > 1 for a in wave for b in wave if a != b)
    rank = {w: i for i, w in enumerate(order)}
    for w in order:
        if w + 1 in rank:
            first, second = sorted((w, w + 1), key=rank.get)
            assert where[first] < where[second]


def _sequential(scene, rt, task, judge, margin, config=SmoothConfig()):
    """Simplification, then the smoothing sweep one waypoint at a time (the module docstring's
    algorithm, no waves)."""
    col = collider(scene)
    keep = simplify(scene, rt.positions, rt.is_poi, margin)
    pos, pois = rt.positions[keep].copy(), [rt.pois[i] for i in keep]
    tol = config.min_move * scene.diagonal
    memo, frozen = {}, set()
    for _ in range(config.max_sweeps):
        moved = 0
        for w in np.argsort(-turning_angles(pos)):
            if w in (0, len(pos) - 1) or w in frozen or turning_angles(pos[w - 1:w + 2])[1] < 1e-6:
                continue
            mid, alpha, refused, moved_w = 0.5 * (pos[w - 1] + pos[w + 1]), 1.0, False, False
            while alpha >= config.alpha_min:
                new = alpha * mid + (1 - alpha) * pos[w]
                if np.linalg.norm(new - pos[w]) < tol:
                    break
                ok = col.segments_free(np.stack([pos[w - 1], new]), np.stack([new, pos[w + 1]]), margin).all()
                gain = (np.linalg.norm(pos[w - 1] - pos[w]) + np.linalg.norm(pos[w] - pos[w + 1])
                        - np.linalg.norm(pos[w - 1] - new) - np.linalg.norm(new - pos[w + 1]))
                if ok and pois[w]:
                    key = (new.round(9).tobytes(), tuple(pois[w]))
                    if key not in memo and gain < config.min_gain * scene.diagonal:
                        break  # not worth a call, nor any smaller step
                    if key not in memo:
                        memo[key] = check_pois(scene, new, [task.pois[i] for i in pois[w]], judge, None, PCFG)[0]
                        refused = refused or not memo[key]
                    ok = memo[key]
                if ok:
                    pos[w] = new
                    moved += 1
                    moved_w = True
                    break
                alpha /= 2
            if refused and not moved_w and config.freeze_refused:
                frozen.add(w)  # the judge refused every step: not tried in later sweeps
        if not moved:
            break
    return pos


def test_waves_give_the_sequential_result_in_fewer_rounds(setup):
    """From a take-off to a landing (roadmap nodes), every POI waypoint is interior and moves.
    min_gain=0 asks for every move (the paper); the default skips the calls for tiny gains, and
    the sequential sweep with the same rule ends exactly where the waves do."""
    scene, task, roadmap, _, _ = setup
    perception = perceive_roadmap(scene, roadmap, task, OracleJudge(), PCFG, progress=False)
    rt = build_route(scene, roadmap, perception, start=roadmap.nodes[0], end=roadmap.nodes[-1], method="dp")
    calls = {}
    paper = SmoothConfig(min_gain=0.0, batch_steps=0, freeze_refused=False)
    for config in (paper, SmoothConfig(min_gain=0.0, batch_steps=0), SmoothConfig(min_gain=0.0), SmoothConfig()):
        want = _sequential(scene, rt, task, OracleJudge(), roadmap.margin, config)
        counted = OracleJudge()
        sm = smooth_route(scene, rt, task, counted, roadmap.margin, config, PCFG)
        np.testing.assert_allclose(sm.positions, want, atol=1e-12)
        assert sm.calls == counted.usage.calls > 0
        calls[config.min_gain, config.batch_steps, config.freeze_refused] = (counted.usage.calls, counted.usage.rounds,
                                                                             sm.length)
    n1, rounds1, _ = calls[0.0, 0, True]  # one step per round: the paper's line search
    assert calls[0.0, 0, False][:2] == (n1, rounds1)  # nothing refused at every step here: no freeze
    n, rounds, length = calls[0.0, SmoothConfig().batch_steps, True]
    assert rounds < rounds1 and n > n1  # a refused step's smaller ones asked together: fewer rounds, more calls
    assert rounds < n  # POI waypoints of one wave share a round
    n_gain, rounds_gain, length_gain = calls[SmoothConfig().min_gain, SmoothConfig().batch_steps, True]
    assert n_gain < n and rounds_gain <= rounds  # the tiny moves cost calls (and rounds)
    assert length <= length_gain  # ... and bought a (slightly) shorter path


def test_a_waypoint_refused_at_every_step_is_not_asked_again(setup):
    """freeze_refused: with a judge that refuses every move, each POI waypoint's line search is
    asked once (at most 1 + batch_steps calls), however much the connectors around it move; without
    it, every sweep whose connectors moved asks again. Either way no POI waypoint moves."""
    scene, task, roadmap, _, _ = setup
    perception = perceive_roadmap(scene, roadmap, task, OracleJudge(), PCFG, progress=False)
    rt = build_route(scene, roadmap, perception, start=roadmap.nodes[0], end=roadmap.nodes[-1], method="dp")
    n_poi = int(sum(bool(p) for p in rt.pois[1:-1]))
    assert n_poi > 0
    got = {}
    for freeze in (True, False):
        picky = Picky(accept=[])
        cfg = SmoothConfig(simplify=False, min_gain=0.0, freeze_refused=freeze)
        sm = smooth_route(scene, rt, task, picky, roadmap.margin, cfg, PCFG)
        orig = {tuple(p) for p, s in zip(rt.positions, rt.pois) if s}
        assert all(tuple(p) in orig for p, s in zip(sm.positions, sm.pois) if s)
        got[freeze] = sm.calls
    assert got[True] <= n_poi * (1 + SmoothConfig().batch_steps)
    assert got[True] < got[False]  # the connectors moved, and each sweep asked again
