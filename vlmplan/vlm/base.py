"""The VLM protocol: extract a Task from text, judge views for POIs; usage accounting.

Two kinds of backend:

* ground-truth judges (``oracle``, ``sim:*``) answer from the scene's annotations;
* prompted models (``openai:*``, ``hf:*``, ``replay:*``) subclass :class:`PromptedVLM` and only
  implement the hook that sends prompts: :meth:`PromptedVLM.send_many` (many prompts, each reply
  reported as it arrives; openai overlaps them, hf batches them) or, for a backend that answers
  one prompt at a time, :meth:`PromptedVLM.complete` (replay). Prompt building
  (vlmplan.vlm.prompts), reply parsing (vlmplan.vlm.parse), caching, re-asks and accounting
  (vlmplan.vlm.calls) are shared, so every model is parsed the same way and a reply that cannot
  be parsed is a counted failure or a counted 'no', never a 'yes'.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

from ..task import POI, Task
from .calls import OnReply, ask_many, check_on_parse_failure
from .parse import parse_task_reply
from .prompts import extraction_prompt, judge_calls
from .types import Judgement, JudgeMode, JudgeQuery, OnParseFailure, Prompt, Usage


class VLM(ABC):
    """A vision-language judge. Subclasses set ``spec`` and implement extract/judge."""

    spec: str = ""
    concurrency: int = 1
    """How many judge calls may run at once."""
    needs_scene: bool = False
    """Ground-truth judges need the scene; real models never see it."""
    _in_round: bool = False
    """True while judge_many runs: its judge() calls belong to the round it counted."""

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
        """Judge many viewpoints, up to ``concurrency`` at a time, as one round (``usage.rounds``);
        results in query order."""
        if queries:
            self.usage.add(rounds=1)
        self._in_round = True

        def one(q: JudgeQuery):
            out = self.judge(q.views, q.pois, q.request, scene=scene, mode=mode)
            if progress is not None:
                progress.update(1)
            return out

        try:
            if self.concurrency <= 1 or len(queries) <= 1:
                return [one(q) for q in queries]
            with ThreadPoolExecutor(max_workers=self.concurrency) as pool:
                return list(pool.map(one, queries))
        finally:
            self._in_round = False

    def _count_round(self) -> None:
        """A direct judge() or extract() call of a backend without the prompted call loop is a
        round of its own (inside judge_many the round is already counted)."""
        if not self._in_round:
            self.usage.add(rounds=1)

    def describe(self) -> dict:
        return {"backend": self.spec, **self.usage.to_dict()}


class PromptedVLM(VLM):
    """A backend that answers prompts with text; the call loop, parsing and caching are shared."""

    cache = None
    """Optional DiskCache (vlmplan.vlm.cache); set by make_vlm(..., cache=...)."""
    image_size: int = 512
    """Each of the six views is resized to this many pixels a side before compositing."""
    reparse_retries: int = 1
    """How often a prompt whose reply does not parse is sent again (the same prompt, so cache
    keys and replays stay those of a clean run)."""
    on_parse_failure: OnParseFailure = "no"
    """A judge reply that still does not parse: 'no' (a counted, logged 'no' per POI) or 'raise'."""

    def __init__(self, on_parse_failure: OnParseFailure = "no"):
        super().__init__()
        self.on_parse_failure = check_on_parse_failure(on_parse_failure)

    @property
    def backend_id(self) -> str:
        """Identity for cache keys: the spec plus anything that changes answers."""
        return self.spec

    # ------------------------------------------------------------------ the backend's hook

    def complete(self, prompt: Prompt) -> tuple[str, dict]:
        """Send one prompt; return (reply text, usage dict with optional prompt_tokens,
        completion_tokens, cost_usd). Raise ApiError on failure. Implement this or send_many."""
        raise NotImplementedError(f"{type(self).__name__} implements neither send_many nor complete")

    def send_many(self, prompts: Sequence[Prompt], on_reply: OnReply) -> None:
        """Send every prompt and call ``on_reply(i, text, info)`` as each reply arrives, or raise
        ApiError. This default sends them one at a time through :meth:`complete`."""
        for i, prompt in enumerate(prompts):
            t0 = time.perf_counter()
            text, info = self.complete(prompt)
            on_reply(i, text, {"seconds": time.perf_counter() - t0, **info})

    # ------------------------------------------------------------------ the call loop

    @property
    def transcript(self) -> list[dict]:
        """Every answer this backend used in this process, as transcript entries (key, kind,
        reply, and for a judge prompt what it asked and its image's thumbnail; for replay:)."""
        return self.__dict__.setdefault("_transcript", [])

    def _record(self, key: str, prompt: Prompt, reply: str) -> None:
        entry = {"key": key, "kind": prompt.kind, "reply": reply}
        if prompt.images:  # what was asked, and the image it was asked about, for inspection and checks
            entry.update(asked=list(prompt.asked), images=list(prompt.thumbnails))
        self.transcript.append(entry)

    def _ask_many(self, prompts: Sequence[Prompt], parses, done=None) -> list:
        return ask_many(prompts, parses, send_many=self.send_many, backend_id=self.backend_id, usage=self.usage,
                        cache=self.cache, record=self._record, reparse_retries=self.reparse_retries,
                        on_parse_failure=self.on_parse_failure, where=self.spec, done=done)

    def ask_many(self, prompts: Sequence[Prompt], parses=None, progress=None) -> list:
        """The parsed answer to each prompt, through the cache, with accounting (vlmplan.vlm.calls).

        ``parses``: one function of the reply text per prompt (None: raw texts). Only replies
        that parse are cached and recorded; a cached reply that fails to parse is a miss;
        identical prompts are asked once; a malformed reply is re-asked up to
        ``reparse_retries`` times, then becomes its parser's fallback (``on_parse_failure='no'``)
        or raises the first ReplyParseError once the other prompts are answered.
        ``progress.update(1)`` per prompt answered.
        """
        return self._ask_many(prompts, parses, None if progress is None else (lambda i: progress.update(1)))

    def ask(self, prompt: Prompt, parse=None):
        """:meth:`ask_many` for one prompt."""
        return self.ask_many([prompt], [parse])[0]

    # ------------------------------------------------------------------ the VLM protocol

    def extract(self, text: str, scene_hint: Sequence[str] | None = None) -> Task:
        """A reply that does not parse always raises ReplyParseError (there is no safe default task)."""
        return self.ask(extraction_prompt(text, scene_hint), parse_task_reply)

    def judge(self, views: Sequence, pois: Sequence[POI], request: str | None = None,
              scene=None, mode: JudgeMode = "batched") -> list[Judgement]:
        return self.judge_many([JudgeQuery(views, tuple(pois), request)], scene=scene, mode=mode)[0]

    def judge_many(self, queries: Sequence[JudgeQuery], scene=None, mode: JudgeMode = "batched",
                   progress=None) -> list[list[Judgement]]:
        """Every prompt of every query (vlmplan.vlm.prompts.judge_calls) through one call of the
        loop, so a backend overlaps or batches all of them; results in query order,
        ``progress.update(1)`` per query answered. An ApiError stops the rest (what was answered
        is cached); a reply that never parses is a 'no' per POI, or, with
        ``on_parse_failure='raise'``, the first ReplyParseError once the other queries are done."""
        queries = list(queries)
        calls, owner = [], []
        for q, query in enumerate(queries):
            for call in judge_calls(query, mode, self.image_size):
                calls.append(call)
                owner.append(q)
        left = [0] * len(queries)
        for q in owner:
            left[q] += 1
        if progress is not None:
            for q in range(len(queries)):
                if not left[q]:
                    progress.update(1)

        def done(i: int) -> None:
            left[owner[i]] -= 1
            if progress is not None and not left[owner[i]]:
                progress.update(1)

        values = self._ask_many([p for p, _ in calls], [f for _, f in calls], done)
        results: list[list[Judgement]] = [[] for _ in queries]
        for q, judgements in zip(owner, values):
            results[q].extend(judgements)
        return results

    def describe(self) -> dict:
        return {**super().describe(), "reparse_retries": self.reparse_retries,
                "on_parse_failure": self.on_parse_failure}
