"""Ground-truth judges: the oracle, and simulated VLMs with paper Table I's error rates.

The oracle is honest ground truth, not a stub: a POI is visible when its object covers at least
``min_pixels_frac`` of some view's object-id buffer, and the relation is decided from the
object's annotated box by the paper's definitions (vlmplan.relations). It cannot judge
``in_front`` for an object without an annotated front: that is a one-line error before any work. Its ``extract`` is the rule-based parser of
vlmplan.vlm.rules grounded on the scene's object names and aliases.

``sim:<model>`` flips the oracle's relation answer with probability 1 - (win rate) per relation
(for 'arbitrary', the visibility answer with the mean rate), seeded by the viewpoint and POI so
the same question always gets the same answer.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import UnknownBackend, VlmError
from ..relations import Box, RelationConfig, relation_defined, relation_holds
from ..task import POI, Task
from .base import VLM
from .rules import parse_request
from .types import Judgement, JudgeMode

# Paper Table I: win rate (%) for over, inside, in front, around.
TABLE_I: dict[str, dict[str, float]] = {
    "gpt-4o": {"over": 96.21, "inside": 91.07, "in_front": 92.36, "around": 94.58},
    "gpt-4o+sft": {"over": 97.84, "inside": 93.52, "in_front": 94.91, "around": 96.13},
    "gpt-4o-mini": {"over": 91.12, "inside": 87.03, "in_front": 89.42, "around": 92.87},
    "gpt-4o-mini+sft": {"over": 93.67, "inside": 89.94, "in_front": 91.76, "around": 94.25},
    "qwen2.5-vl-7b": {"over": 83.74, "inside": 78.66, "in_front": 80.12, "around": 84.91},
    "qwen2.5-vl-7b+sft": {"over": 88.45, "inside": 84.12, "in_front": 85.73, "around": 89.06},
}


@dataclass(frozen=True)
class OracleConfig:
    min_pixels_frac: float = 0.002
    """A POI is visible if its object covers at least this fraction of some view."""
    relations: RelationConfig = RelationConfig()
    """Geometry of the relations (the paper's definitions; see vlmplan.relations)."""


class OracleJudge(VLM):
    """Ground truth from the scene (see the module docstring)."""

    spec = "oracle"
    needs_scene = True
    concurrency = 1

    def __init__(self, config: OracleConfig = OracleConfig(), scene=None):
        super().__init__()
        self.config = config
        self.scene = scene

    def _scene(self, scene):
        scene = scene if scene is not None else self.scene
        if scene is None:
            raise VlmError(f"the {self.spec} judge answers from the scene's annotations; pass scene=")
        if not scene.objects:
            raise VlmError(f"scene {scene.name!r} has no annotated objects; the {self.spec} judge and "
                           "the ground-truth metrics need them (add a sidecar, or use a real VLM)")
        return scene

    def extract(self, text: str, scene_hint: Sequence[str] | None = None, scene=None) -> Task:
        scene = scene if scene is not None else self.scene
        if scene is not None and scene.objects:
            vocab = [(n, o.name) for o in scene.objects for n in o.names]
        else:
            vocab = [(n, n) for n in (scene_hint or ())]
        self.usage.add(calls=1)
        return parse_request(text, vocab)

    def check_task(self, task: Task, scene=None) -> None:
        """A one-line error, before any work, for a POI this judge cannot answer: an object the
        scene does not annotate, or in_front of an object without an annotated front."""
        scene = self._scene(scene)
        for p in task.pois:
            obj = scene.object(p.name)
            if not relation_defined(Box.of(obj), p.relation):
                raise VlmError(f"the {self.spec} judge cannot decide in_front for {obj.name!r}: the scene "
                               "annotates no front for it (add 'front' to its sidecar entry, or use a real VLM)")

    def truth(self, views, poi: POI, scene) -> Judgement:
        obj = scene.object(poi.name)
        h, w = views[0].object_id.shape
        areas = [int((v.object_id == obj.index).sum()) for v in views]
        visible = max(areas) >= self.config.min_pixels_frac * h * w
        pos = views[0].camera.position
        box = Box.of(obj)
        if not relation_defined(box, poi.relation):
            raise VlmError(f"the {self.spec} judge cannot decide in_front for {obj.name!r}: the scene "
                           "annotates no front for it (add 'front' to its sidecar entry, or use a real VLM)")
        rel = bool(relation_holds(pos[None], box, poi.relation, self.config.relations)[0])
        best = int(np.argmax(areas)) if visible else None
        reason = f"{obj.name}: {max(areas)} px in view {best}; {poi.relation} {'holds' if rel else 'fails'}"
        return Judgement(poi.name, bool(visible), rel, reason, raw="(oracle)", best_view=best)

    def judge(self, views, pois: Sequence[POI], request: str | None = None, scene=None,
              mode: JudgeMode = "batched") -> list[Judgement]:
        scene = self._scene(scene)
        out = [self.truth(views, p, scene) for p in pois]
        self.usage.add(calls=1 if mode == "batched" else len(pois), images=len(views))
        return out


class SimulatedJudge(OracleJudge):
    """The oracle with answers flipped at per-relation error rates (paper Table I)."""

    def __init__(self, model: str, seed: int = 0, config: OracleConfig = OracleConfig(), scene=None):
        super().__init__(config, scene)
        self.rates = sim_rates(model)
        self.model = model
        self.seed = int(seed)
        self.spec = f"sim:{model}"

    def _flip(self, position, poi: POI, rate: float) -> bool:
        key = f"{self.spec}|{self.seed}|{np.round(np.asarray(position, float), 4).tolist()}|{poi.name}|{poi.relation}"
        u = int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little") / 2**64
        return u >= rate

    def check_task(self, task: Task, scene=None) -> None:
        """A one-line error, before any work, for a POI this judge cannot answer: an object the
        scene does not annotate, or in_front of an object without an annotated front."""
        scene = self._scene(scene)
        for p in task.pois:
            obj = scene.object(p.name)
            if not relation_defined(Box.of(obj), p.relation):
                raise VlmError(f"the {self.spec} judge cannot decide in_front for {obj.name!r}: the scene "
                               "annotates no front for it (add 'front' to its sidecar entry, or use a real VLM)")

    def truth(self, views, poi: POI, scene) -> Judgement:
        j = super().truth(views, poi, scene)
        pos = views[0].camera.position
        if poi.relation == "arbitrary":
            if self._flip(pos, poi, self.rates["arbitrary"]):
                return Judgement(j.poi, not j.visible, j.relation_ok, j.reason + " [flipped visibility]",
                                 f"({self.spec})", j.best_view)
            return Judgement(j.poi, j.visible, j.relation_ok, j.reason, f"({self.spec})", j.best_view)
        if self._flip(pos, poi, self.rates[poi.relation]):
            return Judgement(j.poi, j.visible, not j.relation_ok, j.reason + " [flipped relation]",
                             f"({self.spec})", j.best_view)
        return Judgement(j.poi, j.visible, j.relation_ok, j.reason, f"({self.spec})", j.best_view)


def sim_rates(model: str) -> dict[str, float]:
    """Win rates in [0, 1] per relation for 'gpt-4o', ..., or 'p=0.9' (a flat rate)."""
    m = model.strip().lower()
    if m.startswith("p="):
        try:
            p = float(m[2:])
        except ValueError:
            p = -1.0
        if not 0.0 <= p <= 1.0:
            raise UnknownBackend(f"sim:{model}", ["sim:p=<rate in [0, 1]>"])
        return {r: p for r in ("over", "inside", "in_front", "around", "arbitrary")}
    if m not in TABLE_I:
        raise UnknownBackend(f"sim:{model}", [f"sim:{k}" for k in TABLE_I] + ["sim:p=0.9"])
    rates = {k: v / 100.0 for k, v in TABLE_I[m].items()}
    rates["arbitrary"] = float(np.mean(list(rates.values())))
    return rates
