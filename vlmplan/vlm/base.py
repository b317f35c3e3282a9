"""The VLM protocol: extract a Task from text, judge views for POIs; usage accounting.

Two kinds of backend:

* ground-truth judges (``oracle``, ``sim:*``) answer from the scene's annotations;
* prompted models (``openai:*``, ``hf:*``, ``replay:*``) subclass :class:`PromptedVLM` and only
  implement :meth:`PromptedVLM.complete` (a :class:`Prompt` in, raw text out). Prompt building,
  reply parsing, caching and accounting live here, so every model is parsed the same way and a
  reply that cannot be parsed is a counted failure, never a 'yes'.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

from ..errors import ReplyParseError
from ..task import POI, Task
from . import parse, prompts
from .types import Judgement, JudgeMode, JudgeQuery, Prompt, Usage

class VLM(ABC):
    """A vision-language judge. Subclasses set ``spec`` and implement extract/judge."""

    spec: str = ""
    concurrency: int = 1
    """How many judge calls may run at once."""
    needs_scene: bool = False
    """Ground-truth judges need the scene; real models never see it."""

    def __init__(self):
        self.usage = Usage()

    @abstractmethod
    def extract(self, text: str, scene_hint: Sequence[str] | None = None) -> Task:
        """Turn a request into a Task; scene_hint lists object names a model may use."""

    @abstractmethod
    def judge(self, views: Sequence, pois: Sequence[POI], request: str | None = None,
              scene=None, mode: JudgeMode = "batched") -> list[Judgement]:
        """One Judgement per POI (same order) for the viewpoint the views were taken from."""

    def judge_many(self, queries: Sequence[JudgeQuery], scene=None, mode: JudgeMode = "batched",
                   progress=None) -> list[list[Judgement]]:
        """Judge many viewpoints, up to ``concurrency`` at a time; results in query order."""
        def one(q: JudgeQuery):
            out = self.judge(q.views, q.pois, q.request, scene=scene, mode=mode)
            if progress is not None:
                progress.update(1)
            return out

        if self.concurrency <= 1 or len(queries) <= 1:
            return [one(q) for q in queries]
        with ThreadPoolExecutor(max_workers=self.concurrency) as pool:
            return list(pool.map(one, queries))

    def describe(self) -> dict:
        return {"backend": self.spec, **self.usage.to_dict()}


class PromptedVLM(VLM):
    """A backend that answers prompts with text; parsing and caching are shared."""

    cache = None
    """Optional DiskCache (vlmplan.vlm.cache); set by make_vlm(..., cache=...)."""
    image_size: int = 512
    """Each of the six views is resized to this many pixels a side before compositing."""

    @property
    def backend_id(self) -> str:
        """Identity for cache keys: the spec plus anything that changes answers."""
        return self.spec

    @abstractmethod
    def complete(self, prompt: Prompt) -> tuple[str, dict]:
        """Send one prompt; return (reply text, usage dict with optional prompt_tokens,
        completion_tokens, cost_usd). Raise ApiError on failure."""

    @property
    def transcript(self) -> list[dict]:
        """Every (key, kind, reply) this backend answered in this process (for replay:)."""
        return self.__dict__.setdefault("_transcript", [])

    def _record(self, key: str, prompt: Prompt, reply: str) -> None:
        self.transcript.append({"key": key, "kind": prompt.kind, "reply": reply})

    reparse_retries: int = 1
    """How often a prompt whose reply does not parse is sent again (the same prompt, so cache
    keys and replays stay those of a clean run)."""

    def ask(self, prompt: Prompt, parse=None):
        """complete() through the cache, with accounting.

        With ``parse`` (a function of the reply text), the parsed value is returned, and only a
        reply that parses is cached and recorded: a cached reply that fails to parse counts as a
        miss, and a malformed fresh reply is re-asked up to ``reparse_retries`` times, each
        failure counted in ``usage.parse_failures``; the last ReplyParseError propagates.
        """
        key = prompt.key(self.backend_id)
        if self.cache is not None:
            hit = self.cache.get(key)
            if hit is not None:
                try:
                    value = parse(hit) if parse is not None else hit
                except ReplyParseError:
                    pass  # a stale malformed entry: ask again and overwrite it
                else:
                    self.usage.add(cache_hits=1)
                    self._record(key, prompt, hit)
                    return value
        attempts = 1 + (max(0, int(self.reparse_retries)) if parse is not None else 0)
        for attempt in range(attempts):
            t0 = time.perf_counter()
            text, info = self.complete(prompt)
            self.usage.add(calls=1, images=len(prompt.images), seconds=time.perf_counter() - t0,
                           prompt_tokens=int(info.get("prompt_tokens", 0) or 0),
                           completion_tokens=int(info.get("completion_tokens", 0) or 0),
                           cost_usd=float(info.get("cost_usd", 0.0) or 0.0))
            try:
                value = parse(text) if parse is not None else text
            except ReplyParseError:
                self.usage.add(parse_failures=1)
                if attempt == attempts - 1:
                    raise
                self.usage.add(retries=1)
                continue
            if self.cache is not None:
                self.cache.put(key, text, backend=self.backend_id, kind=prompt.kind, text=prompt.text)
            self._record(key, prompt, text)
            return value
        raise AssertionError("unreachable")

    def extract(self, text: str, scene_hint: Sequence[str] | None = None) -> Task:
        return self.ask(prompts.extraction_prompt(text, scene_hint), parse=parse.parse_task_reply)

    def judge(self, views: Sequence, pois: Sequence[POI], request: str | None = None,
              scene=None, mode: JudgeMode = "batched") -> list[Judgement]:
        image = prompts.views_image(views, self.image_size)
        groups = [list(pois)] if mode == "batched" else [[p] for p in pois]
        out: list[Judgement] = []
        for group in groups:
            out.extend(self.ask(prompts.judge_prompt(group, image, request),
                                parse=lambda text, g=group: parse.parse_judge_reply(text, g)))
        return out
