"""The one call loop of the prompted backends (vlmplan.vlm.calls via PromptedVLM), exercised with
a tiny scripted backend: cache hits, de-duplication, re-asks and their counting, replies cached
as they arrive, and the on_parse_failure policy."""

from __future__ import annotations

import json
import logging
import re

import numpy as np
import pytest

from vlmplan.errors import ApiError, ReplyParseError, VlmError
from vlmplan.task import POI
from vlmplan.vlm import JudgeQuery, Prompt, PromptedVLM
from vlmplan.vlm.cache import DiskCache
from vlmplan.vlm.calls import ask_many
from vlmplan.vlm.prompts import judge_calls
from vlmplan.vlm.types import Usage


def img(seed: int) -> np.ndarray:
    """A ready composite (views_image passes arrays through), different per seed."""
    return ((np.arange(6 * 9 * 3) * (seed + 1)) % 251).astype(np.uint8).reshape(6, 9, 3)


class Scripted(PromptedVLM):
    """Answers judge prompts 'yes' for every asked POI, except that a prompt asking about a POI in
    ``bad`` gets ``garbage`` (``bad_times`` times, then a good reply). Sends in batches through
    the hook, recording each batch; ``fail_after``: raise ApiError after that many replies."""

    spec = "fake:scripted"

    def __init__(self, bad=(), bad_times: int = 10**9, fail_after: int | None = None, **kw):
        super().__init__(**kw)
        self.bad = set(bad)
        self.bad_left: dict[str, int] = {}
        self.bad_times = bad_times
        self.fail_after = fail_after
        self.batches: list[list[str]] = []
        self.n = 0

    def reply(self, prompt: Prompt) -> str:
        if prompt.kind == "extract":
            return "no JSON at all" if "garbage" in prompt.text else '{"ordered": [{"name": "boat"}], "unordered": []}'
        names = [p["name"] for p in json.loads(re.search(r"POIs to judge from this point: (\[.*\])", prompt.text)[1])]
        key = prompt.key("")
        if self.bad & set(names) and self.bad_left.setdefault(key, self.bad_times) > 0:
            self.bad_left[key] -= 1
            return "I think so"
        return json.dumps({"pois": [{"name": n, "visible": True, "relation_ok": True} for n in names]})

    def send_many(self, prompts, on_reply):
        self.batches.append([re.search(r"POIs to judge from this point: (\[.*\])", p.text)[1]
                             if p.kind == "judge" else "extract" for p in prompts])
        for i, p in enumerate(prompts):
            if self.fail_after is not None and self.n >= self.fail_after:
                raise ApiError("simulated outage")
            self.n += 1
            on_reply(i, self.reply(p), {"prompt_tokens": 3, "completion_tokens": 2, "seconds": 0.25})


POIS = (POI("boat", "over"), POI("buoy", "around"))


def queries(k: int = 3, pois=POIS):
    return [JudgeQuery(img(i), pois, "inspect") for i in range(k)]


def yeses(results):
    return [[(j.poi, j.yes) for j in r] for r in results]


# ---- cache, dedup, accounting --------------------------------------------------------------------

def test_cache_hits_and_accounting(tmp_path):
    a = Scripted()
    a.cache = DiskCache(tmp_path)
    first = a.judge_many(queries())
    assert yeses(first) == [[("boat", True), ("buoy", True)]] * 3
    u = a.usage
    assert (u.calls, u.cache_hits, u.images, u.prompt_tokens, u.completion_tokens) == (3, 0, 3, 9, 6)
    assert u.seconds == pytest.approx(0.75) and len(a.batches) == 1 and len(a.transcript) == 3
    b = Scripted()
    b.cache = DiskCache(tmp_path)
    assert b.judge_many(queries()) == first and b.batches == [] and b.usage.cache_hits == 3
    assert len(b.transcript) == 3  # cache hits are recorded too (replay reproduces the run)


