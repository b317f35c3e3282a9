"""Stage I and II-a together: the judge verifies only the candidates the route would use.

The paper's indicator is a conjunction: a node is a candidate for POI i iff the judge says the
POI is visible and its relation holds, *and* the segmenter finds it salient (> 0.5) in some
view. The segmenter works on images alone (``ground-truth``, ``groundedsam``), so it runs first
on every node: the nodes where it finds a POI salient are that POI's **prospects**, a superset
of its candidates. Then, instead of asking the judge about every prospect:

1. route over the prospects that are not yet rejected (the same GTSP and solver as always);
2. ask the judge about every visited prospect not yet verified (one call per node, for all the
   POIs it is a prospect of; concurrently up to the judge's ``concurrency``); a 'no' rejects it.
   An 'in front' POI already turned down r times also has its next r prospects judged in the
   same round (``PerceiveConfig.speculate`` caps the round): n rejections then take about sqrt(2n) rounds
   instead of n, for at most about sqrt(2n) calls more than asking one at a time; the extra
   answers only add knowledge;
3. once a POI has judge-confirmed views, its located box (vlmplan.locate) rejects, without a
   call, the prospects where its relation cannot hold (``locate.relation_possible``); for 'in
   front', the judge's answers so far also bound where the object's front can be
   (vlmplan.front_belief), and prospects no possible front puts in front are not asked;
4. repeat until every visit of the route is a verified candidate.

With ``evidence='single'`` (one yes accepts, one no rejects for good) and a judge whose answers
are consistent (the oracle), the final route is optimal over the prospects and uses only verified
candidates, so it is an optimal route over the candidates the eager pass (every node judged)
would have found: the same length, for a fraction of the calls (beyond the dynamic program's
reach, 14 POIs, the route solver is LNS and "optimal" holds within the gap it reports;
vlmplan.route). A fallible judge breaks that claim (the passes ask different nodes and get
different mistakes), and nothing here promises it then.

With ``evidence='combined'`` (the default) no answer decides alone: every round recomputes each
prospect's confidence from all the evidence so far (vlmplan.evidence: its own answer, the
answers nearby as correlated evidence, saliency, and the located box's geometry or the front
belief), a visit must be a viewpoint the judge said yes to with confidence at least
``min_confidence``, and what an early box or answer ruled out comes back when the evidence
changes. A POI whose judge said yes somewhere but never confidently, once it has had
``evidence_budget`` answers, goes ahead with its most confident viewpoint, marked
low-confidence (plan.json, the warnings); one with accepted viewpoints stops asking then. A POI
left without prospects gets refinement nodes as in :func:`vlmplan.perceive.refine` (around its
located box, for 'in front' aimed at the fronts its answers leave possible, else near where the
segmenter saw it); an 'in front' POI the judge keeps turning down gets such aimed nodes before
it runs out of prospects (:meth:`LazyVerifier._aim_at_fronts`). After Stage III the flown
camera's answers come back through :meth:`LazyVerifier.add_flown` (vlmplan.flown_check): a 'no'
is evidence against the node that served the visit and vetoes it, and :meth:`LazyVerifier.run`
routes again.
The ``vlm-box`` segmenter needs the judge's boxes, so it cannot run first: :func:`perceive_and_route`
then falls back to the eager pass. Uses no annotations beyond the judge's and segmenter's answers.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from .constraints import has_standoff, standoff_filter, standoff_ok, surface_bounds_m
from .errors import NoCandidates
from .evidence import (EvidenceConfig, EvidenceState, JudgeReliability, PoiEvidence, answer_log_odds, confidence,
                       geometry_log_odds, judge_reliability, prior_log_odds, saliency_log_odds)
from .front_belief import FrontBelief
from .geometry import flight_region
from .locate import PointPool, mask_points, mask_target, relation_possible, relation_viewpoints
from .perceive import Candidate, Perception, PerceiveConfig, perceive_roadmap, refine
from .prm import Roadmap, extend_roadmap, refinement_samples
from .render import six_views
from .route import Route, build_route
from .scene import Scene
from .segment import Segmenter, best_view, default_segmenter_spec, make_segmenter
from .task import Task
from .vlm import VLM, Judgement, JudgeQuery


CLOSE_AFTER = 3
"""'combined': a POI with accepted viewpoints stops asking about cheaper prospects after this many
times ``PerceiveConfig.evidence_budget`` answers (a bound on what an unlucky judge can spend; the
oracle's lazy search rarely reaches it, so its routes stay those of the 'single' policy); one whose
answers are all 'no' after as many stops asking too and goes ahead with its most confident
viewpoint, marked low-confidence (a segmenter that sees it at every node, a judge that never does:
perhaps it is not in the scene, and the warning says so)."""


SPECULATE_AFTER = 3
"""'combined': a POI other than 'in front' asked this many times without an accepted viewpoint
(``PerceiveConfig.evidence_budget`` times with one) has its next prospects judged in the same
round as the route's visit (:meth:`_Book.speculative`)."""


FRONT_AIM_AFTER = 3
"""'combined', 'in front': aim new viewpoints at the possible fronts after this many more noes
(LazyVerifier._aim_at_fronts)."""
FRONT_AIM_ROUNDS = 3
"""... at most this many times per POI."""
FRONT_AIM_NODES = 6
"""... this many new viewpoints each time."""


@dataclass(frozen=True, eq=False)
class _Prospect:
    node: int
    view: int
    saliency: float
    centroid: np.ndarray | None
    target: np.ndarray | None
    points: np.ndarray
    keyframe: np.ndarray | None


STANDOFF_MIN_VIEWS = 3
"""Judge-confirmed views before a box whose standoff no point of the flight region can keep is
trusted (:meth:`_Book.out_of_range`)."""


class _Book:
    """Everything known per node and POI while verifying lazily."""

    def __init__(self, scene: Scene, task: Task, segmenter: Segmenter, config: PerceiveConfig, seed: int):
        self.scene, self.task, self.segmenter, self.config = scene, task, segmenter, config
        k = len(task.pois)
        self.prospects: list[dict[int, _Prospect]] = [{} for _ in range(k)]
        self.verified: list[dict[int, Candidate]] = [{} for _ in range(k)]
        self.rejected: list[set[int]] = [set() for _ in range(k)]
        self.visible = np.zeros((0, k), bool)
        self.rel = np.zeros((0, k), bool)
        self.sal = np.zeros((0, k))
        self.asked = np.zeros((0, k), bool)
        self.pool = PointPool(k, seed=seed)
        self.confirmed = [0] * k
        self.judged_no = [0] * k
        self.fronts = [FrontBelief(votes=config.front_votes) if p.relation == "in_front" and config.front_votes > 0
                       else None for p in task.pois]
        self.faces = np.zeros(scene.n_faces, bool)
        self.stage_calls: list[int] = []
        self.nodes = np.zeros((0, 3))
        self.combined = config.evidence == "combined"
        """The evidence model decides (vlmplan.evidence); else one answer does ('single')."""
        self.evidence = [PoiEvidence(p.relation) for p in task.pois]
        self.reliability: JudgeReliability | None = None
        """The judge's error rates (set by perceive_and_route for 'combined')."""
        self.model = EvidenceConfig()
        self.length_m = 1.0
        """Correlation length of answers in space, metres (EvidenceConfig.correlation_length_frac
        of the roadmap spacing)."""
        self.asks = [0] * k
        """Judge answers per POI (the evidence budget)."""
        self.closed: set[int] = set()
        """POIs with accepted viewpoints and CLOSE_AFTER x the budget spent: no more prospects are asked."""
        self.low_confidence: set[int] = set()
        """POIs that went ahead with their most confident viewpoint once the budget ran out
        (settled: its candidate is marked low-confidence unless a flown 'yes' lifted it)."""
        self.conf: list[dict[int, float]] = [{} for _ in range(k)]
        """Per POI, node -> confidence, as of the last :meth:`weigh`."""
        self.judgements: dict[tuple[int, int], Judgement] = {}
        """(node, POI) -> the judge's answer there."""
        self.glimpses = PointPool(k, seed=seed)
        """Per POI without prospects, the mask points of views where the segmenter found it below
        the saliency threshold: a rough place to draw refinement viewpoints around (never used to
        prune; a small object seen only from afar, e.g. a goal net or a car from 40 m)."""
        self.aimed = [0] * k
        """Times new viewpoints were aimed at each 'in front' POI's possible fronts."""
        self.bonus = [0] * k
        """Evidence budget added per POI by the flown camera's 'no's (LazyVerifier.add_flown)."""

    def segment_nodes(self, roadmap: Roadmap) -> None:
        """Render and segment the nodes not seen yet; record the prospects."""
        first, n, k = len(self.sal), roadmap.n, len(self.task.pois)
        for name in ("visible", "rel", "asked"):
            setattr(self, name, np.concatenate([getattr(self, name), np.zeros((n - first, k), bool)]))
        self.sal = np.concatenate([self.sal, np.zeros((n - first, k))])
        self.nodes = roadmap.nodes.copy()
        thr = self.config.saliency_threshold
        for i in range(first, n):
            views = six_views(self.scene, roadmap.nodes[i], self.config.render_size)
            for v in views:
                self.faces[v.face_id[v.face_id >= 0]] = True
            for j, p in enumerate(self.task.pois):
                vi, seg = best_view(self.segmenter, views, p.name, self.scene, None)
                self.sal[i, j] = seg.saliency
                if 0.0 < seg.saliency <= thr and not self.prospects[j]:  # a glimpse: where to look closer
                    self.glimpses.add(j, mask_points(views[vi], seg, max_points=200))
                if seg.saliency > thr:
                    self.prospects[j][i] = _Prospect(
                        i, vi, float(seg.saliency), seg.centroid, mask_target(views[vi], seg),
                        mask_points(views[vi], seg, max_points=500),
                        views[vi].rgb.copy() if self.config.keep_keyframes else None)

    def located(self, j: int):
        return self.pool.boxes()[j] if self.confirmed[j] >= self.config.verify_min_views else None

    def out_of_range(self, j: int, nodes) -> set[int]:
        """Those of ``nodes`` outside POI j's standoff (vlmplan.constraints) for the box its
        judge-confirmed views locate now (a hard limit of the user's, revised as the box is), from
        the first confirmed view on. Until ``STANDOFF_MIN_VIEWS`` views confirm it, enough for the
        robust fit to vote out a mask of another object (vlmplan.locate.locate_robust), a box whose
        standoff no point of the flight region can keep is not trusted (one view's mask may be
        another object's: the sim segmenter grounds the wrong one at a stated rate, and
        city_block's water tank located 40 m above its roof, out of the altitude band, which ruled
        out every true viewpoint); empty without a standoff or a confirmed view."""
        p = self.task.pois[j]
        nodes = list(nodes)
        if not nodes or not has_standoff(p) or not self.confirmed[j]:
            return set()
        box = self.pool.boxes()[j]
        if box is None:
            return set()
        if self.confirmed[j] < STANDOFF_MIN_VIEWS and not self._standoff_reachable(j, box):
            return set()
        ok = self._standoff_ok(j, nodes, box)
        return {i for i, keep in zip(nodes, ok) if not keep}

    def _standoff_reachable(self, j: int, box) -> bool:
        """Can any point of the flight region be within POI j's upper standoff of ``box``?"""
        _, hi = surface_bounds_m(self.task.pois[j], self.config.sensor)
        if not np.isfinite(hi):
            return True
        region = flight_region(self.scene)
        b_lo, b_hi = np.asarray(box.bounds, float)
        gap = np.maximum(0.0, np.maximum(b_lo - region[1], region[0] - b_hi))
        return float(np.linalg.norm(gap)) <= hi

    def _standoff_ok(self, j: int, nodes: list[int], box) -> np.ndarray:
        """(len(nodes),) bool: within POI j's standoff measured on the mask points of its confirmed
        views, or on the node's own mask (a prospect's view shows the surface near it: a side of a
        large object no confirmed view saw, such as monastery's main gate from the front, would
        else stay out of reach, never asked about, its points never added)."""
        p, sensor = self.task.pois[j], self.config.sensor
        ok = standoff_ok(self.nodes[nodes], box, p, sensor, self.pool.points[j])
        for k in np.flatnonzero(~ok):
            pr = self.prospects[j].get(nodes[k])
            if pr is not None and len(pr.points):
                ok[k] = standoff_ok(self.nodes[nodes[k]], box, p, sensor, pr.points)[0]
        return ok

    def in_range(self, j: int, nodes) -> list[int]:
        """``nodes`` within POI j's standoff, or all of them when none is (the plan then goes
        ahead and the standoff check on the flown pose says so)."""
        nodes = list(nodes)
        far = self.out_of_range(j, nodes)
        return [i for i in nodes if i not in far] or nodes

    def prune(self) -> None:
        """The verifier: drop prospects where the relation cannot hold for the located box
        ('single': for good); 'combined': :meth:`weigh` instead."""
        if self.combined:
            self.weigh()
            return
        if not self.config.verify:
            return
        for j, p in enumerate(self.task.pois):
            box = self.located(j)
            open_ = [i for i in self.prospects[j] if i not in self.verified[j] and i not in self.rejected[j]]
            if box is None or not open_:
                continue
            ok = relation_possible(self.nodes[open_], box, p.relation, self.config.verify_slack)
            if self.fronts[j] is not None:
                ok &= self.fronts[j].possible(self.nodes[open_], box)
            self.rejected[j].update(i for i, keep in zip(open_, ok) if not keep)

    def weigh(self) -> None:
        """'combined': every prospect's confidence from all the evidence so far (vlmplan.evidence),
        and from it, afresh each round, which prospects are accepted (asked, said yes, at
        ``min_confidence``, and not turned down by the flown-camera check), which are out for this
        round (asked and short of it, or not asked and with log-odds below the prior's by more
        than ``geometry_llr``: worse than a located box that says no, i.e. ruled out by geometry or
        by 'no's nearby) and which stay open to ask."""
        cfg, model = self.config, self.model
        floor = prior_log_odds(model) - model.geometry_llr  # below: worse than the located box saying no
        for j, p in enumerate(self.task.pois):
            if j in self.low_confidence:
                continue  # the budget is spent: the plan goes ahead with the viewpoint chosen then
            nodes = np.array(sorted(self.prospects[j]), int)
            if not len(nodes):
                continue
            own, near = answer_log_odds(nodes, self.nodes, self.evidence[j], self.reliability, self.length_m, model)
            box = self.located(j) if cfg.verify else None
            geo = geometry_log_odds(self.nodes[nodes], p.relation, box, cfg.verify_slack, self.fronts[j], model)
            sal = saliency_log_odds(self.sal[nodes, j], cfg.saliency_threshold, model)
            total = prior_log_odds(model) + own + near + geo + sal
            conf = confidence(total)
            self.conf[j] = {int(n): float(c) for n, c in zip(nodes, conf)}
            answers = self.evidence[j].answers
            flown = self.evidence[j].flown  # a viewpoint whose flown picture the judge turned down: not again
            accepted = {int(n) for n, c in zip(nodes, conf)
                        if answers.get(int(n)) and c >= cfg.min_confidence and flown.get(int(n)) is not False}
            out = {int(n) for n, t in zip(nodes, total) if (int(n) in answers and int(n) not in accepted)
                   or (int(n) not in answers and t < floor)}
            self.verified[j] = {i: self._candidate(j, i, self.conf[j][i]) for i in sorted(accepted)}
            self.rejected[j] = out

    def reweigh_settled(self, j: int) -> None:
        """A settled POI (its budget spent) keeps its viewpoint; its confidence is recomputed from
        the evidence now (a flown 'yes' may lift it to ``min_confidence``)."""
        (best,) = self.verified[j]
        self.low_confidence.discard(j)
        self.weigh()
        conf = self.conf[j].get(best)
        self.low_confidence.add(j)
        low = conf is None or conf < self.config.min_confidence
        self.verified[j] = {best: self._candidate(j, best, conf, low=low)}
        self.rejected[j] = set(self.prospects[j]) - {best}

    def _candidate(self, j: int, i: int, conf: float | None, low: bool = False) -> Candidate:
        pr, p = self.prospects[j][i], self.task.pois[j]
        jd = self.judgements.get((i, j)) or Judgement(p.name, True, True, "prospect, not yet verified")
        return Candidate(p.name, j, i, self.nodes[i].copy(), pr.view, pr.saliency, pr.centroid, pr.target, jd,
                         pr.keyframe, conf, low)

    def settle(self, j: int) -> bool:
        """'combined', once POI j's evidence budget is spent with nothing at ``min_confidence``:
        go ahead with its most confident asked viewpoint (one the flown-camera check has not turned
        down, where there is one), marked low-confidence. False when the judge was never asked
        about it (nothing to go ahead with)."""
        asked = [i for i in self.evidence[j].answers if i in self.prospects[j]]
        if not asked:
            return False
        asked = self.in_range(j, asked)
        flown = self.evidence[j].flown
        best = max(asked, key=lambda i: (flown.get(i) is not False, self.conf[j].get(i, 0.0),
                                         bool(self.evidence[j].answers[i]), -i))
        self.low_confidence.add(j)
        self.verified[j] = {best: self._candidate(j, best, self.conf[j].get(best), low=True)}
        self.rejected[j] = set(self.prospects[j]) - {best}
        return True

    def open_candidates(self, j: int) -> list[Candidate]:
        """Verified candidates and unrejected prospects of POI j, in node order."""
        if j in self.low_confidence or j in self.closed:  # the budget is spent
            keep = self.in_range(j, self.verified[j])
            return [self.verified[j][i] for i in keep]
        out = []
        p = self.task.pois[j]
        far = self.out_of_range(j, self.prospects[j])  # outside the user's standoff: never a candidate
        for i in sorted(self.prospects[j]):
            if i in self.rejected[j] or i in far:
                continue
            if i in self.verified[j]:
                out.append(self.verified[j][i])
                continue
            pr = self.prospects[j][i]
            out.append(Candidate(p.name, j, i, self.nodes[i].copy(), pr.view, pr.saliency, pr.centroid, pr.target,
                                 Judgement(p.name, True, True, "prospect, not yet verified"), pr.keyframe))
        return out

    def speculative(self, route: Route, planned: int) -> list[int]:
        """Extra nodes for this round (PerceiveConfig.speculate): for each POI the route visits at
        an unverified prospect and the judge has rejected r times, its next r open prospects, best
        first, until the round holds ``speculate`` nodes. Best: the highest chance of a yes (for
        'in front' the front belief's, vlmplan.front_belief; else the evidence model's confidence
        as of the last weighing), then the smallest straight-line detour |prev - x| + |x - next|
        around the route's visit. 'In front' POIs from their first 'no'. The others ('combined'
        only) once the judge has been asked ``SPECULATE_AFTER`` times without an accepted
        viewpoint, or ``evidence_budget`` times with one and the route still at a cheaper
        prospect, r then being its answers beyond that: elsewhere a 'no' is rare and the next answer
        usually prunes more (the located box grows) than a guess would find (measured, 'single':
        stadium 1, 8 calls in 8 rounds one at a time, 32 calls in 7 rounds guessing), but a POI
        the judge keeps turning down (an object the segmenter grounds at nodes that do not show
        it) or keeps saying yes to short of confident (a box fitted to bled masks that the yeses
        do not agree with) would take a round per answer until its budget is spent (city_block 1,
        sim:gpt-4o seed 0: the red car 'over', 14 noes in 14 rounds; bridge 0, sim:qwen2.5-vl-7b
        seed 0: the bridge 'over', four yeses in four rounds, then fifteen cheaper prospects in
        fifteen rounds once one was accepted). A
        POI's extras stop at its budget (where it has a yes, it settles there) or at its answer
        cap (CLOSE_AFTER x the budget, where it has only noes). The round is shared out by rank:
        every POI's best extra, then every POI's second, ...; within a rank the POIs without an
        accepted viewpoint go first."""
        budget = self.config.speculate - planned
        if budget <= 0:
            return []
        where = {j: w for w, serves in enumerate(route.pois) for j in serves}
        pos = route.positions
        want: list[tuple] = []  # (rank, has an accepted viewpoint, -chance, detour, node)
        for c in route.visits:
            j = c.poi_index
            front = self.task.pois[j].relation == "in_front"
            extra = 0 if c.node in self.verified[j] else self._extras(j)
            if extra <= 0:
                continue
            w = where[j]
            prev, nxt = pos[max(w - 1, 0)], pos[min(w + 1, len(pos) - 1)]
            far = self.out_of_range(j, self.prospects[j])
            open_ = [i for i in self.prospects[j] if i != c.node and i not in self.verified[j]
                     and i not in self.rejected[j] and i not in far]
            if not open_:
                continue
            x = self.nodes[open_]
            detour = np.linalg.norm(x - prev, axis=1) + np.linalg.norm(x - nxt, axis=1)
            box = self.located(j)
            if front:
                chance = self.fronts[j].chance(x, box) if self.fronts[j] is not None and box is not None \
                    else np.zeros(len(open_))
            else:
                chance = np.array([self.conf[j].get(i, 0.0) for i in open_])
            best = np.lexsort((detour, -chance))[:extra]
            want += [(k, bool(self.verified[j]), -float(chance[b]), float(detour[b]), open_[b])
                     for k, b in enumerate(best)]
        out: list[int] = []
        for *_, i in sorted(want):  # each POI's best first, those without an accepted viewpoint first
            if i not in out and len(out) < budget:
                out.append(i)
        return out

    def _extras(self, j: int) -> int:
        """How many prospects POI j has judged this round beside the route's visit (speculative)."""
        if self.task.pois[j].relation == "in_front":
            extra = self.judged_no[j]
        else:
            after = self.config.evidence_budget if self.verified[j] else SPECULATE_AFTER
            if not self.combined or self.asks[j] < after:
                return 0
            extra = self.asks[j] - after + 1
        if not self.combined:
            return extra
        budget = self.config.evidence_budget + self.bonus[j]
        said_yes = any(self.evidence[j].answers.values())
        cap = CLOSE_AFTER * self.config.evidence_budget + self.bonus[j]
        stop = budget if said_yes and not self.verified[j] else cap  # a yes settles at the budget
        return min(extra, stop - self.asks[j] - 1)

    def verify(self, vlm: VLM, nodes: list[int], request: str | None, progress=None) -> None:
        """One judge call per node for every POI it is an open prospect of."""
        ask = {i: [j for j in range(len(self.task.pois)) if i in self.prospects[j]
                   and j not in self.low_confidence and j not in self.closed
                   and i not in self.verified[j] and i not in self.rejected[j]] for i in nodes}
        ask = {i: js for i, js in ask.items() if js}
        if not ask:
            return
        order = sorted(ask)
        views = [six_views(self.scene, self.nodes[i], self.config.render_size) for i in order]
        queries = [JudgeQuery(tuple(v), tuple(self.task.pois[j] for j in ask[i]), request, tuple(self.nodes[i]))
                   for i, v in zip(order, views)]
        answers = vlm.judge_many(queries, scene=self.scene if vlm.needs_scene else None, mode=self.config.mode,
                                 progress=progress)
        for i, judgements in zip(order, answers):
            for j, jd in zip(ask[i], judgements):
                self.asked[i, j] = True
                self.visible[i, j], self.rel[i, j] = jd.visible, jd.relation_ok
                pr = self.prospects[j][i]
                self.judgements[i, j] = jd
                self.asks[j] += 1
                if jd.visible:
                    self.pool.add(j, pr.points)
                    self.confirmed[j] += 1
                    if self.fronts[j] is not None:
                        self.fronts[j].observe(self.nodes[i], jd.relation_ok)
                if self.combined:  # weighed with everything else at the next round (weigh)
                    self.evidence[j].add(i, jd.yes)
                    if not jd.yes:
                        self.judged_no[j] += 1
                    continue
                if jd.yes:  # the prospect is salient, so this is the paper's indicator
                    self.verified[j][i] = Candidate(self.task.pois[j].name, j, i, self.nodes[i].copy(), pr.view,
                                                    pr.saliency, pr.centroid, pr.target, jd, pr.keyframe)
                else:
                    self.rejected[j].add(i)
                    self.judged_no[j] += 1

    def state(self) -> EvidenceState | None:
        """'combined': what was learnt, for judging smoothing's moves (vlmplan.evidence)."""
        if not self.combined or self.reliability is None:
            return None
        keys = [np.array(sorted(e.answers), int) for e in self.evidence]
        return EvidenceState(self.reliability, self.model, self.length_m, self.config.min_confidence,
                             self.config.verify_slack, self.config.saliency_threshold,
                             tuple(p.relation for p in self.task.pois),
                             tuple(self.nodes[k] if len(k) else np.zeros((0, 3)) for k in keys),
                             tuple(np.array([self.evidence[j].answers[int(i)] for i in k], bool)
                                   for j, k in enumerate(keys)),
                             tuple(self.located(j) for j in range(len(self.task.pois))), tuple(self.fronts))

    def perception(self, calls: int, seconds: float, final: bool) -> Perception:
        cands = tuple(tuple(self.verified[j][i] for i in sorted(self.in_range(j, self.verified[j]))) if final
                      else tuple(self.open_candidates(j)) for j in range(len(self.task.pois)))
        return Perception(self.task, cands, self.visible.copy(), self.rel.copy(), self.sal.copy(), calls, seconds,
                          self.config.mode, {"asked": self.asked.copy(), "lazy": True,
                                             "prospects": [len(p) for p in self.prospects],
                                             "stage_calls": list(self.stage_calls),
                                             "evidence": self.config.evidence,
                                             "judge_rates": None if self.reliability is None
                                             else self.reliability.to_dict(),
                                             "low_confidence": sorted(
                                                 j for j in self.low_confidence
                                                 if any(c.low_confidence for c in self.verified[j].values())),
                                             "answers_per_poi": list(self.asks)},
                          self.pool.boxes(), tuple(self.pool.points), self.faces.copy())


def _refine_nodes(scene: Scene, roadmap: Roadmap, book: _Book, missing: list[int], r: int, rng,
                  max_new: int = 40) -> np.ndarray:
    """New viewpoints for POIs without open prospects (as vlmplan.perceive.refine draws them):
    where the relation can hold for the located box, or, for a POI the segmenter never found
    salient, for the box of its glimpses (masks below the threshold); else near where it was
    glimpsed at all."""
    per_poi = max(4, max_new // len(missing))
    new, hint = [], np.zeros(roadmap.n, bool)
    for j in missing:
        box = book.pool.boxes()[j] if book.confirmed[j] else None
        if box is None and not book.prospects[j]:  # never salient: around where it was glimpsed
            box = book.glimpses.boxes()[j]
        if box is not None:
            front = book.fronts[j]
            sides = front.likely_fronts(box) if front is not None else None
            p = book.task.pois[j]
            new.append(relation_viewpoints(scene, roadmap, box, p.relation, per_poi, rng, sides=sides,
                                           within=standoff_filter(p, box, book.config.sensor,
                                                                  book.pool.points[j])))
        else:
            hint |= book.sal[:, j] > 0
    if hint.any():
        new.append(refinement_samples(scene, roadmap, roadmap.nodes[hint], roadmap.spacing,
                                      roadmap.spacing / (2 ** (r + 1)), max_new, rng))
    return np.concatenate(new) if new else np.zeros((0, 3))


def perceive_and_route(scene: Scene, roadmap: Roadmap, task: Task, vlm: VLM, config: PerceiveConfig = PerceiveConfig(),
                       segmenter: Segmenter | None = None, request: str | None = None, refine_rounds: int = 3,
                       start=None, end=None, method: str = "auto", seed: int = 0, distinct_viewpoints: bool = False,
                       progress: bool = False, max_rounds: int = 200) -> tuple[Roadmap, Perception, Route]:
    """Stage I with lazy verification, then the route (module docstring).

    Returns the (possibly refined) roadmap, the Perception (its candidates: the verified ones)
    and the Route over them. Falls back to the eager :func:`perceive` + :func:`refine` +
    :func:`build_route` for a segmenter that needs the judge's answers (vlm-box) or with
    ``config.gate`` off. :class:`LazyVerifier` is the same, resumable (the flown-camera check
    adds its answers and routes again).
    """
    segmenter = make_segmenter(segmenter if segmenter is not None else default_segmenter_spec(vlm.spec))
    route_kw = dict(start=start, end=end, method=method, seed=seed, distinct_viewpoints=distinct_viewpoints)
    if not lazy_applies(config, segmenter):
        perception = perceive_roadmap(scene, roadmap, task, vlm, config, segmenter, request=request, progress=progress,
                              require_all=False)
        if refine_rounds > 0:
            roadmap, perception = refine(scene, roadmap, perception, vlm, config, refine_rounds, segmenter=segmenter,
                                         request=request, progress=progress, seed=seed)
        for p, cs in zip(task.pois, perception.candidates):
            if not cs:
                raise NoCandidates(p.name, p.relation, roadmap.n)
        perception = weigh_eager(perception, roadmap, vlm, config)
        return roadmap, perception, build_route(scene, roadmap, perception, **route_kw)
    return LazyVerifier(scene, roadmap, task, vlm, config, segmenter, request, refine_rounds,
                        **route_kw).run(max_rounds)


def weigh_eager(perception: Perception, roadmap: Roadmap, vlm: VLM, config: PerceiveConfig) -> Perception:
    """The evidence model for the eager pass (every gated node judged, ``lazy=False``, and the
    ``vlm-box`` segmenter's fallback): each candidate's confidence from its own answer, every
    answer nearby, its saliency and the located box's geometry (the front belief, built from the
    same answers, for 'in front'), as lazy verification weighs them. A candidate stays one only at
    ``min_confidence``; a POI none of whose candidates reaches it keeps its most confident one,
    marked low-confidence. Under 'single' the perception is returned as it is (one answer decides)."""
    if config.evidence != "combined":
        return perception
    reliability = judge_reliability(getattr(vlm, "backend_id", vlm.spec), config.judge_rates)
    model = EvidenceConfig()
    length = model.correlation_length_frac * roadmap.spacing
    asked = perception.extra.get("asked")
    asked = np.ones_like(perception.visible) if asked is None else np.asarray(asked, bool)
    yes = perception.visible & perception.relation_ok
    out, low = [], []
    for j, (p, cands) in enumerate(zip(perception.task.pois, perception.candidates)):
        if not cands:
            out.append(())
            continue
        ev = PoiEvidence(p.relation)
        for i in np.flatnonzero(asked[:, j]):
            ev.add(int(i), bool(yes[i, j]))
        box = perception.located[j] if perception.located and config.verify else None
        front = None
        if p.relation == "in_front" and config.front_votes > 0 and box is not None:
            front = FrontBelief(votes=config.front_votes)
            for i in np.flatnonzero(asked[:, j] & perception.visible[:, j]):
                front.observe(roadmap.nodes[i], bool(yes[i, j]))
        nodes = np.array([c.node for c in cands], int)
        own, near = answer_log_odds(nodes, roadmap.nodes, ev, reliability, length, model)
        geo = geometry_log_odds(roadmap.nodes[nodes], p.relation, box, config.verify_slack, front, model)
        sal = saliency_log_odds(np.array([c.saliency for c in cands]), config.saliency_threshold, model)
        conf = confidence(prior_log_odds(model) + own + near + geo + sal)
        keep = tuple(dataclasses.replace(c, confidence=float(x)) for c, x in zip(cands, conf)
                     if x >= config.min_confidence)
        if not keep:
            b = int(np.argmax(conf))
            keep = (dataclasses.replace(cands[b], confidence=float(conf[b]), low_confidence=True),)
            low.append(j)
        out.append(keep)
    extra = {**perception.extra, "evidence": "combined", "judge_rates": reliability.to_dict(), "low_confidence": low}
    return dataclasses.replace(perception, candidates=tuple(out), extra=extra)


def lazy_applies(config: PerceiveConfig, segmenter: Segmenter) -> bool:
    """Lazy verification needs the segmenter first (``gate``) and one that works on images alone."""
    return bool(config.gate and not getattr(segmenter, "needs_judgement", False))


class LazyVerifier:
    """Lazy verification (module docstring) as an object that can go on: :meth:`run` verifies
    until every visit of the route is accepted and returns (roadmap, perception, route);
    :meth:`add_flown` adds the judge's answer about the flown camera's picture of a visit
    (vlmplan.flown_check), and the next :meth:`run` routes again from all the evidence."""

    def __init__(self, scene: Scene, roadmap: Roadmap, task: Task, vlm: VLM, config: PerceiveConfig,
                 segmenter: Segmenter, request: str | None = None, refine_rounds: int = 3, *, start=None, end=None,
                 method: str = "auto", seed: int = 0, distinct_viewpoints: bool = False):
        self.scene, self.roadmap, self.task, self.vlm, self.config = scene, roadmap, task, vlm, config
        self.request, self.refine_rounds = request, refine_rounds
        self.route_kw = dict(start=start, end=end, method=method, seed=seed, distinct_viewpoints=distinct_viewpoints)
        self.rng = np.random.default_rng(seed)
        self.seconds = 0.0
        t0 = time.perf_counter()
        book = self.book = _Book(scene, task, segmenter, config, roadmap.config.seed)
        if book.combined:
            book.reliability = judge_reliability(getattr(vlm, "backend_id", vlm.spec), config.judge_rates)
            book.length_m = book.model.correlation_length_frac * roadmap.spacing
        book.segment_nodes(roadmap)
        self.refined = [0] * len(task.pois)
        """Refinement rounds spent on each POI."""
        self.n0 = roadmap.n
        self.seconds += time.perf_counter() - t0

    def add_flown(self, j: int, node: int, yes: bool) -> bool:
        """The judge's answer about the flown camera's picture of POI j's visit, served from roadmap
        node ``node``: evidence about that viewpoint ('combined'). A 'no' also reopens the POI (a
        low-confidence or closed POI searches again, with half an evidence budget more). False
        under 'single', where answers do not add up (nothing changes)."""
        book = self.book
        if not book.combined:
            return False
        book.evidence[j].add_flown(node, yes)
        if not yes:
            self.reopen([j])
        elif j in book.low_confidence and node in book.verified[j]:
            book.reweigh_settled(j)  # the same viewpoint, now perhaps confident
        return True

    def reopen(self, pois) -> bool:
        """POIs to search again: a low-confidence or closed one asks on, with half an evidence
        budget more. False under 'single' or without a POI (nothing changes)."""
        book = self.book
        if not book.combined or not len(pois):
            return False
        for j in pois:
            book.low_confidence.discard(j)
            book.closed.discard(j)
            book.bonus[j] += max(1, self.config.evidence_budget // 2)
        return True

    def said_yes(self, j: int, node: int) -> bool:
        """Did the judge say yes to POI j at roadmap node ``node`` (its answer about the node's
        views; 'single': a verified candidate)?"""
        if self.book.combined:
            return bool(self.book.evidence[j].answers.get(node))
        return node in self.book.verified[j]

    def _aim_at_fronts(self) -> bool:
        """'In front' POIs the judge keeps turning down (``FRONT_AIM_AFTER`` more noes, no accepted
        viewpoint yet, at most ``FRONT_AIM_ROUNDS`` times): new viewpoints in the 45-degree cones
        of the fronts the answers leave possible (vlmplan.front_belief), close to the located box,
        where a yes is likeliest; the route's prospects are often all on the wrong side of a small
        object. True when nodes were added (segmented and weighed before the next route)."""
        book = self.book
        if not book.combined:
            return False
        new = []
        for j, p in enumerate(self.task.pois):
            front, box = book.fronts[j], book.located(j)
            if (front is None or box is None or book.verified[j] or j in book.low_confidence or j in book.closed
                    or book.aimed[j] >= FRONT_AIM_ROUNDS or book.judged_no[j] < FRONT_AIM_AFTER * (book.aimed[j] + 1)):
                continue
            sides = front.likely_fronts(box)
            if sides is None:
                continue
            book.aimed[j] += 1
            new.append(relation_viewpoints(self.scene, self.roadmap, box, "in_front", FRONT_AIM_NODES, self.rng,
                                           sides=sides,
                                           within=standoff_filter(p, box, book.config.sensor, book.pool.points[j])))
        pts = np.concatenate(new) if new else np.zeros((0, 3))
        if not len(pts):
            return False
        n = self.roadmap.n
        self.roadmap, _ = extend_roadmap(self.scene, self.roadmap, pts)
        if self.roadmap.n == n:
            return False
        book.segment_nodes(self.roadmap)
        book.prune()
        return True

    def run(self, max_rounds: int = 200) -> tuple[Roadmap, Perception, Route]:
        t0 = time.perf_counter()
        book, config, task, vlm, scene = self.book, self.config, self.task, self.vlm, self.scene
        for _ in range(max_rounds):
            book.prune()
            if book.combined:  # a POI whose budget is spent: its accepted viewpoints, else its most confident one
                for j in range(len(task.pois)):
                    if j in book.low_confidence or j in book.closed:
                        continue
                    budget, cap = (config.evidence_budget + book.bonus[j],
                                   CLOSE_AFTER * config.evidence_budget + book.bonus[j])
                    if book.verified[j] and book.asks[j] >= cap:
                        book.closed.add(j)  # confident viewpoints, and still cheaper ones asked: enough
                    elif (not book.verified[j] and book.asks[j] >= budget
                          and any(book.evidence[j].answers.values())):  # a yes short of confident: go ahead
                        book.settle(j)  # (only noes so far: keep searching, as refinement allows)
                    elif not book.verified[j] and book.asks[j] >= cap:  # only noes, many:
                        book.settle(j)  # stop asking (a segmenter that sees it everywhere), go ahead marked
            if self._aim_at_fronts():
                continue
            missing = [j for j in range(len(task.pois)) if not book.open_candidates(j)]
            if missing:
                spent = [j for j in missing if self.refined[j] >= self.refine_rounds]
                if book.combined:
                    spent = [j for j in spent if not book.settle(j)]
                if spent:
                    p = task.pois[spent[0]]
                    raise NoCandidates(p.name, p.relation, self.roadmap.n)
                missing = [j for j in missing if j not in book.low_confidence]
                if not missing:
                    continue
                pts = _refine_nodes(scene, self.roadmap, book, missing, max(self.refined[j] for j in missing),
                                    self.rng)
                for j in missing:
                    self.refined[j] += 1
                if len(pts):
                    self.roadmap, _ = extend_roadmap(scene, self.roadmap, pts)
                    book.segment_nodes(self.roadmap)
                continue
            route = build_route(scene, self.roadmap, book.perception(sum(book.stage_calls), 0.0, final=False),
                                **self.route_kw)
            todo = sorted({c.node for c in route.visits if c.node not in book.verified[c.poi_index]})
            if not todo:
                break
            todo = sorted(set(todo) | set(book.speculative(route, len(todo))))
            before = vlm.usage.calls
            book.verify(vlm, todo, self.request)
            book.stage_calls.append(vlm.usage.calls - before)
        else:  # pragma: no cover - every round verifies or rejects at least one prospect
            raise RuntimeError("lazy verification did not settle")
        self.seconds += time.perf_counter() - t0
        perception = book.perception(sum(book.stage_calls), self.seconds, final=True)  # its own calls only
        perception.extra["refined_nodes"] = int(self.roadmap.n - self.n0)
        perception.extra["evidence_state"] = book.state()
        return self.roadmap, perception, build_route(scene, self.roadmap, perception, **self.route_kw)
