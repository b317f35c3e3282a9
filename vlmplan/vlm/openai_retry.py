"""What the openai backend needs to retry politely and to fail clearly, without leaking the key.

* :func:`retry_after_s`: the wait a server asks for (``retry-after-ms``, ``Retry-After`` in
  seconds or as an HTTP date);
* :func:`backoff_s`: exponential backoff with jitter, or the server's wait when it gives one;
* :class:`Secret`: the API key, which never shows itself in ``repr``/``str``, pickles or copies;
* :func:`server_message`, :func:`one_line`: an error body as one short line for an ApiError.

Stdlib only; the ``openai`` SDK is not imported here.
"""

from __future__ import annotations

import email.utils
import math
import random
import time


def retry_after_s(headers) -> float | None:
    """Seconds a server asks us to wait (``retry-after-ms``, ``Retry-After`` seconds or date)."""
    if headers is None:
        return None
    try:
        ms = headers.get("retry-after-ms")
        if ms is not None:
            return max(0.0, float(ms) / 1000.0)
        value = headers.get("retry-after")
    except (AttributeError, TypeError, ValueError):
        return None
    if value is None:
        return None
    try:
        s = float(value)
        return max(0.0, s) if math.isfinite(s) else None
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return max(0.0, when.timestamp() - time.time())


def backoff_s(attempt: int, retry_after: float | None, base_s: float, cap_s: float,
              rng: random.Random) -> float:
    """Seconds to wait before retry ``attempt`` (0-based): the server's ``retry_after`` (capped
    at 10 minutes, plus up to 10 % jitter), else ``base_s * 2**attempt`` capped at ``cap_s``,
    times a random factor in [0.5, 1]."""
    if retry_after is not None:
        return min(retry_after, 600.0) * rng.uniform(1.0, 1.1)
    return min(cap_s, base_s * 2 ** attempt) * rng.uniform(0.5, 1.0)


class Secret:
    """A string that never shows itself in repr/str."""

    __slots__ = ("_value",)

    def __init__(self, value: str):
        self._value = value

    def reveal(self) -> str:
        return self._value

    def __repr__(self) -> str:
        return "'***'"

    __str__ = __repr__

    def __reduce__(self):
        raise TypeError("an API key is not picklable; make the backend again with make_vlm")

    def __copy__(self):
        return self

    def __deepcopy__(self, memo):
        return self


def server_message(e) -> str:
    """The message of an SDK error: the body's ``error.message`` when the server sent one."""
    body = getattr(e, "body", None)
    if isinstance(body, dict):
        err = body.get("error", body)
        if isinstance(err, dict) and err.get("message"):
            return str(err["message"])
        if isinstance(err, str):
            return err
    return str(getattr(e, "message", "") or e)


def one_line(text: str, limit: int = 300) -> str:
    """``text`` with its whitespace collapsed, cut at ``limit`` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit] + "..."