def test_a_cached_reply_that_does_not_parse_is_a_miss(tmp_path):
    v = Scripted()
    v.cache = DiskCache(tmp_path)
    ((prompt, _),) = judge_calls(queries(1)[0], "batched", v.image_size)
    v.cache.put(prompt.key(v.backend_id), "stale garbage from an old version")
    assert yeses(v.judge_many(queries(1))) == [[("boat", True), ("buoy", True)]]
    assert v.usage.calls == 1 and v.usage.cache_hits == 0
    (entry,) = DiskCache(tmp_path).entries()
    assert entry["reply"].startswith('{"pois"')  # replaced by the good reply


def test_identical_prompts_are_sent_once():
    v = Scripted()
    qs = [queries(1)[0], queries(2)[1], queries(1)[0]]
    out = v.judge_many(qs)
    assert out[0] == out[2] and len(v.batches[0]) == 2 and v.usage.calls == 2
    raw = v.ask_many([Prompt("s", "t", kind="extract")] * 2)
    assert raw[0] == raw[1] and len(v.batches) == 2 and len(v.batches[1]) == 1 and v.usage.calls == 3


def test_ask_is_ask_many_of_one_and_raw_text_without_parse():
    v = Scripted()
    p = Prompt("s", "t", kind="extract")
    assert v.ask(p) == '{"ordered": [{"name": "boat"}], "unordered": []}' and v.usage.calls == 1


def test_progress_per_prompt_and_per_query():
    class P:
        n = 0

        def update(self, k):
            self.n += k

    v, prog = Scripted(), P()
    v.judge_many(queries(3) + [JudgeQuery(img(9), (), None)], mode="per_poi", progress=prog)
    assert prog.n == 4 and v.usage.calls == 6  # a query with no POIs has no prompt, still counted
    prog2 = P()
    v.ask_many([Prompt("a", "b", kind="extract"), Prompt("c", "d", kind="extract")], progress=prog2)
    assert prog2.n == 2


# ---- re-asks ----------------------------------------------------------------------------------------

def test_reask_is_counted_in_retries_and_recovers(tmp_path):
    v = Scripted(bad={"buoy"}, bad_times=1)
    v.cache = DiskCache(tmp_path)
    out = v.judge_many(queries(3), mode="per_poi")
    assert yeses(out) == [[("boat", True), ("buoy", True)]] * 3
    u = v.usage
    assert (u.calls, u.parse_failures, u.retries, u.unparsed_answers) == (9, 3, 3, 0)
    assert len(v.batches) == 2 and v.batches[1] == ['[{"name": "buoy", "relation": "around"}]'] * 3
    assert len(DiskCache(tmp_path)) == 6 and len(v.transcript) == 6


def test_reparse_retries_zero_never_reasks():
    v = Scripted(bad={"buoy"}, on_parse_failure="raise")
    v.reparse_retries = 0
    with pytest.raises(ReplyParseError):
        v.judge_many(queries(2), mode="per_poi")
    assert (v.usage.calls, v.usage.parse_failures, v.usage.retries) == (4, 2, 0) and len(v.batches) == 1


# ---- replies are kept as they arrive ----------------------------------------------------------------

@pytest.mark.parametrize("k", [0, 2, 5])
def test_replies_are_cached_as_they_arrive_before_an_api_error(tmp_path, k):
    crashing = Scripted(fail_after=k)
    crashing.cache = DiskCache(tmp_path)
    with pytest.raises(ApiError, match="outage"):
        crashing.judge_many(queries(3), mode="per_poi")
    assert len(DiskCache(tmp_path)) == k and crashing.usage.calls == k
    resumed = Scripted()
    resumed.cache = DiskCache(tmp_path)
    out = resumed.judge_many(queries(3), mode="per_poi")
    assert resumed.usage.calls == 6 - k and resumed.usage.cache_hits == k
    assert out == Scripted().judge_many(queries(3), mode="per_poi")


