"""Stage II-b: simplification, then VLM-guided smoothing of the waypoint path (paper III-B).

Simplification
    From each kept waypoint jump to the farthest later waypoint reachable by a collision-free
    straight segment without skipping a POI waypoint (roadmap detours become shortcuts).
VLM-guided smoothing
    Repeat sweeps until nothing moves: order interior waypoints by turning angle (most curved
    first); try to move each toward the midpoint of its neighbours, p(alpha) = alpha m +
    (1 - alpha) p with alpha = 1, 1/2, 1/4, 1/8 (stop below alpha_min); a move is kept when both
    new segments and the point are collision-free and, for a POI waypoint, the judge re-confirms
    visibility, saliency and relation from the new point (connectors move without a call).
    Moving toward the neighbours' midpoint never lengthens the path (|a-p|+|p-b| is convex and
    equals its minimum |a-b| at the midpoint), so the length decreases monotonically, and the gain
    grows with alpha: a POI waypoint whose step would gain less than ``SmoothConfig.min_gain`` is
    left where it is without a call (no smaller step could gain more).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import collider
from .perceive import PerceiveConfig, check_pois, check_pois_many
from .route import Route
from .scene import Scene
from .segment import Segmenter
from .task import Task
from .vlm import VLM


@dataclass(frozen=True)
class SmoothConfig:
    simplify: bool = True
    """Replace roadmap detours by straight shortcuts (ablation: off)."""
    smooth: bool = True
    """VLM-guided midpoint smoothing (ablation: off)."""
    alpha_min: float = 1.0 / 8.0
    """Smallest step tried (the paper stops below 1/8)."""
    max_sweeps: int = 30
    """Upper bound on sweeps (each sweep tries every interior waypoint once)."""
    min_move: float = 1e-3
    """Moves shorter than this fraction of the scene diagonal count as no move."""
    min_gain: float = 2e-3
    """A POI waypoint's move is put to the judge only when it shortens the path by at least this
    fraction of the scene diagonal (0.29 m in the 147 m harbour); connectors move for any gain.
    Late sweeps otherwise spend a call and a round of latency per few centimetres (measured:
    harbour request 1, sim:gpt-4o seed 0: 32 smoothing rounds, 0 after the first three sweeps
    gained more than 0.21 m). 0 asks for every move, as the paper does."""
    freeze_refused: bool = True
    """A POI waypoint the judge refused at every step of one sweep's line search is not tried in
    later sweeps: its neighbours' moves shift its midpoint a little, and asking again costs calls
    and a round per sweep for a move the judge has as good as refused (measured: harbour request
    1, sim:qwen2.5-vl-7b seed 0, a stuck waypoint asked in each of 4 sweeps). False: every sweep
    tries it (the paper)."""
    batch_steps: int = 3
    """After a POI waypoint's first refused step, its next this many smaller steps go to the judge
    in one round; the largest accepted wins, the move the one-step-at-a-time line search makes
    (a judge answers the same place the same way), for at most this many calls more and up to
    as many rounds fewer. 0: one step per round (the paper's search)."""


@dataclass(frozen=True, eq=False)
class Smoothed:
    """The piecewise-linear path handed to trajectory optimisation."""

    positions: np.ndarray
    """(w, 3) metres."""
    pois: tuple[tuple[int, ...], ...]
    """Per waypoint, the POI indices it serves."""
    targets: tuple[np.ndarray | None, ...]
    """Per waypoint, the 3-D point the camera should look at for the first POI it serves, else None."""
    calls: int = 0
    """Judge calls made while smoothing."""
    moves: int = 0
    """Accepted moves."""
    sweeps: int = 0
    lengths: tuple[float, ...] = field(default_factory=tuple)
    """Path length after simplification and after each sweep (metres)."""
    poi_targets: dict = field(default_factory=dict)
    """POI index (Task.pois) -> (3,) metres, the point the camera looks at for it, re-confirmed by
    the judge and segmenter wherever smoothing moved its waypoint (None where the segmenter gave
    no 3-D point)."""

    @property
    def is_poi(self) -> np.ndarray:
        return np.array([bool(p) for p in self.pois])

    @property
    def length(self) -> float:
        return path_length(self.positions)


def path_length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0


def turning_angles(p: np.ndarray) -> np.ndarray:
    """(w,) turning angle (radians) at each waypoint; 0 at the ends."""
    out = np.zeros(len(p))
    if len(p) < 3:
        return out
    a = p[1:-1] - p[:-2]
    b = p[2:] - p[1:-1]
    na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.einsum("ij,ij->i", a, b) / (na * nb)
    out[1:-1] = np.arccos(np.clip(np.nan_to_num(c, nan=1.0), -1, 1))
    return out


def simplify(scene: Scene, positions: np.ndarray, is_poi: np.ndarray, margin: float) -> np.ndarray:
    """Indices of the waypoints kept by greedy longest collision-free shortcuts (POIs always kept)."""
    col = collider(scene)
    n = len(positions)
    keep = [0]
    i = 0
    while i < n - 1:
        nxt = i + 1
        limit = n - 1
        pois_after = np.flatnonzero(is_poi[i + 1:]) + i + 1
        if len(pois_after):
            limit = int(pois_after[0])
        cand = np.arange(limit, i + 1, -1)
        if len(cand):
            ok = col.segments_free(np.broadcast_to(positions[i], (len(cand), 3)), positions[cand], margin)
            if ok.any():
                nxt = int(cand[np.flatnonzero(ok)[0]])
        keep.append(nxt)
        i = nxt
    return np.array(keep)


def smooth_route(scene: Scene, route: Route, task: Task, vlm: VLM, margin: float,
                 config: SmoothConfig = SmoothConfig(), perceive_config: PerceiveConfig = PerceiveConfig(),
                 segmenter: Segmenter | None = None, request: str | None = None, progress: bool = False,
                 located=None, evidence=None, answers: dict | None = None, surface=None) -> Smoothed:
    """Simplify, then smooth with the judge as the constraint checker (module docstring).

    located: per POI of the task, the box perception located (Perception.located) or None;
    with ``perceive_config.verify`` a move where a POI's relation cannot hold with respect to
    it is refused without a judge call (see vlmplan.perceive.check_pois). A position already
    checked for the same POIs is not checked again (the answer is remembered). evidence: the
    vlmplan.evidence.EvidenceState of lazy verification ('combined'), or None; with it a POI
    waypoint moves only where its confidence reaches min_confidence, not on one yes. answers: a
    dict of the judge's answers by place shared across smoothings of one plan (each flight the
    flown check rebuilds is smoothed again; a place asked before is not asked again). surface: per
    POI the located box's mask points (Perception.mask_points): a move out of a POI's standoff
    (the task's distance_m, gsd_cm, fill; vlmplan.constraints) is refused without a call.
    """
    col = collider(scene)
    positions = route.positions.copy()
    pois = list(route.pois)
    targets: list[np.ndarray | None] = [None] * len(positions)
    by_poi = {c.poi_index: c for c in route.visits}
    poi_targets = {i: by_poi[i].target for i in by_poi}
    for w, ps in enumerate(pois):
        if ps:
            targets[w] = by_poi[ps[0]].target
    lengths = [path_length(positions)]
    if config.simplify and len(positions) > 2:
        keep = simplify(scene, positions, np.array([bool(p) for p in pois]), margin)
        positions = positions[keep]
        pois = [pois[i] for i in keep]
        targets = [targets[i] for i in keep]
        lengths.append(path_length(positions))
    calls0 = vlm.usage.calls
    memo: dict = {}
    moves, sweeps = 0, 0
    if config.smooth and len(positions) > 2:
        tol = config.min_move * scene.diagonal
        fixed_ends = {0, len(positions) - 1}
        frozen: set[int] = set()  # POI waypoints the judge refused at every step of a line search
        for sweeps in range(1, config.max_sweeps + 1):
            order = [int(w) for w in np.argsort(-turning_angles(positions))
                     if int(w) not in fixed_ends and int(w) not in frozen]
            moved = 0
            for wave in waves(order):
                moved += _move_wave(scene, col, positions, pois, targets, poi_targets, wave, task, vlm, margin,
                                    config, perceive_config, segmenter, request, located, memo, evidence, tol,
                                    answers, surface=surface, frozen=frozen if config.freeze_refused else None)
            moves += moved
            lengths.append(path_length(positions))
            if moved == 0:
                break
    return Smoothed(positions, tuple(pois), tuple(targets), vlm.usage.calls - calls0, moves, sweeps,
                    tuple(lengths), poi_targets)


def waves(order: list[int]) -> list[list[int]]:
    """Split a sweep's waypoint order into waves of pairwise non-adjacent waypoints that keep every
    adjacent pair in its order (a waypoint deferred to a later wave blocks its neighbours too).
    A waypoint's move reads only its neighbours, so moves within a wave commute and the sweep
    ends exactly as the sequential one does; each wave's judge calls go out as one round."""
    out, pending = [], list(order)
    while pending:
        wave, rest, blocked = [], [], set()
        for w in pending:
            if w in blocked:
                rest.append(w)
            else:
                wave.append(w)
            blocked |= {w - 1, w + 1}
        out.append(wave)
        pending = rest
    return out


def _move_wave(scene, col, positions, pois, targets, poi_targets, wave, task, vlm, margin, config, pcfg,
               segmenter, request, located, memo, evidence, tol, answers=None, surface=None, frozen=None) -> int:
    """Try to move every waypoint of ``wave`` toward its neighbours' midpoint (alpha = 1, 1/2, ...
    until one is accepted), the judge calls of a step in one round, and after a waypoint's first
    refused step its next ``config.batch_steps`` steps in one round (the largest accepted wins,
    where the one-step-at-a-time search would have stopped); returns the moves. A waypoint whose
    search ends with the judge having refused it and no move goes into ``frozen`` (if given)."""
    alpha, mids, refused = {}, {}, set()
    for w in wave:
        if turning_angles(positions[w - 1:w + 2])[1] >= 1e-6:
            alpha[w], mids[w] = 1.0, 0.5 * (positions[w - 1] + positions[w + 1])
    moved = 0
    while alpha:
        steps = {}  # waypoint -> [(position, None to ask, or the (ok, targets) known)], largest step first
        for w in list(alpha):
            steps[w], alpha[w] = _next_steps(col, positions, w, mids[w], alpha[w], pois[w], margin, memo, config,
                                             tol, scene.diagonal, 1 + (config.batch_steps if w in refused else 0))
        ask = [(w, k) for w, st in steps.items() for k, (_, known) in enumerate(st) if known is None]
        if ask:
            results = check_pois_many(
                scene, [steps[w][k][0] for w, k in ask], [[task.pois[i] for i in pois[w]] for w, _ in ask], vlm,
                segmenter, pcfg, request,
                [[located[i] if located is not None and i < len(located) else None for i in pois[w]] for w, _ in ask],
                evidence, [list(pois[w]) for w, _ in ask], answers,
                [[surface[i] if surface is not None and i < len(surface) else None for i in pois[w]] for w, _ in ask])
            for (w, k), (ok, tgts) in zip(ask, results):
                out = (True, dict(zip(pois[w], tgts))) if ok else (False, None)
                memo[(np.asarray(steps[w][k][0], float).round(9).tobytes(), tuple(pois[w]))] = out
                steps[w][k] = (steps[w][k][0], out)
        for w, st in steps.items():
            hit = next(((new, known) for new, known in st if known[0]), None)
            if hit is not None:
                _accept(positions, pois, targets, poi_targets, w, hit[0], hit[1][1])
                moved += 1
                del alpha[w]
                continue
            if st:
                refused.add(w)
            if alpha[w] < config.alpha_min:
                del alpha[w]
                if frozen is not None and w in refused:
                    frozen.add(w)
    return moved


def _next_steps(col, positions, w, mid, alpha, serves, margin, memo, config, tol, diagonal, limit):
    """Waypoint w's next line-search steps from ``alpha`` down: a list of (position, known), known
    being (ok, targets) where no call is needed (a collision, a connector, a remembered answer)
    and None where the judge must be asked (at most ``limit`` of those), ending at the first step
    known to be accepted; and the alpha to go on from (0 when the search is over)."""
    out, need = [], 0
    while alpha >= config.alpha_min:
        new = alpha * mid + (1 - alpha) * positions[w]
        if np.linalg.norm(new - positions[w]) < tol:
            return out, 0.0
        ok, found = _local_check(col, positions, w, new, serves, margin, memo)
        if ok is None and _gain(positions, w, new) < config.min_gain * diagonal:
            return out, 0.0  # not worth a call; smaller steps gain less still
        alpha /= 2
        if ok is None:
            out.append((new, None))
            need += 1
            if need >= limit:
                return out, alpha
        elif ok:
            out.append((new, (True, found)))
            return out, 0.0
    return out, alpha


def _gain(positions, w, new) -> float:
    """Metres the path shortens by when waypoint w moves to ``new``."""
    a, p, b = positions[w - 1], positions[w], positions[w + 1]
    return float(np.linalg.norm(a - p) + np.linalg.norm(p - b) - np.linalg.norm(a - new) - np.linalg.norm(new - b))


def _accept(positions, pois, targets, poi_targets, w, new, found) -> None:
    positions[w] = new
    if pois[w]:
        targets[w] = found[pois[w][0]]
        poi_targets.update(found)


def _local_check(col, positions, w, new, serves, margin, memo):
    """What a move can be told without the judge: (False, None) if a new segment collides,
    (True, {}) for a connector, a remembered answer for a POI waypoint, else (None, None)."""
    a, b = positions[w - 1], positions[w + 1]
    if not col.segments_free(np.stack([a, new]), np.stack([new, b]), margin).all():
        return False, None
    if not serves:
        return True, {}
    key = (np.asarray(new, float).round(9).tobytes(), tuple(serves))
    return memo[key] if key in memo else (None, None)
