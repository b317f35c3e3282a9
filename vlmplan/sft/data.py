"""SFT data on the paper's spatial relations (section IV-A): labelled judge prompts with their answers.

The paper collects 360 multi-view images from 60 datapoints in a scanned scene disjoint from the
evaluation scenes and labels them under the four relations. Here a **datapoint** is a viewpoint
drawn by the Table I protocol (:func:`vlmplan.eval.sample_protocol`: free, inside the flight
region, half positive per relation, near-miss negatives), so the labels mean exactly what the
evaluation means. Each datapoint is rendered once (six views) and gives **records**: one per
datapoint x POI (its sampled object) x relation (every asked relation defined for that object),
labelled by :func:`vlmplan.relations.relation_holds` at the recorded position. Per scene and
relation the records are then balanced: as many positives as negatives (the datapoint's own
relation first, as the protocol balanced them, then the other relations' records, seeded).

A record's ``messages`` are the judge prompt the toolkit sends at inference
(:func:`vlmplan.vlm.prompts.judge_calls` in the paper's ``per_poi`` mode: the same system text,
the same user text, the same composite of the six views at ``image_size``), with the ground-truth
answer as the assistant turn, in the reply format :func:`vlmplan.vlm.parse.parse_judge_reply`
reads. :mod:`.generate` runs it over scenes; :mod:`.formats` writes them as HF chat (what ``sft-train`` reads) or OpenAI vision
fine-tuning JSONL; :mod:`.manifest` records the scenes, seeds and counts.
"""

from __future__ import annotations

import json
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..eval.protocol import ProtocolConfig, sample_protocol
from ..relations import RELATION_NAMES, Box, RelationConfig, close_enough, relation_defined, relation_holds
from ..render import VIEW_NAMES, save_png, six_views
from ..task import POI
from ..vlm.base import JudgeQuery
from ..vlm.prompts import judge_calls

PAPER_RELATIONS = ("over", "inside", "in_front", "around")


@dataclass(frozen=True)
class SftDataConfig:
    """What ``sft-data`` samples, renders and writes."""

    points: int = 60
    """Datapoints (viewpoints) per scene, spread evenly over the relations (the paper: 60)."""
    relations: tuple[str, ...] = PAPER_RELATIONS
    """Relations labelled (the paper's four; 'arbitrary' is allowed too)."""
    seed: int = 0
    """Seed of the protocol's viewpoints and of the balancing."""
    render_size: int = 256
    """Pixels per side of each of the six views (saved as the record's six images)."""
    image_size: int = 512
    """Pixels per view side in the composite the judge is shown (the hf:/openai: default, 512)."""
    cross_relations: bool = True
    """Also label each datapoint under the other relations for its object (datapoint x POI x
    relation); False keeps only the relation the datapoint was sampled for."""
    protocol: ProtocolConfig = field(default_factory=ProtocolConfig)
    """How viewpoints are drawn (its render_size is replaced by ``render_size``)."""

    def __post_init__(self):
        bad = [r for r in self.relations if r not in RELATION_NAMES]
        if bad or not self.relations:
            raise ValueError(f"unknown relation(s) {', '.join(bad) or '(none given)'}; valid: {', '.join(RELATION_NAMES)}")
        if self.points < 1:
            raise ValueError(f"points must be >= 1, got {self.points}")
        if self.render_size < 8 or self.image_size < 8:
            raise ValueError("render_size and image_size must be >= 8 pixels")