def test_a_backend_that_skips_a_reply_is_an_error():
    class Forgetful(Scripted):
        def send_many(self, prompts, on_reply):
            on_reply(0, self.reply(prompts[0]), {})

    with pytest.raises(VlmError, match="without answering 1 of 2"):
        Forgetful().judge_many(queries(2))


# ---- the parse-failure policy -------------------------------------------------------------------------

def test_policy_no_gives_a_counted_logged_no(tmp_path, caplog):
    v = Scripted(bad={"buoy"})
    assert v.on_parse_failure == "no"  # the default
    v.cache = DiskCache(tmp_path)
    with caplog.at_level(logging.WARNING, logger="vlmplan.vlm"):
        out = v.judge_many(queries(2), mode="per_poi")
    assert yeses(out) == [[("boat", True), ("buoy", False)]] * 2
    no = out[0][1]
    assert (no.visible, no.relation_ok, no.raw, no.best_view) == (False, False, "I think so", None)
    assert no.reason == "unparseable reply: no JSON object in reply"
    u = v.usage
    assert (u.calls, u.parse_failures, u.retries, u.unparsed_answers) == (6, 4, 2, 2)
    assert caplog.text.count("answered no for buoy") == 2 and "fake:scripted" in caplog.text
    assert len(DiskCache(tmp_path)) == 2 and len(v.transcript) == 2  # never cached nor recorded

    fixed = Scripted()  # the model is fixed: a rerun asks only the prompts that failed
    fixed.cache = DiskCache(tmp_path)
    assert yeses(fixed.judge_many(queries(2), mode="per_poi")) == [[("boat", True), ("buoy", True)]] * 2
    assert fixed.batches == [['[{"name": "buoy", "relation": "around"}]'] * 2] and fixed.usage.cache_hits == 2


def test_policy_no_in_batched_mode_answers_no_for_every_poi_of_the_prompt():
    v = Scripted(bad={"buoy"})
    out = v.judge_many(queries(2))
    assert yeses(out) == [[("boat", False), ("buoy", False)]] * 2
    assert v.usage.unparsed_answers == 4 and v.usage.parse_failures == 4


def test_policy_raise_raises_after_the_others_finish(tmp_path):
    v = Scripted(bad={"buoy"}, on_parse_failure="raise")
    v.cache = DiskCache(tmp_path)
    qs = [JudgeQuery(img(0), POIS[:1]), JudgeQuery(img(1), POIS[1:]), JudgeQuery(img(2), POIS[:1])]
    with pytest.raises(ReplyParseError, match="no JSON object"):
        v.judge_many(qs)
    assert len(DiskCache(tmp_path)) == 2 and v.usage.unparsed_answers == 0  # the good ones are kept
    assert v.usage.parse_failures == 2  # asked, re-asked, then raised


def test_extraction_always_raises():
    v = Scripted()
    assert v.on_parse_failure == "no"
    with pytest.raises(ReplyParseError):
        v.extract("garbage please")
    assert v.usage.parse_failures == 2 and v.usage.unparsed_answers == 0


def test_a_parse_function_without_fallback_raises_under_no():
    v = Scripted()

    def strict(text):
        raise ReplyParseError("never good", text)

    with pytest.raises(ReplyParseError, match="never good"):
        v.ask(Prompt("s", "t", kind="extract"), strict)


def test_policy_is_checked_and_passed_through(tmp_path):
    with pytest.raises(VlmError, match="valid: raise, no"):
        Scripted(on_parse_failure="yes")
    with pytest.raises(VlmError, match="valid: raise, no"):
        ask_many([], [], send_many=lambda p, r: None, backend_id="x", usage=Usage(), on_parse_failure="maybe")
    from vlmplan.vlm import make_vlm
    from vlmplan.vlm.cache import write_transcript

    path = write_transcript(tmp_path / "t.jsonl", "fake:scripted", [])
    assert make_vlm(f"replay:{path}", on_parse_failure="raise").on_parse_failure == "raise"
    assert make_vlm(f"replay:{path}").on_parse_failure == "no"
