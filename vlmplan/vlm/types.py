"""The types every VLM module shares: answers, usage, prompts, queries, and image hashing.

Nothing here imports another module of ``vlmplan.vlm``, so the parser, the prompts, the call
loop and the backends all build on it without cycles.
"""

from __future__ import annotations

import base64
import hashlib
import io
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from functools import cached_property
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


THUMB_SCALE = 4
"""A recorded image is kept at 1/THUMB_SCALE of its size (each side), losslessly as PNG."""
THUMB_LEVELS = 32
"""Two thumbnails' pixels agree when no colour channel differs by more than this (of 255)..."""
THUMB_FRACTION = 0.02
"""... and two thumbnails agree when at most this fraction of their pixels disagree: a flipped
edge pixel, another ray engine's shading or another CPU's last bits pass; a moved object, another
scene or another viewpoint does not (tests/test_vlm_types.py)."""


@dataclass(frozen=True)
class Prompt:
    """One model call: a system text, a user text, and images."""

    system: str
    text: str
    images: tuple[np.ndarray, ...] = ()
    """(H, W, 3) uint8 images, sent in order after the text."""
    kind: str = "judge"
    """'extract' or 'judge' (for accounting and transcripts)."""
    asked: tuple[str, ...] = ()
    """What each image shows, when the planner rendered it (vlmplan.vlm.prompts.views_asked: the
    scene's render identity, the renderer's version, the image size and each camera's pose to a
    millimetre): the key then names the question, not the pixels, so a cache or a replay
    transcript made on one machine hits on another whose renders differ in last bits. Empty (or
    shorter than ``images``): the key hashes the pixels."""

    def key(self, backend_id: str) -> str:
        """Cache and replay key: backend id, both texts, and for each image what it shows
        (``asked``) or, for an image of unknown origin, its pixel hash."""
        if len(self.asked) != len(self.images):
            return self.pixel_key(backend_id)
        h = self._texts_hash(backend_id)
        for a in self.asked:
            h.update(b"asked:" + a.encode())
            h.update(b"\0")
        return h.hexdigest()

    def pixel_key(self, backend_id: str) -> str:
        """The key of vlmplan before ``asked`` (backend id, texts, image hashes): still read, so
        caches and transcripts recorded then keep answering where the pixels match bit for bit."""
        h = self._texts_hash(backend_id)
        for img in self.images:
            h.update(image_sha(img).encode())
        return h.hexdigest()

    def _texts_hash(self, backend_id: str):
        h = hashlib.sha256()
        for part in (backend_id, self.system, self.text):
            h.update(part.encode())
            h.update(b"\0")
        return h

    @cached_property
    def thumbnails(self) -> tuple[str, ...]:
        """Each image at 1/THUMB_SCALE a side as base64 PNG: kept beside a recorded reply so a
        transcript can be looked at, and so a hit can be checked against the image it answered
        (:func:`images_agree`)."""
        out = []
        for img in self.images:
            t = thumbnail(img)
            out.append(base64.b64encode(png_bytes(t[..., 0] if t.shape[2] == 1 else t)).decode("ascii"))
        return tuple(out)


def thumbnail(img: np.ndarray) -> np.ndarray:
    """(H // THUMB_SCALE, W // THUMB_SCALE, C) uint8: the mean of each THUMB_SCALE-square block
    of ``img`` (H, W[, C]) (plain numpy, so every machine and library version shrinks alike; an
    image smaller than a block is kept whole)."""
    a = np.asarray(img, np.uint8)
    if a.ndim > 3:  # a stack of images: one above the other
        a = a.reshape(-1, a.shape[-2], a.shape[-1])
    a = a.reshape(a.shape[0], a.shape[1], -1) if a.ndim >= 2 else a.reshape(1, -1, 1)
    k = THUMB_SCALE if min(a.shape[:2]) >= THUMB_SCALE else 1
    h, w = a.shape[0] // k, a.shape[1] // k
    blocks = a[:h * k, :w * k].reshape(h, k, w, k, a.shape[2]).astype(np.float32).mean(axis=(1, 3))
    return np.rint(blocks).astype(np.uint8)


def decode_thumbnail(b64: str) -> np.ndarray | None:
    """The image of a recorded thumbnail, or None when it is not a readable base64 PNG."""
    from PIL import Image

    try:
        a = np.asarray(Image.open(io.BytesIO(base64.b64decode(b64, validate=True))))
    except Exception:  # noqa: BLE001 - any undecodable thumbnail is just 'unknown'
        return None
    return a.reshape(a.shape[0], a.shape[1], -1)


def thumbnail_disagreement(recorded: np.ndarray, img: np.ndarray) -> float:
    """Fraction of thumbnail pixels where ``img``'s thumbnail differs from ``recorded`` by more
    than THUMB_LEVELS in some channel (1.0 when the sizes differ)."""
    now = thumbnail(img)
    if now.shape != recorded.shape:
        return 1.0
    diff = np.abs(now.astype(np.int16) - recorded.astype(np.int16)).max(axis=-1)
    return float(np.mean(diff > THUMB_LEVELS))


def images_agree(prompt: Prompt, recorded: Sequence[str] | None) -> tuple[bool, float]:
    """(whether ``prompt``'s images are those the recorded thumbnails show, the worst fraction of
    disagreeing pixels). Nothing recorded (an older entry) or an unreadable thumbnail is taken
    as agreement, since the key already matched."""
    if not recorded:
        return True, 0.0
    if len(recorded) != len(prompt.images):
        return False, 1.0
    worst = 0.0
    for b64, img in zip(recorded, prompt.images):
        rec = decode_thumbnail(b64) if isinstance(b64, str) else None
        if rec is not None:
            worst = max(worst, thumbnail_disagreement(rec, img))
    return worst <= THUMB_FRACTION, worst


@dataclass(frozen=True)
class JudgeQuery:
    """One viewpoint to judge: its views (six renders) and the POIs asked about."""

    views: tuple
    pois: tuple[POI, ...]
    request: str | None = None
    position: tuple[float, float, float] | None = None