@dataclass(frozen=True)
class SftRecord:
    """One training example: a datapoint, a POI, a relation, its label and the judge's exchange."""

    id: str
    """'<scene>-<datapoint>-<relation>'."""
    scene: str
    """Scene name."""
    datapoint: int
    """Index of the datapoint (viewpoint) within its scene."""
    position: tuple[float, float, float]
    """Viewpoint, metres, world frame."""
    poi: str
    """The POI name as asked in the prompt."""
    object: str
    """Canonical name of the annotated object."""
    relation: str
    """The relation asked."""
    label: bool
    """Ground truth: the relation holds at ``position`` (vlmplan.relations)."""
    visible: bool
    """Ground truth: the object covers at least the protocol's min_pixels_frac of a view."""
    sampled_for: str
    """The relation the protocol drew this datapoint for (records of other relations are its
    cross-labels)."""
    source: str
    """The protocol's source of the viewpoint: 'region', 'near_miss' or 'random'."""
    images: tuple[str, ...]
    """Paths of the six views (+X, -X, +Y, -Y, +Z, -Z), relative to the data directory."""
    composite: str
    """Path of the composite image the prompt shows, relative to the data directory."""
    system: str
    """The judge's system text."""
    user: str
    """The judge's user text (the image follows it)."""
    answer: str
    """The assistant turn: the ground-truth reply, JSON."""

    def meta(self) -> dict:
        """The record's fields without the prompt texts (for labels.jsonl and summaries)."""
        return {"id": self.id, "scene": self.scene, "datapoint": self.datapoint, "position": list(self.position),
                "poi": self.poi, "object": self.object, "relation": self.relation, "label": self.label,
                "visible": self.visible, "sampled_for": self.sampled_for, "source": self.source,
                "images": list(self.images), "composite": self.composite}


