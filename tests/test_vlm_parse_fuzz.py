"""Fuzzed judge replies through the strict parser: no crash, and no 'yes' from anything that is not
an explicit yes (decided by tests/reply_fuzz.py without the parser).

The default run parses 5,000 generated replies (about a second); ``VLMPLAN_FUZZ_REPLIES=100000``
runs the full 100,000 (about 20 s).
"""

from __future__ import annotations

import collections
import os
import random
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
from reply_fuzz import FAMILIES, explicit_yes, is_yes_value, reply  # noqa: E402

from vlmplan.errors import ReplyParseError
from vlmplan.task import POI
from vlmplan.vlm.parse import JudgeReplyParser, parse_judge_reply

N = int(os.environ.get("VLMPLAN_FUZZ_REPLIES", "5000"))
ASKED = [(POI("crate", "over"),), (POI("crate", "over"), POI("water tank", "around")), (POI("flag"),),
         (POI("flag"), POI("crate", "in_front"), POI("water tank", "around"))]


def test_the_independent_reading_of_yes():
    """Controls for explicit_yes: it finds a yes wherever it is and refuses everything else."""
    assert explicit_yes('x {"pois": [{"name": "Crate", "visible": "Yes.", "relation_ok": 1}]}', "crate", "over")
    assert explicit_yes('[[{"visible": true, "satisfied": "ok"}]]', "crate", "over")
    assert explicit_yes('{"name": "flag", "visible": true}', "flag", "arbitrary")
    assert not explicit_yes('{"name": "flag", "visible": true}', "crate", "over")  # another POI
    assert not explicit_yes('{"name": "crate", "visible": true}', "crate", "over")  # no relation answer
    assert not explicit_yes('{"name": "crate", "visible": "probably", "relation_ok": true}', "crate", "over")
    assert not explicit_yes("yes, the crate is visible and the relation is satisfied", "crate", "over")
    assert [is_yes_value(v) for v in (True, 1, 1.0, "YES!", "t", 2, "yess", None, False, [True])] == \
        [True, True, True, True, True, False, False, False, False, False]


def test_fuzzed_replies_never_crash_and_never_invent_a_yes():
    r = random.Random(20240611)
    families, parsed, yeses = collections.Counter(), collections.Counter(), collections.Counter()
    for i in range(N):
        pois = ASKED[i % len(ASKED)]
        family = FAMILIES[i % len(FAMILIES)]
        text = reply(r, family, [p.name for p in pois])
        families[family] += 1
        try:
            got = parse_judge_reply(text, pois)
        except ReplyParseError:
            continue  # the designed outcome for junk: never another exception type
        parsed[family] += 1
        assert [j.poi for j in got] == [p.name for p in pois]
        for j, p in zip(got, pois):
            if j.yes:
                yeses[family] += 1
                assert explicit_yes(text, p.name, p.relation), (family, p, text[:300])
    # the run is not vacuous: every family was tried, and well-formed ones parsed, yes included
    assert set(families) == set(FAMILIES)
    assert parsed["valid"] > N // 50 and yeses["valid"] > N // 100 and yeses["fences"] > 0
    assert sum(parsed.values()) < N  # and most junk was refused


def test_a_reply_that_never_parses_becomes_no_for_every_poi():
    pois = ASKED[-1]
    parser = JudgeReplyParser(pois)
    r = random.Random(3)
    for family in ("prose", "deep", "numbers", "truncated"):
        text = reply(r, family, [p.name for p in pois])
        try:
            parser(text)
            continue
        except ReplyParseError as e:
            fallback = parser.fallback(e)
        assert [(j.poi, j.yes) for j in fallback] == [(p.name, False) for p in pois]


_json = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8)
    | st.sampled_from(["yes", "no", "true", "visible", "crate", "flag"]),
    lambda inner: st.lists(inner, max_size=4)
    | st.dictionaries(st.sampled_from(["pois", "name", "visible", "relation_ok", "relation", "box", "reason"]),
                      inner, max_size=4),
    max_leaves=20)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(value=_json, prose=st.text(max_size=30), cut=st.integers(0, 400))
def test_any_json_value_in_any_prose(value, prose, cut):
    import json

    for text in (json.dumps(value), prose + json.dumps(value) + prose, (prose + json.dumps(value))[:cut]):
        for pois in ASKED[:3]:
            try:
                got = parse_judge_reply(text, pois)
            except ReplyParseError:
                continue
            for j, p in zip(got, pois):
                assert not j.yes or explicit_yes(text, p.name, p.relation), text


@pytest.mark.parametrize("text", [
    '{"pois": [{"name": "crate", "visible": ' + "9" * 5000 + ', "relation_ok": true}]}',  # beyond int digits
    "[" * 5000 + "]" * 5000,  # deeper than Python's recursion limit
    '{"visible": NaN, "relation_ok": Infinity}',  # not JSON
    '{"visible": true, "relation_ok": true, "box": [' + "1" * 400 + ', 0, 1, 1], "best_view": 0}',
    "x" * 200_000,  # far longer than any judge reply
    '{"pois": [{"name": "crate", "visible": true, "relation_ok": true}, '
    '{"name": "crate", "visible": false, "relation_ok": false}]}',  # answered twice, differently
])
def test_hostile_replies_are_parse_errors_or_safe(text):
    try:
        got = parse_judge_reply(text, [POI("crate", "over")])
    except ReplyParseError:
        return
    assert all(not j.yes or explicit_yes(text, j.poi, "over") for j in got)
    assert all(j.box is None for j in got) or text.count("1" * 400) == 0  # a giant box number is no box
