"""Retry waits, backoff and the key holder of the openai backend (vlmplan.vlm.openai_retry)."""

from __future__ import annotations

import copy
import pickle
import random
import time

import pytest

from vlmplan.vlm.openai_retry import Secret, backoff_s, one_line, retry_after_s, server_message


def test_retry_after_parsing():
    assert retry_after_s({"retry-after": "2"}) == 2.0
    assert retry_after_s({"retry-after-ms": "250", "retry-after": "9"}) == 0.25
    assert retry_after_s({"retry-after": "soon"}) is None and retry_after_s({}) is None
    import email.utils

    when = email.utils.formatdate(time.time() + 30, usegmt=True)
    assert 25 < retry_after_s({"retry-after": when}) <= 31


def test_backoff_is_exponential_capped_and_honours_the_server():
    rng = random.Random(0)
    for attempt in range(8):
        wait = backoff_s(attempt, None, 1.0, 30.0, rng)
        assert 0.5 * min(30.0, 2.0 ** attempt) <= wait <= min(30.0, 2.0 ** attempt)
    assert 2.0 <= backoff_s(0, 2.0, 1.0, 30.0, rng) <= 2.2
    assert backoff_s(0, 10_000.0, 1.0, 30.0, rng) <= 660.0  # a server's wait is capped at 10 minutes


def test_secret_never_shows_itself():
    s = Secret("sk-abc")
    assert s.reveal() == "sk-abc" and "sk-abc" not in repr(s) + str(s) + f"{s}"
    assert copy.copy(s) is s and copy.deepcopy(s) is s
    with pytest.raises(TypeError, match="not picklable"):
        pickle.dumps(s)


def test_error_lines():
    class E(Exception):
        body = {"error": {"message": "Invalid image"}}

    assert server_message(E("x")) == "Invalid image" and server_message(ValueError("plain")) == "plain"
    assert one_line("a\n  b\tc") == "a b c" and one_line("x" * 400).endswith("...")
