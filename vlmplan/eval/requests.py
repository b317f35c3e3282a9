"""Inspection requests generated from a scene's annotated objects, each with the task it means.

``generate_requests(scene, n, seed)`` writes ``n`` sentences: 1-3 distinct annotated objects
(random), a relation each (over, around, in front where the object has an annotated front, or
none), and order words for a random prefix of them ("first ..., then ..., and also ..."). Each
sentence is phrased the way the oracle's rule parser (:mod:`vlmplan.vlm.rules`) reads requests,
so that a table can average over dozens of requests per scene and extraction is exercised; the
intended task comes with it, so extraction can be graded (:mod:`vlmplan.eval.extraction`).
``inside`` is left out: most annotated objects are solid, and a request no vehicle can fly is a
failed run, not a measurement. For the same reason a relation is offered for an object only
where it can be flown: some of ``FEASIBLE_SAMPLES`` viewpoints drawn where it holds
(vlmplan.locate.free_region_points) lie in the flight region with the roadmap's default clearance
(over a door set in a wall there is no such point: the region above it is a few centimetres wide).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..locate import free_region_points
from ..prm import default_margin
from ..relations import Box
from ..task import POI, Task

FEASIBLE_SAMPLES = 128
"""Viewpoints drawn per (object, relation) to decide whether the relation can be flown."""

_PHRASES = {
    "over": ("fly over the {}", "look at the {} from above", "check the top of the {}"),
    "around": ("go around the {}", "circle the {}", "fly around the {}"),
    "in_front": ("look at the {} from the front", "view the {} from the front", "inspect the {} from the front"),
    "arbitrary": ("inspect the {}", "check the {}", "take a look at the {}"),
}
_ORDER = ("first", "then", "then", "finally")
_AVOID = {"on", "of", "in", "front", "over", "top", "inside", "around", "near", "above", "into", "next", "then",
          "and", "also", "after", "first", "last", "from"}


@dataclass(frozen=True)
class GeneratedRequest:
    """A request sentence and the task it was written from."""

    text: str
    """The sentence, e.g. "first fly over the crate, then circle the water tower"."""
    task: Task
    """The intended task (ordered POIs in the order written, then the unordered ones)."""


def _mentions(scene) -> dict[str, list[str]]:
    """Per object, the names a sentence may use: its name and the aliases that contain no other
    object's name and no relation or order word."""
    all_names = {o.name: [n.lower().replace("_", " ") for n in o.names] for o in scene.objects}
    out = {}
    for o in scene.objects:
        others = [n for k, ns in all_names.items() if k != o.name for n in ns]
        ok = [n for n in all_names[o.name]
              if not (set(n.replace("'", " ").split()) & _AVOID) and not any(f" {m} " in f" {n} " for m in others)]
        out[o.name] = ok or [o.name.lower().replace("_", " ")]
    return out


def flyable_relations(scene, obj, seed: int = 0) -> list[str]:
    """The relations of ``obj`` a request may ask for: over, around and arbitrary, in front where
    a front is annotated, each only if a viewpoint where it holds is free (module docstring)."""
    rels = ["over", "around", "arbitrary"] + (["in_front"] if obj.front is not None else [])
    rng = np.random.default_rng([seed, obj.index])
    margin = default_margin(scene)
    return [rel for rel in rels if len(free_region_points(scene, Box.of(obj), rel, FEASIBLE_SAMPLES, margin, rng))]


def generate_requests(scene, n: int, seed: int = 0, max_pois: int = 3) -> list[GeneratedRequest]:
    """``n`` requests from ``scene``'s annotated objects (seeded, reproducible); objects with no
    flyable relation (:func:`flyable_relations`) are never chosen."""
    if not scene.objects:
        raise ValueError(f"scene {scene.name!r} has no annotated objects to write requests about")
    rng = np.random.default_rng(seed)
    mentions = _mentions(scene)
    flyable = {o.name: flyable_relations(scene, o, seed) for o in scene.objects}
    objs = [o for o in scene.objects if flyable[o.name]]
    if not objs:
        raise ValueError(f"scene {scene.name!r}: no annotated object can be flown over, around or in front of "
                         "with the default clearance inside its flight region")
    out = []
    for _ in range(int(n)):
        k = int(rng.integers(1, min(max_pois, len(objs)) + 1))
        chosen = [objs[i] for i in rng.choice(len(objs), k, replace=False)]
        pois, clauses = [], []
        for o in chosen:
            rels = flyable[o.name]
            rel = rels[int(rng.integers(len(rels)))]
            name = mentions[o.name][int(rng.integers(len(mentions[o.name])))]
            phrase = _PHRASES[rel][int(rng.integers(len(_PHRASES[rel])))]
            pois.append(POI(o.name, rel))
            clauses.append(phrase.format(name))
        n_ordered = int(rng.integers(0, k + 1)) if k > 1 else 0
        if n_ordered == 1:
            n_ordered = 2 if k >= 2 else 0
        out.append(GeneratedRequest(_sentence(clauses, n_ordered),
                                    Task(tuple(pois[:n_ordered]), tuple(pois[n_ordered:]))))
    return out


def _sentence(clauses: list[str], n_ordered: int) -> str:
    """Ordered clauses with order words ("first a, then b, finally c"), the rest joined by "and"."""
    parts = []
    for i, c in enumerate(clauses[:n_ordered]):
        word = "first" if i == 0 else ("finally" if i == n_ordered - 1 and n_ordered > 2 else "then")
        parts.append(f"{word} {c}")
    head = ", ".join(parts)
    rest = clauses[n_ordered:]
    if not rest:
        return head
    tail = " and ".join(rest)
    return f"{head}, and also {tail}" if head else tail