def points_per_relation(points: int, relations: Sequence[str]) -> dict[str, int]:
    """``points`` datapoints spread over ``relations`` (the first ones get the remainder)."""
    k = len(relations)
    return {r: points // k + (1 if i < points % k else 0) for i, r in enumerate(relations)}


def scene_records(scene, out_dir: Path, config: SftDataConfig = SftDataConfig(), progress: bool = True
                  ) -> tuple[list[SftRecord], dict]:
    """The balanced records of one annotated scene, rendering its datapoints' images under
    ``out_dir/images/<scene>/``; and a summary (datapoints, records and labels per relation)."""
    pcfg = ProtocolConfig(**{**config.protocol.__dict__, "render_size": config.render_size})
    items = []
    for rel, n in points_per_relation(config.points, config.relations).items():
        if n:
            items += sample_protocol(scene, n, (rel,), config.seed, pcfg)
    img_dir = out_dir / "images" / scene.name
    img_dir.mkdir(parents=True, exist_ok=True)
    records: list[SftRecord] = []
    bar = _progress(len(items), progress, f"sft-data {scene.name}: rendering {len(items)} datapoints")
    for dp, it in enumerate(items):
        views = six_views(scene, it.point, config.render_size)
        stem = f"{dp:04d}"
        paths = []
        for v in views:
            rel_path = f"images/{scene.name}/{stem}_{v.name.replace('+', 'p').replace('-', 'm')}.png"
            save_png(v.rgb, out_dir / rel_path)
            paths.append(rel_path)
        obj = scene.object(it.object)
        box = Box.of(obj)
        asked = [it.relation] + ([r for r in config.relations if r != it.relation and relation_defined(box, r)]
                                 if config.cross_relations else [])
        composite_path = f"images/{scene.name}/{stem}_composite.png"
        wrote_composite = False
        for rel in asked:
            poi = POI(obj.name, rel)
            (prompt, _parser), = judge_calls(JudgeQuery(tuple(views), (poi,), None, it.position), "per_poi",
                                             config.image_size)
            if not wrote_composite:  # the same image for every prompt of this datapoint
                save_png(prompt.images[0], out_dir / composite_path)
                wrote_composite = True
            label = bool(relation_holds(it.point[None], box, rel, pcfg.relations)[0])
            answer = answer_json(poi, label, it.visible, views, obj.index, it.point, box, pcfg.relations)
            records.append(SftRecord(f"{scene.name}-{stem}-{rel}", scene.name, dp, it.position, poi.name, obj.name,
                                     rel, label, it.visible, it.relation, it.source, tuple(paths), composite_path,
                                     prompt.system, prompt.text, answer))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    kept = balance(records, config.seed, scene.name)
    return kept, _summary(scene, items, records, kept, config.relations)


def balance(records: Sequence[SftRecord], seed: int, scene_name: str) -> list[SftRecord]:
    """Per relation, as many positives as negatives: of the majority label, the records whose
    datapoint was sampled for that relation are kept first, then a seeded choice of the others.
    Order: by datapoint, then relation order of the input."""
    keep: set[str] = set()
    for rel in dict.fromkeys(r.relation for r in records):
        rng = np.random.default_rng([int(seed), zlib.crc32(scene_name.encode()), RELATION_NAMES.index(rel), 7])
        rows = [r for r in records if r.relation == rel]
        pos, neg = [r for r in rows if r.label], [r for r in rows if not r.label]
        k = min(len(pos), len(neg))
        for group in (pos, neg):
            own = [r for r in group if r.sampled_for == rel]
            other = [group_r for group_r in group if group_r.sampled_for != rel]
            other = [other[i] for i in rng.permutation(len(other))]
            keep.update(r.id for r in (own + other)[:k])
    return [r for r in records if r.id in keep]


def answer_json(poi: POI, label: bool, visible: bool, views, object_index: int, point: np.ndarray, box: Box,
                cfg: RelationConfig = RelationConfig()) -> str:
    """The ground-truth reply for one POI, in the schema the judge prompt asks for:
    ``{"pois": [{"name", "visible", "relation_ok", "best_view", "box", "reason"}]}``; the best
    view is the one with most of the object's pixels, the box their bounds in it (fractions)."""
    best, frac_box = None, None
    if visible:
        counts = [int((v.object_id == object_index).sum()) for v in views]
        b = int(np.argmax(counts))
        ys, xs = np.nonzero(views[b].object_id == object_index)
        h, w = views[b].object_id.shape
        best = VIEW_NAMES[b]
        frac_box = [round(xs.min() / w, 3), round(ys.min() / h, 3), round((xs.max() + 1) / w, 3),
                    round((ys.max() + 1) / h, 3)]
    where = f"it shows best in the {best} photo" if visible else "it is not clearly visible in any photo"
    reason = f"{_relation_reason(poi, point, box, cfg)}; {where}"
    entry = {"name": poi.name, "visible": bool(visible), "relation_ok": bool(label), "best_view": best,
             "box": frac_box, "reason": reason}
    return json.dumps({"pois": [entry]})


def _relation_reason(poi: POI, p: np.ndarray, box: Box, cfg: RelationConfig) -> str:
    """A short geometric reason, from the same predicates as the label."""
    name = poi.name
    lo, hi = box.bounds
    if not close_enough(p[None], box, cfg)[0]:
        return f"the {name} is too far away to inspect"
    inside = bool(np.all((p >= lo) & (p <= hi)))
    rel = poi.relation
    if rel == "inside":
        return f"the drone is within the {name}'s bounds" if inside else f"the drone is outside the {name}"
    if rel in ("around", "arbitrary"):
        return f"the drone is inside the {name}" if inside and rel == "around" else f"the drone is beside the {name}"
    if rel == "over":
        if p[2] <= hi[2]:
            return f"the drone is not above the {name}'s top"
        if not relation_holds(p[None], box, "over", cfg)[0]:
            return f"the drone is above the {name}'s top but beside its footprint"
        return f"the drone is above the {name}, which is straight below"
    if inside:
        return f"the drone is inside the {name}"
    if relation_holds(p[None], box, "in_front", cfg)[0]:
        return f"the drone faces the {name}'s front side"
    f = box.front / np.linalg.norm(box.front)
    ext = float(np.abs(f) @ (0.5 * box.size))
    if float((p - box.center) @ f) <= ext:
        return f"the drone is not on the {name}'s front side"
    return f"the drone is off to the side of the {name}'s front, beyond 45 degrees"


def _summary(scene, items, records: Sequence[SftRecord], kept: Sequence[SftRecord], relations) -> dict:
    per = {}
    for rel in relations:
        rows = [r for r in kept if r.relation == rel]
        per[rel] = {"records": len(rows), "positive": sum(r.label for r in rows),
                    "negative": sum(not r.label for r in rows),
                    "datapoints": sum(it.relation == rel for it in items)}
    return {"name": scene.name, "source": str(getattr(scene, "source", "") or ""), "datapoints": len(items),
            "labelled": len(records), "records": len(kept), "relations": per}


def _progress(total: int, enabled: bool, desc: str):
    if not enabled or total == 0:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, leave=False)


__all__ = ["PAPER_RELATIONS", "SftDataConfig", "SftRecord", "points_per_relation", "scene_records", "balance",
           "answer_json"]
