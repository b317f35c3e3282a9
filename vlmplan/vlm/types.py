"""The types every VLM module shares: answers, usage, prompts, queries, and image hashing.

Nothing here imports another module of ``vlmplan.vlm``, so the parser, the prompts, the call
loop and the backends all build on it without cycles.
"""

from __future__ import annotations

import hashlib
import io
import threading
from dataclasses import dataclass, field, fields
from typing import Literal

import numpy as np

from ..task import POI

JudgeMode = Literal["batched", "per_poi"]
"""``batched``: one prompt per viewpoint for all its POIs (ours); ``per_poi``: one per POI (the paper's)."""

OnParseFailure = Literal["raise", "no"]
"""What a judge reply that still does not parse after the re-asks becomes: ``no`` (a counted,
logged 'no' for each POI of that prompt; the run goes on) or ``raise`` (ReplyParseError once the
other queries have finished). Never a 'yes'."""

ON_PARSE_FAILURE: tuple[str, ...] = ("raise", "no")


@dataclass(frozen=True)
class Judgement:
    """The judge's answer for one POI at one viewpoint."""

    poi: str
    """POI name."""
    visible: bool
    """The POI is visible in at least one of the views."""
    relation_ok: bool
    """The viewpoint satisfies the POI's relation (True for 'arbitrary')."""
    reason: str = ""
    """Short justification."""
    raw: str = ""
    """The raw reply text (or a description for ground-truth judges)."""
    best_view: int | None = None
    """Index of the view that shows the POI best, if the judge says."""
    box: tuple[float, float, float, float] | None = None
    """Where the POI is in ``best_view``: (x0, y0, x1, y1) as fractions of that view's width and
    height from its top-left corner, if the judge says (read by the vlm-box segmenter)."""

    @property
    def yes(self) -> bool:
        return self.visible and self.relation_ok


@dataclass
class Usage:
    """What a backend has spent."""

    calls: int = 0
    """Completed model calls (cache hits not counted; every re-ask is a call)."""
    cache_hits: int = 0
    images: int = 0
    prompt_tokens: int = 0
    completion_tokens: int = 0
    seconds: float = 0.0
    parse_failures: int = 0
    """Replies that did not parse, each counted (also those a re-ask recovered from)."""
    retries: int = 0
    """Re-sends of a prompt after a reply that did not parse (``reparse_retries``)."""
    cost_usd: float = 0.0
    api_retries: int = 0
    """Re-sends of a request after an HTTP error, timeout or lost connection (openai: 429, 5xx, ...)."""
    unparsed_answers: int = 0
    """POI answers taken as 'no' because their reply never parsed (``on_parse_failure='no'``)."""
    rounds: int = 0
    """Batches of calls sent together (each waits for the slowest of its calls): against a slow
    server with enough concurrency the judge's wall time is about rounds x latency."""
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def add(self, **kw) -> None:
        with self._lock:
            for k, v in kw.items():
                setattr(self, k, getattr(self, k) + v)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self) if not f.name.startswith("_")}


def image_sha(img: np.ndarray) -> str:
    """SHA-256 of an image's shape and uint8 bytes (part of every cache key)."""
    a = np.ascontiguousarray(img, np.uint8)
    return hashlib.sha256(str(a.shape).encode() + a.tobytes()).hexdigest()


def png_bytes(img: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(img, np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


@dataclass(frozen=True)
class Prompt:
    """One model call: a system text, a user text, and images."""

    system: str
    text: str
    images: tuple[np.ndarray, ...] = ()
    """(H, W, 3) uint8 images, sent in order after the text."""
    kind: str = "judge"
    """'extract' or 'judge' (for accounting and transcripts)."""

    def key(self, backend_id: str) -> str:
        """Cache key: backend id, both texts and the image hashes."""
        h = hashlib.sha256()
        for part in (backend_id, self.system, self.text):
            h.update(part.encode())
            h.update(b"\0")
        for img in self.images:
            h.update(image_sha(img).encode())
        return h.hexdigest()


@dataclass(frozen=True)
class JudgeQuery:
    """One viewpoint to judge: its views (six renders) and the POIs asked about."""

    views: tuple
    pois: tuple[POI, ...]
    request: str | None = None
    position: tuple[float, float, float] | None = None
