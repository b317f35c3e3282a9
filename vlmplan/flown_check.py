"""The check from the camera that will fly: after Stage III, ask the judge once per POI about the
picture the flown camera will take at its visit.

Stage I judges six axis-aligned views from a roadmap node; the flight then smooths the route,
optimises a trajectory through it and aims one camera of a narrower field of view at each POI
(vlmplan.orient). What the inspection gets is that one picture, from the flown pose. So once the
trajectory and the camera schedule exist, each POI's keyframe is rendered from the flown position
and direction at its visit time (``PlanConfig.keyframe_size``, ``keyframe_fov_deg``: the camera
the metrics grade) and the judge is asked about it once, as a single photo
(vlmplan.vlm.prompts.PHOTO_SYSTEM), in the POI's relation. As for a candidate (the paper's
indicator), the keyframe passes when the judge says yes *and* the plan's segmenter finds the POI
salient in it (saliency > 0.5): a POI the segmenter does not find there fails without a call (a
far or mostly cropped object that a judge might still call visible).

The answer is evidence, not a verdict (vlmplan.evidence: another picture of the same viewpoint, an
independent answer with the judge's rates). A 'no' lowers the confidence of the node that served
the visit; lazy verification (vlmplan.verify.LazyVerifier) then routes again, asking more where
it must, and the flight is rebuilt; at most ``PlanConfig.flown_replans`` times. A replanned flight
is checked again, except a POI whose visit passed, is served from the same node and is flown
within 2% of a roadmap spacing of the checked pose (``pipeline.SAME_VISIT_FRAC``: its picture is
the same, and asking again would count one answer twice). A POI whose latest check still says no is reported (plan.json
``flown_check``, a warning), never hidden.

With the oracle the check is ground truth at the flown pose; with a real judge it is one more
answer that may be wrong. Uses no annotations beyond the judge's answers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .metrics import keyframe_camera
from .render import View, render_many
from .scene import Scene
from .segment import SALIENCY_THRESHOLD, Segmenter
from .task import POI
from .vlm import VLM, Judgement, JudgeQuery


@dataclass(frozen=True)
class FlownAnswer:
    """The judge's answer about one POI's flown keyframe."""

    poi: str
    round: int
    """0 for the first plan's check, r after the r-th replan."""
    node: int | None
    """The roadmap node whose candidate served the visit (None for a plan without one)."""
    position: tuple[float, float, float]
    """The flown camera position at the visit, metres."""
    saliency: float
    """The segmenter's saliency of the POI in the keyframe."""
    visible: bool
    """The judge's answer (False, not asked, where the segmenter found the POI not salient)."""
    relation_ok: bool
    asked: bool = True
    """Whether the judge was asked (the segmenter found the POI salient in the keyframe)."""
    reason: str = ""
    threshold: float = 0.5
    """The saliency a keyframe needs (the paper's indicator)."""

    @property
    def yes(self) -> bool:
        """The paper's indicator on the flown keyframe: the judge says visible and the relation
        holds, and the segmenter finds the POI salient there."""
        return self.visible and self.relation_ok and self.saliency > self.threshold

    def to_dict(self) -> dict:
        return {"poi": self.poi, "round": self.round, "node": self.node,
                "position": [round(float(x), 4) for x in self.position], "saliency": round(float(self.saliency), 4),
                "asked": self.asked, "visible": self.visible, "relation_ok": self.relation_ok, "yes": self.yes,
                "reason": self.reason[:200]}


def flown_views(scene: Scene, positions: np.ndarray, directions: np.ndarray, size: tuple[int, int] = (512, 384),
                fov_y_deg: float = 50.0) -> list[View]:
    """One keyframe per visit: the camera at ``positions`` (k, 3) metres looking along ``directions``
    (k, 3), ``size`` (width, height) pixels, ``fov_y_deg`` vertical field of view."""
    cams = [keyframe_camera(p, d, size, fov_y_deg) for p, d in zip(np.asarray(positions, float),
                                                                    np.asarray(directions, float))]
    return render_many(scene, cams, names=["camera"] * len(cams)) if cams else []


