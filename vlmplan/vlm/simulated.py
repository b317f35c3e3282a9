"""Simulated judges ``sim:<model>``: the oracle plus structured errors calibrated to paper Table I.

A simulated judge is **not a model**: it answers from the scene's annotations like the oracle,
then makes mistakes that behave like a model's rather than like coin flips:

* **the same question always gets the same answer**, and **nearby viewpoints mostly agree**. Per
  (seed, model, object, question) there is a smooth random field ``u(x)`` in (0, 1) over the
  world position ``x``: random Fourier features of an RBF kernel,
  ``g(x) = sqrt(2/D) sum_j cos(w_j . x + b_j)``, ``w_j ~ N(0, I / l**2)``, ``b_j ~ U[0, 2 pi)``,
  mapped through the normal CDF, ``u = Phi(g)``; ``g(x)`` is close to N(0, 1) at every ``x``, so
  ``u`` is uniform marginally. The length scale ``l`` is ``length_scale_frac`` of the object's
  inspection range (vlmplan.relations.inspect_range, about 7.7 bounding radii), so it grows
  with the object. The question is the relation asked, or "visible". The object is the one the
  POI name resolves to, so an alias gets the same answers as the canonical name.
* **errors concentrate on hard viewpoints**. The relation answer is flipped where
  ``u(x) < p(x)``, ``p(x) = min(k[model][relation] * h(x), max_error)``, with the difficulty
  ``h = w_base + w_size * size + w_occlusion * occlusion + w_boundary * boundary``:

  - ``size = min(min_subtended_deg / theta, 2)``, ``theta`` the angle (degrees) the object's
    bounding sphere subtends at ``x`` (small = far = hard; 1 at the edge of the inspection range);
  - ``occlusion = 1 - f``, ``f`` the fraction of the object's unoccluded projection that the six
    views show (its pixels in the object-id buffers over the pixels its box would cover, so a
    sparse object, a truss or a flag, counts as partly occluded);
  - ``boundary = exp(-|s(x)| / (boundary_width_frac * r))``, ``s`` the signed distance (metres)
    to the relation's decision boundary (:func:`relation_margin`: the top face and the footprint
    edge for over, the box faces for inside and around, the 45-degree cone and the front face
    for in_front, and the inspection range for all), ``r`` the bounding radius.

* **another picture, another question**: asked about one photo from the flown camera
  (vlmplan.flown_check) instead of the six views, the judge draws its errors from fields of their
  own (the question's key gains ``|photo``), with the same difficulty: a real model looking at
  a different picture of the same place errs where the place is hard, not in the same way.
* **visibility errors too**: a visible object is missed where
  ``u_vis(x) < min(miss_scale * e * h_vis(x), max_error)``, ``h_vis = w_base + w_size * size +
  w_occlusion * occlusion`` (small, far and occluded objects are missed more often), ``e`` the
  model's mean Table I error; an invisible one is hallucinated where ``u_vis(x) <
  hallucination_scale * e`` (five times that when a few of its pixels show, below the oracle's
  visibility threshold): rare.

**Calibration.** ``k[model][relation]`` (:data:`ERROR_SCALE`) is set so that the win rate on the
Table I protocol (vlmplan.eval.protocol, vlmplan.eval.judges) over the built-in scenes equals the
paper's Table I: since ``u`` is uniform, the expected error on a protocol is the mean of ``p``
over its items, and ``k`` solves ``mean over scenes of mean p = 1 - rate``. The constants and the
rates they produce are printed by ``python -m vlmplan.experiments.calibrate_sim`` (see there).
'arbitrary' (no Table I column) uses the mean of the model's four scales on the range boundary.
``sim:p=q`` is flat: every relation answer is wrong with probability ``1 - q`` everywhere (still
a coherent field), a visible object is missed with ``(1 - q) * flat_miss_frac``, an invisible one
hallucinated with ``(1 - q) * hallucination_scale``.

Numbers measured with a simulated judge are the oracle's plus these errors; never a real
model's: label them with the spec (``sim:gpt-4o``), as plan.json does.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from ..errors import UnknownBackend
from ..truth import apparent_size_deg, visible_pixels
from ..relations import Box, RelationConfig, inspect_range, relation_margin
from ..task import POI
from .base import Judgement
from .oracle import OracleConfig, OracleJudge

# Paper Table I: win rate (%) for over, inside, in front, around.
TABLE_I: dict[str, dict[str, float]] = {
    "gpt-4o": {"over": 96.21, "inside": 91.07, "in_front": 92.36, "around": 94.58},
    "gpt-4o+sft": {"over": 97.84, "inside": 93.52, "in_front": 94.91, "around": 96.13},
    "gpt-4o-mini": {"over": 91.12, "inside": 87.03, "in_front": 89.42, "around": 92.87},
    "gpt-4o-mini+sft": {"over": 93.67, "inside": 89.94, "in_front": 91.76, "around": 94.25},
    "qwen2.5-vl-7b": {"over": 83.74, "inside": 78.66, "in_front": 80.12, "around": 84.91},
    "qwen2.5-vl-7b+sft": {"over": 88.45, "inside": 84.12, "in_front": 85.73, "around": 89.06},
}
TABLE_RELATIONS = ("over", "inside", "in_front", "around")

# Relation error scales k[model][relation], fitted and checked by
#
#     python -m vlmplan.experiments.calibrate_sim          (its defaults: all 8 built-in scenes,
#                                                         protocol seeds 0-2, judge seeds 0-19,
#                                                         n_samples=35, render size 256)
#
# with the SimConfig defaults. The win rates (%) they produce, averaged over scenes: target /
# mean over the 3 x 20 (protocol seed, judge seed) runs (sd of one run) / the default seeds' run
# (protocol seed 0, judge seed 0):
#
#   model              over                 inside               in_front             around
#   gpt-4o             96.21 96.3(1.5) 95.7 91.07 91.9(2.6) 94.3 92.36 92.3(1.6) 92.9 94.58 94.7(1.3) 95.7
#   gpt-4o+sft         97.84 98.2(0.9) 98.9 93.52 92.0(2.9) 91.1 94.91 94.9(1.2) 95.0 96.13 96.2(1.2) 97.5
#   gpt-4o-mini        91.12 91.4(2.2) 93.2 87.03 88.1(3.7) 89.3 89.42 89.5(1.6) 88.6 92.87 92.6(1.9) 95.7
#   gpt-4o-mini+sft    93.67 93.6(2.0) 92.5 89.94 90.2(3.7) 92.9 91.76 91.4(1.8) 94.3 94.25 94.3(1.3) 96.8
#   qwen2.5-vl-7b      83.74 83.7(3.1) 81.8 78.66 77.3(5.6) 74.6 80.12 80.2(2.6) 81.1 84.91 84.7(2.3) 80.7
#   qwen2.5-vl-7b+sft  88.45 88.5(2.6) 84.3 84.12 84.2(4.0) 76.4 85.73 85.9(2.3) 81.8 89.06 89.0(2.1) 86.8
#   p=0.9              90.00 90.8(1.9) 94.3 90.00 90.0(2.7) 93.2 90.00 90.5(2.1) 95.4 90.00 89.6(2.0) 91.4
#
# One run of 35 samplings per scene spreads by the sd shown (most for inside, where a scene has
# one or two objects a vehicle fits in and their errors are coherent); the mean over runs is
# within 2 points of Table I everywhere.
ERROR_SCALE: dict[str, dict[str, float]] = {
    "gpt-4o": {"over": 0.02843, "inside": 0.06072, "in_front": 0.08893, "around": 0.04721},
    "gpt-4o+sft": {"over": 0.0162, "inside": 0.04406, "in_front": 0.05925, "around": 0.03371},
    "gpt-4o-mini": {"over": 0.06661, "inside": 0.08819, "in_front": 0.1232, "around": 0.06211},
    "gpt-4o-mini+sft": {"over": 0.04749, "inside": 0.0684, "in_front": 0.09592, "around": 0.05009},
    "qwen2.5-vl-7b": {"over": 0.122, "inside": 0.1451, "in_front": 0.2314, "around": 0.1315},
    "qwen2.5-vl-7b+sft": {"over": 0.08664, "inside": 0.108, "in_front": 0.1661, "around": 0.0953},
}


@dataclass(frozen=True)
class SimConfig:
    """The shape of a simulated judge's errors (the scale per model and relation is calibrated)."""

    length_scale_frac: float = 0.07
    """Length scale of the error field as a fraction of the object's inspection range."""
    n_features: int = 128
    """Random Fourier features per field (more = closer to a Gaussian process)."""
    w_base: float = 0.2
    """Difficulty every viewpoint has."""
    w_size: float = 0.4
    """Weight of the apparent-size term (min_subtended / theta, capped at 2)."""
    w_occlusion: float = 0.6
    """Weight of the occlusion term (1 - visible fraction of the object's projection)."""
    w_boundary: float = 1.5
    """Weight of the closeness to the relation's decision boundary."""
    boundary_width_frac: float = 0.25
    """Closeness decays over this fraction of the object's bounding radius (metres / metres)."""
    max_error: float = 0.9
    """Cap on any error probability."""
    miss_scale: float = 1.0
    """Missed visibility: probability = miss_scale * (model's mean error) * h_vis, capped."""
    hallucination_scale: float = 0.1
    """Hallucinated visibility: probability = hallucination_scale * (model's mean error)."""
    flat_miss_frac: float = 0.5
    """sim:p=q: a visible object is missed with probability (1 - q) * flat_miss_frac."""


