"""The inspection task: which POIs, in which order, seen in which spatial relation.

``Task(ordered, unordered)`` is the paper's (L^o, L^u): ordered POIs must be visited in the given
order (first visits), unordered ones anywhere. Each POI carries one of five relations.
Files are JSON or YAML::

    {"ordered": [{"name": "water tank", "relation": "over"}], "unordered": [{"name": "crane"}]}
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from .atomic import write_text
from .errors import TaskError

Relation = Literal["inside", "over", "in_front", "around", "arbitrary"]
RELATIONS: tuple[str, ...] = ("inside", "over", "in_front", "around", "arbitrary")
_SYNONYMS = {
    "in front": "in_front", "in-front": "in_front", "front": "in_front", "infront": "in_front",
    "in front of": "in_front", "above": "over", "on top": "over", "on top of": "over", "within": "inside",
    "in": "inside", "around": "around", "near": "around", "any": "arbitrary", "none": "arbitrary",
    "": "arbitrary",
}


MAX_REQUEST_CHARS = 4000
"""A request is a sentence or a few; longer text is refused before any call (it would be paid for)."""
MAX_POIS = 32
"""POIs in one task (each is a routing cluster and part of every judge prompt)."""
MAX_NAME_CHARS = 200
"""Characters in one POI name."""
STOPWORDS = frozenset("""
a an the and or then next first second third finally lastly last after afterwards before also please
to of at on in into from with by for as is are be it its this that these those there here some any all
fly go flight inspect look check see view visit take make do can could would you me my our we i
over above around inside within front behind near close next top side""".split())
"""Words that alone name nothing to inspect (order words, relations, verbs, articles)."""


def check_request(text) -> str:
    """The request, stripped; TaskError naming what is wrong with it (not text, not UTF-8, empty,
    longer than MAX_REQUEST_CHARS, control characters, or only words of STOPWORDS)."""
    if not isinstance(text, str):
        raise TaskError(f"a request is text, got {type(text).__name__}")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as e:
        raise TaskError(f"the request is not valid UTF-8 text (character {e.start}); pass plain text") from None
    text = text.strip()
    if not text:
        raise TaskError("the request is empty; say what to inspect, e.g. 'fly over the boat'")
    if len(text) > MAX_REQUEST_CHARS:
        raise TaskError(f"the request is {len(text):,} characters; at most {MAX_REQUEST_CHARS:,} (say what to "
                        "inspect in a sentence or two, or give a task file)")
    bad = next((c for c in text if ord(c) < 32 and c not in "\t\n\r"), None)
    if bad is not None:
        raise TaskError(f"the request contains a control character ({bad!r}); pass plain text")
    words = re.findall(r"[^\W_]+", text.lower())
    if not any(w not in STOPWORDS and not w.isdigit() for w in words):
        raise TaskError(f"the request {text[:80]!r} names nothing to inspect; name an object, "
                        "e.g. 'fly over the boat, then look at the flag'")
    return text


def parse_relation(value: str | None) -> str:
    """Canonical relation for ``value`` (accepts 'in front', 'in-front', 'above', ...)."""
    if value is None:
        return "arbitrary"
    key = str(value).strip().lower().replace("_", " ")
    if key.replace(" ", "_") in RELATIONS:
        return key.replace(" ", "_")
    if key in _SYNONYMS:
        return _SYNONYMS[key]
    raise TaskError(f"unknown relation {value!r}; valid: {', '.join(RELATIONS)}")


@dataclass(frozen=True)
class POI:
    """A point of interest: what to look at and from where."""

    name: str
    """Object name as the request says it ("the flag" -> "flag")."""
    relation: str = "arbitrary"
    """One of RELATIONS."""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.strip():
            raise TaskError(f"a POI needs a non-empty name (text), got {self.name!r}"[:200])
        if len(self.name) > MAX_NAME_CHARS:
            raise TaskError(f"a POI name is {len(self.name):,} characters; at most {MAX_NAME_CHARS}")
        object.__setattr__(self, "name", self.name.strip())
        object.__setattr__(self, "relation", parse_relation(self.relation))

    def to_dict(self) -> dict:
        return {"name": self.name, "relation": self.relation}


@dataclass(frozen=True)
class Task:
    """Ordered POIs (visited in this order) and unordered POIs (any order)."""

    ordered: tuple[POI, ...] = ()
    """The paper's L^o."""
    unordered: tuple[POI, ...] = ()
    """The paper's L^u."""

    def __post_init__(self):
        object.__setattr__(self, "ordered", tuple(self.ordered))
        object.__setattr__(self, "unordered", tuple(self.unordered))
        if not self.pois:
            raise TaskError("the task names no POI")
        if len(self.pois) > MAX_POIS:
            raise TaskError(f"the task names {len(self.pois)} POIs; at most {MAX_POIS} per flight (split it)")
        names = [p.name.lower() for p in self.pois]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise TaskError(f"POI named twice: {', '.join(dup)} (merge them or give one relation)")

    @property
    def pois(self) -> tuple[POI, ...]:
        """All POIs, ordered first; their index is the cluster index used by routing."""
        return self.ordered + self.unordered

    @property
    def order(self) -> tuple[int, ...]:
        """Cluster indices that must be visited in order (0..len(ordered)-1)."""
        return tuple(range(len(self.ordered)))

    def to_dict(self) -> dict:
        return {"ordered": [p.to_dict() for p in self.ordered], "unordered": [p.to_dict() for p in self.unordered]}

    @staticmethod
    def from_dict(data: dict) -> Task:
        if not isinstance(data, dict) or not ({"ordered", "unordered"} & set(data)):
            raise TaskError('a task is {"ordered": [...], "unordered": [...]} of {"name", "relation"}')
        unknown = set(data) - {"ordered", "unordered"}
        if unknown:
            raise TaskError(f"unknown task keys {sorted(unknown)}; valid: ordered, unordered")

        def pois(items) -> tuple[POI, ...]:
            if not isinstance(items, list):
                raise TaskError("'ordered' and 'unordered' must be lists")
            out = []
            for it in items:
                if isinstance(it, str):
                    out.append(POI(it))
                elif isinstance(it, dict) and "name" in it:
                    out.append(POI(it["name"], it.get("relation", "arbitrary")))
                else:
                    raise TaskError(f"a POI is {{'name': ..., 'relation': ...}}, got {it!r}")
            return tuple(out)

        return Task(pois(data.get("ordered", [])), pois(data.get("unordered", [])))

    def describe(self) -> str:
        parts = [f"{i + 1}. {p.name} ({p.relation})" for i, p in enumerate(self.ordered)]
        parts += [f"* {p.name} ({p.relation})" for p in self.unordered]
        return "; ".join(parts)


def load_task(path: str | Path) -> Task:
    """Read a task from a .json, .yaml or .yml file."""
    from .fileio import read_mapping_file

    data = read_mapping_file(path, TaskError, "task")
    return Task.from_dict(data)


def save_task(task: Task, path: str | Path) -> Path:
    path = Path(path)
    if path.suffix.lower() in (".yaml", ".yml"):
        import yaml

        return write_text(path, yaml.safe_dump(task.to_dict(), sort_keys=False))
    return write_text(path, json.dumps(task.to_dict(), indent=2))