AIM_SPREAD_DEG = 5.0
"""Aims closer than this in angle are the same aim (no keyframe is rendered to choose)."""


def choose_aims(scene: Scene, segmenter: Segmenter | None, pois: Sequence[POI], positions: np.ndarray,
                aims: Sequence[Sequence[np.ndarray]], size: tuple[int, int] = (512, 384),
                fov_y_deg: float = 50.0) -> list[int]:
    """Per POI (positions (k, 3) metres: where the camera will be), the index into its ``aims``
    (candidate target points, the first the default) whose flown keyframe the plan's segmenter
    finds it most salient in. The camera aims at a POI's located box, and a box fitted to masks
    that bled onto the river, or grounded the other pier, points the one flown picture away from
    the POI (bridge: the east pier at saliency 0.0 from 55 m, three replans over, every one aimed
    at the same wrong box); the judged view's own mask is the other aim. Rendering costs a
    keyframe per aim, no judge call. Without a segmenter, or where the aims agree within
    ``AIM_SPREAD_DEG``, the default. Ties keep the default."""
    out = []
    for p, x, cand in zip(pois, np.asarray(positions, float).reshape(-1, 3), aims):
        cand = [np.asarray(a, float) for a in cand if a is not None and np.linalg.norm(np.asarray(a, float) - x) > 1e-6]
        if segmenter is None or len(cand) < 2:
            out.append(0)
            continue
        d = np.stack([(a - x) / np.linalg.norm(a - x) for a in cand])
        if np.degrees(np.arccos(np.clip(d @ d[0], -1.0, 1.0))).max() < AIM_SPREAD_DEG:
            out.append(0)
            continue
        views = flown_views(scene, np.repeat(x[None], len(cand), axis=0), d, size, fov_y_deg)
        sal = [float(segmenter.segment(v, p.name, scene, None, 0).saliency) for v in views]
        out.append(int(np.argmax(sal)) if max(sal) > sal[0] else 0)
    return out


def check_flown(scene: Scene, pois: Sequence[POI], vlm: VLM, positions: np.ndarray, directions: np.ndarray,
                size: tuple[int, int] = (512, 384), fov_y_deg: float = 50.0, request: str | None = None,
                segmenter: Segmenter | None = None,
                threshold: float = SALIENCY_THRESHOLD) -> list[tuple[float, Judgement | None]]:
    """Per POI of ``pois`` (in order; positions and directions (k, 3) each): the segmenter's
    saliency of it in its flown keyframe and the judge's answer about that keyframe, asked only
    where the saliency exceeds ``threshold`` (elsewhere None: the paper's indicator fails without
    a call). One call per POI asked (each has its own picture), concurrently where the backend
    allows. Without a segmenter every POI is asked and its saliency is taken as 1."""
    if not len(pois):
        return []
    views = flown_views(scene, positions, directions, size, fov_y_deg)
    sal = [1.0 if segmenter is None else float(segmenter.segment(v, p.name, scene, None, 0).saliency)
           for p, v in zip(pois, views)]
    ask = [k for k, s in enumerate(sal) if s > threshold]
    queries = [JudgeQuery((views[k],), (pois[k],), request, tuple(float(x) for x in np.asarray(positions[k], float)))
               for k in ask]
    answers = vlm.judge_many(queries, scene=scene if vlm.needs_scene else None, mode="per_poi") if queries else []
    got = {k: a[0] for k, a in zip(ask, answers)}
    return [(sal[k], got.get(k)) for k in range(len(pois))]


def flown_warnings(answers: list[FlownAnswer]) -> list[str]:
    """One line per POI whose latest flown check said no."""
    last: dict[str, FlownAnswer] = {}
    for a in answers:
        last[a.poi] = a
    return [f"flown check: the camera's picture at {a.poi!r}'s visit "
            + (f"does not show it clearly (saliency {a.saliency:.2f})" if not a.asked else
               f"does not show it {'in its relation' if a.visible else 'at all'}, says the judge")
            + f", after {a.round} replan(s); check that visit"
            for a in last.values() if not a.yes]