@dataclass(frozen=True)
class SimProbabilities:
    """The error probabilities a simulated judge uses at one viewpoint for one POI."""

    relation: float
    """Probability that the relation answer is flipped."""
    miss: float
    """Probability that a visible object is reported invisible."""
    hallucinate: float
    """Probability that an invisible object is reported visible."""
    difficulty: float
    """The relation difficulty h (before the model's scale)."""


class SmoothField:
    """u(x) in (0, 1), uniform marginally, smooth over ``length_scale`` metres; seeded by ``key``."""

    def __init__(self, key: str, length_scale: float, n_features: int = 128):
        seed = int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little")
        rng = np.random.default_rng(seed)
        self.length_scale = float(length_scale)
        self.omega = rng.standard_normal((n_features, 3)) / max(self.length_scale, 1e-9)
        """(D, 3) 1/metres: frequencies of the features."""
        self.phase = rng.uniform(0.0, 2.0 * np.pi, n_features)
        """(D,) radians."""

    def gaussian(self, points: np.ndarray) -> np.ndarray:
        """(n,) g(x), approximately N(0, 1) at each point (n, 3), metres."""
        p = np.atleast_2d(np.asarray(points, float))
        return np.sqrt(2.0 / len(self.phase)) * np.cos(p @ self.omega.T + self.phase).sum(axis=1)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(n,) u(x) = Phi(g(x)) in (0, 1)."""
        return ndtr(self.gaussian(points))


def unoccluded_pixels(points: np.ndarray, box, view_hw: tuple[int, int], n_views: int = 6) -> np.ndarray:
    """(n,) pixels the box would cover in the six 90-degree views from each point (n, 3) with
    nothing in front of it: its solid angle (projected area / distance squared, at most the
    bounding sphere's cap; the whole sphere from inside) times the views' pixels per steradian."""
    b = Box.of(box)
    p = np.atleast_2d(np.asarray(points, float))
    v = b.center - p
    d = np.maximum(np.linalg.norm(v, axis=1), 1e-9)
    u = np.abs(v / d[:, None])
    sx, sy, sz = b.size
    area = u[:, 0] * sy * sz + u[:, 1] * sx * sz + u[:, 2] * sx * sy
    half = np.arcsin(np.clip(b.radius / d, 0.0, 1.0))
    cap = 2.0 * np.pi * (1.0 - np.cos(half))
    omega = np.minimum(area / d**2, cap)
    inside = np.all((p >= b.bounds[0]) & (p <= b.bounds[1]), axis=1)
    omega = np.where(inside, 4.0 * np.pi, omega)
    return omega * n_views * view_hw[0] * view_hw[1] / (4.0 * np.pi)


def difficulty_features(points: np.ndarray, box, relation: str, pixels: np.ndarray, view_hw: tuple[int, int],
                        sim: SimConfig = SimConfig(), cfg: RelationConfig = RelationConfig()) -> dict[str, np.ndarray]:
    """The difficulty terms at each viewpoint (n, 3) given the object's total pixels (n,) in
    its six views of ``view_hw`` pixels: {"size", "occlusion", "boundary"}, each (n,)."""
    b = Box.of(box)
    p = np.atleast_2d(np.asarray(points, float))
    size = np.minimum(cfg.min_subtended_deg / np.maximum(apparent_size_deg(p, b), 1e-9), 2.0)
    frac = np.clip(np.asarray(pixels, float) / np.maximum(unoccluded_pixels(p, b, view_hw), 1e-9), 0.0, 1.0)
    margin = relation_margin(p, b, relation, cfg)
    boundary = np.exp(-np.abs(margin) / (sim.boundary_width_frac * max(b.radius, 1e-9)))
    return {"size": size, "occlusion": 1.0 - frac, "boundary": boundary}


def relation_difficulty(features: dict[str, np.ndarray], sim: SimConfig = SimConfig()) -> np.ndarray:
    """(n,) h = w_base + w_size size + w_occlusion occlusion + w_boundary boundary."""
    return (sim.w_base + sim.w_size * features["size"] + sim.w_occlusion * features["occlusion"]
            + sim.w_boundary * features["boundary"])


def visibility_difficulty(features: dict[str, np.ndarray], sim: SimConfig = SimConfig()) -> np.ndarray:
    """(n,) h_vis = w_base + w_size size + w_occlusion occlusion."""
    return sim.w_base + sim.w_size * features["size"] + sim.w_occlusion * features["occlusion"]


class SimulatedJudge(OracleJudge):
    """The oracle with structured, calibrated errors (see the module docstring)."""

    def __init__(self, model: str, seed: int = 0, config: OracleConfig = OracleConfig(), scene=None,
                 sim: SimConfig = SimConfig(), scales: dict[str, float] | None = None):
        super().__init__(config, scene)
        self.rates = sim_rates(model)
        """Target win rates in [0, 1] per relation (Table I, or the flat p)."""
        self.model = model.strip().lower()
        self.seed = int(seed)
        self.sim = sim
        self.flat = self.model.startswith("p=")
        """sim:p=q: the same error probability everywhere."""
        self.scales = dict(scales) if scales is not None else error_scales(self.model)
        """Relation error scale k per relation (calibrated: ERROR_SCALE)."""
        self.mean_error = float(np.mean([1.0 - self.rates[r] for r in TABLE_RELATIONS]))
        """The model's mean Table I error (scales its visibility errors)."""
        self.spec = f"sim:{self.model}"
        self._fields: dict[tuple[str, str], SmoothField] = {}

    def field(self, obj, question: str) -> SmoothField:
        """The error field of (seed, model, object, question) (cached)."""
        key = (obj.name, question)
        if key not in self._fields:
            scale = self.sim.length_scale_frac * inspect_range(obj, self.config.relations)
            self._fields[key] = SmoothField(f"{self.seed}|{self.model}|{obj.name}|{question}", scale,
                                            self.sim.n_features)
        return self._fields[key]

    def probabilities(self, obj, relation: str, position, pixels: int, view_hw: tuple[int, int],
                      max_pixels: int | None = None) -> SimProbabilities:
        """Error probabilities for object ``obj`` and ``relation`` at ``position`` (3,) metres,
        where its six views of ``view_hw`` show ``pixels`` of it in all and ``max_pixels`` in
        the best one (default ``pixels``)."""
        cfg = self.config.relations
        feats = difficulty_features(np.asarray(position, float)[None], obj, relation, np.array([pixels]),
                                    view_hw, self.sim, cfg)
        h = float(relation_difficulty(feats, self.sim)[0])
        best = pixels if max_pixels is None else max_pixels
        partial = 0 < best < self.config.min_pixels_frac * view_hw[0] * view_hw[1]
        if self.flat:
            q = 1.0 - self.rates[relation]
            return SimProbabilities(q, q * self.sim.flat_miss_frac, q * self.sim.hallucination_scale, h)
        cap = self.sim.max_error
        k = self.scales[relation] if relation in self.scales else float(np.mean(list(self.scales.values())))
        h_vis = float(visibility_difficulty(feats, self.sim)[0])
        miss = min(self.sim.miss_scale * self.mean_error * h_vis, cap)
        halluc = min(self.sim.hallucination_scale * self.mean_error * (5.0 if partial else 1.0), cap)
        return SimProbabilities(min(k * h, cap), miss, halluc, h)

    def answer(self, obj, relation: str, position, pixels_per_view, view_hw: tuple[int, int],
               truth: Judgement, photo: bool = False) -> Judgement:
        """``truth`` (the oracle's Judgement) with this judge's errors at ``position``. ``photo``:
        the question is about one photo from the flown camera, not the six views: another
        picture, so its own error fields (the same difficulty)."""
        pix = np.asarray(pixels_per_view, int)
        pr = self.probabilities(obj, relation, position, int(pix.sum()), view_hw, int(pix.max()))
        x = np.asarray(position, float)[None]
        kind = "|photo" if photo else ""
        wrong_rel = bool(self.field(obj, relation + kind)(x)[0] < pr.relation)
        u_vis = float(self.field(obj, "visible" + kind)(x)[0])
        wrong_vis = u_vis < (pr.miss if truth.visible else pr.hallucinate)
        notes = [n for n, w in (("relation", wrong_rel), ("visibility", wrong_vis)) if w]
        visible = truth.visible != wrong_vis
        best = truth.best_view if visible and truth.visible else (int(np.argmax(pix)) if visible else None)
        return Judgement(truth.poi, visible, truth.relation_ok != wrong_rel,
                         truth.reason + (f" [wrong {', '.join(notes)}]" if notes else ""), f"({self.spec})", best)

    def truth(self, views, poi: POI, scene) -> Judgement:
        j = super().truth(views, poi, scene)
        obj = scene.object(poi.name)
        return self.answer(obj, poi.relation, views[0].camera.position, visible_pixels(views, obj.index),
                           views[0].object_id.shape, j, photo=len(views) == 1)


def error_scales(model: str) -> dict[str, float]:
    """The calibrated relation error scales of ``model`` (flat models: 1.0, unused)."""
    m = model.strip().lower()
    if m.startswith("p="):
        return {r: 1.0 for r in TABLE_RELATIONS}
    sim_rates(m)  # the error for an unknown model
    return dict(ERROR_SCALE[m])


def sim_rates(model: str) -> dict[str, float]:
    """Win rates in [0, 1] per relation for 'gpt-4o', ..., or 'p=0.9' (a flat rate); 'arbitrary'
    gets the mean of the four."""
    m = model.strip().lower()
    if m.startswith("p="):
        try:
            p = float(m[2:])
        except ValueError:
            p = -1.0
        if not 0.0 <= p <= 1.0:
            raise UnknownBackend(f"sim:{model}", ["sim:p=<rate in [0, 1]>"])
        return {r: p for r in (*TABLE_RELATIONS, "arbitrary")}
    if m not in TABLE_I:
        raise UnknownBackend(f"sim:{model}", [f"sim:{k}" for k in TABLE_I] + ["sim:p=0.9"])
    rates = {k: v / 100.0 for k, v in TABLE_I[m].items()}
    rates["arbitrary"] = float(np.mean(list(rates.values())))
    return rates
