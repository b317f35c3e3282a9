"""A test double: an OpenAI-compatible server that answers judge prompts like the oracle.

It stands in for a VLM in tests, notebooks and benchmarks of the *real-judge path* (the
``openai:`` backend, a real segmenter, a mesh without annotations): the planner under test sees
an unannotated scene and a chat API; the server holds an annotated twin of that scene (same
geometry) and a **labelling**: for each image it is sent it knows where the image was taken,
because :meth:`OracleServer.watching` records, while the planner runs in this process, the
position of every composite the judge prompts are built from (keyed by the image's hash). Its
answers are the oracle's on the twin: visibility from the object-id buffer, the relation from
:mod:`vlmplan.relations`, and for a visible POI the best view and its box (fractions of the
view), so ``--segmenter vlm-box`` gets real boxes. Extraction prompts are answered by the
oracle's rule-based parser on the twin's names. It is not a VLM and never used by the planner.
Images must reach it losslessly (the openai backend's default PNG; not ``image_format="jpeg"``).

    twin = load_scene("harbor")                       # annotated
    with OracleServer(twin, latency_s=0.5) as server, server.watching():
        plan(unannotated_copy, request, vlm="openai:oracle", base_url=server.base_url, segmenter="vlm-box")
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import random
import re
import threading
import time
from contextlib import contextmanager

import numpy as np

from ..relations import Box, relation_defined, relation_holds
from ..render import six_views
from ..vlm import openai as _openai_backend
from ..vlm import prompts as _prompts
from ..vlm.rules import parse_request
from .openai_server import FakeOpenAIServer, Reply, image_urls, user_text

_POIS = re.compile(r"POIs to judge from this point: (\[.*?\])\n", re.S)
_REQUEST = re.compile(r'Now the real request: (".*?")', re.S)


def _image_key(img: np.ndarray) -> str:
    a = np.ascontiguousarray(np.asarray(img, np.uint8))
    return hashlib.sha256(str(a.shape).encode() + a.tobytes()).hexdigest()


def _url_key(url: str) -> str:
    return hashlib.sha256(url.encode("ascii", "replace")).hexdigest()


def _decode(url: str) -> np.ndarray:
    from PIL import Image

    data = base64.b64decode(url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


class OracleServer(FakeOpenAIServer):
    """See the module docstring.

    twin: the annotated scene whose geometry the planner's scene shares.
    latency_s, jitter_s: each unscripted reply waits ``latency_s`` +- uniform ``jitter_s`` seconds.
    tokens_per_minute: a rate limit on (prompt + completion) tokens; over it, 429 with Retry-After.
    render_size: pixels a side of the twin's views used to answer.
    min_pixels_frac: a POI is visible when it covers this fraction of a view (the oracle's rule).
    """

    def __init__(self, twin, latency_s: float = 0.0, jitter_s: float = 0.0, tokens_per_minute: int | None = None,
                 render_size: int = 96, min_pixels_frac: float = 0.002, prompt_tokens: int = 1200,
                 completion_tokens: int = 60, seed: int = 0, **kw):
        super().__init__(**kw)
        self.twin = twin
        self.latency_s, self.jitter_s = float(latency_s), float(jitter_s)
        self.tokens_per_minute = tokens_per_minute
        self.render_size = int(render_size)
        self.min_pixels_frac = float(min_pixels_frac)
        self.prompt_tokens, self.completion_tokens = int(prompt_tokens), int(completion_tokens)
        self.positions: dict[str, np.ndarray] = {}
        self.url_positions: dict[str, np.ndarray] = {}
        self.unknown_images = 0
        self.rate_limited = 0
        self._rng = random.Random(seed)
        self._spent: list[tuple[float, int]] = []
        self._tlock = threading.Lock()

    # ------------------------------------------------------------------ the labelling
    @contextmanager
    def watching(self):
        """Record the position behind every judge composite built while the block runs (and, for
        the openai backend, behind the data URL it encodes the composite into, so the server
        finds it without decoding the image: the test double's work should not weigh on a
        concurrency benchmark of the client it shares a process with)."""
        original, original_url = _prompts.views_image, _openai_backend.image_data_url

        def recording(views, size=512):
            img = original(views, size)
            if len(views) and hasattr(views[0], "camera"):
                self.positions[_image_key(img)] = np.asarray(views[0].camera.position, float)
            return img

        def recording_url(img, *a, **kw):
            url = original_url(img, *a, **kw)
            pos = self.positions.get(_image_key(img))
            if pos is not None:
                self.url_positions[_url_key(url)] = pos
            return url

        _prompts.views_image, _openai_backend.image_data_url = recording, recording_url
        try:
            yield self
        finally:
            _prompts.views_image, _openai_backend.image_data_url = original, original_url

    # ------------------------------------------------------------------ answering
    def _respond(self, h, body, reply):
        if reply is None and self.tokens_per_minute:
            now = time.monotonic()
            cost = self.prompt_tokens + self.completion_tokens
            with self._tlock:
                self._spent = [(t, n) for t, n in self._spent if now - t < 60.0]
                used = sum(n for _, n in self._spent)
                if used + cost > self.tokens_per_minute:
                    self.rate_limited += 1
                    wait = max(0.05, 60.0 - (now - self._spent[0][0])) if self._spent else 1.0
                    return super()._respond(h, body, Reply(429, headers={"Retry-After": f"{min(wait, 2.0):.2f}"},
                                                           message="Rate limit reached for tokens per min"))
                self._spent.append((now, cost))
        if reply is None and self.latency_s + self.jitter_s > 0:
            time.sleep(max(0.0, self.latency_s + self._rng.uniform(-self.jitter_s, self.jitter_s)))
        return super()._respond(h, body, reply)

    def smart_content(self, body: dict) -> str:
        text = user_text(body)
        m = _POIS.search(text)
        if m:
            return self._judge(json.loads(m.group(1)), body)
        r = _REQUEST.search(text)
        if r:
            vocab = [(n, o.name) for o in self.twin.objects for n in o.names]
            task = parse_request(json.loads(r.group(1)), vocab)
            return "Reasoning: the oracle server reads the request with the rule parser.\nAnswer:\n```json\n" \
                + json.dumps(task.to_dict()) + "\n```"
        return "I do not understand this prompt."

    def _judge(self, asked: list[dict], body: dict) -> str:
        urls = image_urls(body)
        pos = None
        if urls:
            pos = self.url_positions.get(_url_key(urls[0]["url"]))
            if pos is None:
                pos = self.positions.get(_image_key(_decode(urls[0]["url"])))
        if pos is None:
            self.unknown_images += 1
            return json.dumps({"pois": [{"name": a["name"], "visible": False, "relation_ok": False,
                                         "reason": "oracle server: image not recorded"} for a in asked]})
        views = six_views(self.twin, pos, self.render_size)
        out = []
        for a in asked:
            obj = self.twin.find_object(a["name"])
            if obj is None:
                out.append({"name": a["name"], "visible": False, "relation_ok": False, "reason": "no such object"})
                continue
            areas = [int((v.object_id == obj.index).sum()) for v in views]
            visible = max(areas) >= self.min_pixels_frac * self.render_size ** 2
            box = Box.of(obj)
            rel = bool(relation_holds(pos[None], box, a["relation"])[0]) if relation_defined(box, a["relation"]) \
                else False
            entry = {"name": a["name"], "visible": bool(visible), "relation_ok": rel, "reason": "oracle server"}
            if visible:
                best = int(np.argmax(areas))
                rows, cols = np.nonzero(views[best].object_id == obj.index)
                n = float(self.render_size)
                entry["best_view"] = _prompts_view_name(best)
                entry["box"] = [round(cols.min() / n, 4), round(rows.min() / n, 4),
                                round((cols.max() + 1) / n, 4), round((rows.max() + 1) / n, 4)]
            out.append(entry)
        return json.dumps({"pois": out})


def _prompts_view_name(i: int) -> str:
    return ("+X", "-X", "+Y", "-Y", "+Z", "-Z")[i]
