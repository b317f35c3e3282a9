"""The one call loop of the prompted backends: cache, de-duplicate, send, parse, record, re-ask.

:func:`ask_many` answers a list of prompts, each with the function that parses its reply:

1. **Cache.** Identical prompts (same key: backend id, texts, and what each image shows, see
   vlmplan.vlm.types.Prompt.key) are asked once. A cached reply is used when it parses and its
   recorded image agrees with this prompt's (vlmplan.vlm.types.images_agree); one that does not
   (written by an older version, or for a scene that has changed since) is a miss and gets
   replaced.
2. **Send.** The misses go through the backend's one hook, ``send_many(prompts, on_reply)``,
   which calls ``on_reply(i, text, info)`` as each reply arrives (``info``: optional
   ``prompt_tokens``, ``completion_tokens``, ``cost_usd``, ``seconds``), or raises ApiError. A
   reply is accounted, parsed, cached and recorded the moment it arrives, so a later failure
   loses nothing already paid for.
3. **Re-ask.** A reply that does not parse is counted (``usage.parse_failures``) and never
   cached or recorded; its prompt is sent again, the same prompt (so keys and transcripts stay
   those of a clean run), up to ``reparse_retries`` times, each re-send counted in
   ``usage.retries``.
4. **Policy.** A reply that still does not parse becomes, with ``on_parse_failure="no"`` and a
   parser that has a ``fallback`` (judge replies: a 'no' for each POI of the prompt), that
   fallback: counted in ``usage.unparsed_answers`` (one per answer), logged at WARNING on the
   ``vlmplan.vlm`` logger, and the other prompts go on. Otherwise (``"raise"``, or a parser
   without a fallback such as extraction's: there is no safe default task), the first
   ReplyParseError in prompt order is raised once every other prompt has been answered.

Retry accounting, for every backend: ``usage.calls`` counts replies received (re-asks
included), ``usage.retries`` re-sends after an unparseable reply, ``usage.api_retries`` (kept by
the backend) re-sends after an HTTP error or timeout.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence

from ..errors import ReplyParseError, VlmError
from .types import ON_PARSE_FAILURE, OnParseFailure, Prompt, Usage

log = logging.getLogger("vlmplan.vlm")

OnReply = Callable[[int, str, dict], None]
"""``on_reply(i, text, info)``: the reply to the i-th prompt of a ``send_many`` call."""
SendMany = Callable[[Sequence[Prompt], OnReply], None]
"""A backend's hook: send every prompt, call ``on_reply`` once per prompt, or raise ApiError."""
Parse = Callable[[str], object]


def check_on_parse_failure(value: str) -> OnParseFailure:
    """``value`` if it is a valid policy, else VlmError naming the valid ones."""
    if value not in ON_PARSE_FAILURE:
        raise VlmError(f"on_parse_failure {value!r}; valid: {', '.join(ON_PARSE_FAILURE)}")
    return value


def ask_many(prompts: Sequence[Prompt], parses: Sequence[Parse | None] | None, *, send_many: SendMany,
             backend_id: str, usage: Usage, cache=None, record: Callable[[str, Prompt, str], None] | None = None,
             reparse_retries: int = 1, on_parse_failure: OnParseFailure = "no", where: str = "",
             done: Callable[[int], None] | None = None) -> list:
    """The parsed answer to each prompt, in order (see the module docstring).

    parses: one function of the reply text per prompt (None, or a None entry: the raw text,
        never re-asked). A function with a ``fallback(error)`` method may stand in a 'no'.
    cache: a DiskCache (``get``/``put``) or None. record: ``record(key, prompt, reply)`` for every
        answer used (cache hits included, unparsed replies never).
    done: called with a prompt's index once it is answered (from the cache, a reply or a fallback).
    """
    n = len(prompts)
    parses = list(parses) if parses is not None else [None] * n
    if len(parses) != n:
        raise ValueError(f"{n} prompts but {len(parses)} parse functions")
    on_parse_failure = check_on_parse_failure(on_parse_failure)
    retries = max(0, int(reparse_retries))
    groups: dict[str, list[int]] = {}
    for i, p in enumerate(prompts):
        groups.setdefault(p.key(backend_id), []).append(i)
    unset = object()
    values: list = [unset] * n
    errors: dict[int, ReplyParseError] = {}
    lock = threading.Lock()

    def parsed(idx: list[int], text: str) -> list:
        return [parses[i](text) if parses[i] is not None else text for i in idx]

    def answered(idx: list[int], got: list) -> None:
        for i, v in zip(idx, got):
            values[i] = v
            if done is not None:
                done(i)

    def failed(idx: list[int], error: ReplyParseError, tries: int) -> None:
        for i in idx:
            fallback = getattr(parses[i], "fallback", None)
            if on_parse_failure == "no" and fallback is not None:
                values[i] = fallback(error)
                usage.add(unparsed_answers=len(values[i]))
            else:
                errors[i] = error
            if done is not None:
                done(i)
        if idx[0] not in errors:
            names = [getattr(j, "poi", "?") for j in values[idx[0]]]
            log.warning("%s: a %s reply did not parse after %d tr%s (%s); answered no for %s",
                        where or "vlm", prompts[idx[0]].kind, tries, "y" if tries == 1 else "ies",
                        getattr(error, "message", error), ", ".join(map(str, names)))

    pending: list[tuple[str, list[int]]] = []
    for key, idx in groups.items():
        first = prompts[idx[0]]
        hit = cache.get(key, first, first.pixel_key(backend_id)) if cache is not None else None
        if hit is not None:
            try:
                got = parsed(idx, hit)
            except ReplyParseError:
                pass  # a stale malformed entry: ask again and overwrite it
            else:
                usage.add(cache_hits=1)
                if record is not None:
                    record(key, prompts[idx[0]], hit)
                answered(idx, got)
                continue
        pending.append((key, idx))

    attempt = 0
    while pending:
        again: list[tuple[str, list[int]]] = []
        seen: set[int] = set()
        batch = pending

        def on_reply(j: int, text: str, info: dict) -> None:
            key, idx = batch[j]
            prompt = prompts[idx[0]]
            with lock:
                if j in seen:
                    raise VlmError(f"{where or 'vlm'}: the backend answered prompt {j} twice")
                seen.add(j)
                usage.add(calls=1, images=len(prompt.images), seconds=float(info.get("seconds", 0.0) or 0.0),
                          prompt_tokens=int(info.get("prompt_tokens", 0) or 0),
                          completion_tokens=int(info.get("completion_tokens", 0) or 0),
                          cost_usd=float(info.get("cost_usd", 0.0) or 0.0))
                try:
                    got = parsed(idx, text)
                except ReplyParseError as e:
                    usage.add(parse_failures=1)
                    if attempt < retries and any(parses[i] is not None for i in idx):
                        usage.add(retries=1)
                        again.append((key, idx))
                    else:
                        failed(idx, e, attempt + 1)
                    return
                if cache is not None:
                    cache.put(key, text, backend=backend_id, kind=prompt.kind, text=prompt.text, prompt=prompt)
                if record is not None:
                    record(key, prompt, text)
                answered(idx, got)

        usage.add(rounds=1)
        send_many([prompts[idx[0]] for _, idx in batch], on_reply)
        if len(seen) != len(batch):
            raise VlmError(f"{where or 'vlm'}: the backend returned without answering "
                           f"{len(batch) - len(seen)} of {len(batch)} prompts")
        pending = sorted(again, key=lambda e: e[1][0])  # re-ask in prompt order, whatever the arrival order
        attempt += 1

    if errors:
        raise errors[min(errors)]
    return values
