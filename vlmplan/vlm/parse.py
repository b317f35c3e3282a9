"""Parsing VLM replies: JSON fenced or surrounded by prose, yes/no synonyms, strictly.

Anything that does not give a clear answer for every asked POI raises ReplyParseError. A parse
failure is never read as a 'yes'.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

from ..errors import ReplyParseError, TaskError
from ..task import POI, Task
from .types import Judgement

_TRUE = {"yes", "y", "true", "t", "1", "visible", "satisfied", "ok", "correct"}
_FALSE = {"no", "n", "false", "f", "0", "not visible", "invisible", "unsatisfied", "not satisfied", "incorrect"}
_FENCE = re.compile(r"```(?:json|JSON)?\s*(.*?)```", re.S)
MAX_REPLY_CHARS = 100_000
"""Longer replies are refused unread (a judge reply is a few hundred characters; 1024 tokens at most)."""
_MAX_CANDIDATES = 16
"""Balanced {...} / [...] spans tried per opener before giving up (bounds the work on junk)."""
_JSON_ERRORS = (ValueError, RecursionError)
"""What json.loads raises on bad input: JSONDecodeError (a ValueError), ValueError for integers
beyond Python's digit limit, RecursionError for very deep nesting."""


def _loads(text: str):
    """json.loads, but without NaN / Infinity (not JSON) and with only the errors of bad input."""
    return json.loads(text, parse_constant=_no_constant)


def _no_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def extract_json(text: str):
    """The first JSON object or array in ``text`` (fenced block, or the first balanced {...} or
    [...], whichever opens first). An opener that is never closed means a truncated reply.
    Anything else that is not JSON (giant numbers, NaN, nesting deeper than Python's recursion
    limit, more than MAX_REPLY_CHARS characters) raises ReplyParseError, never another error."""
    if not isinstance(text, str) or not text.strip():
        raise ReplyParseError("empty reply", str(text))
    if len(text) > MAX_REPLY_CHARS:
        raise ReplyParseError(f"reply is {len(text):,} characters; a judge reply is at most "
                              f"{MAX_REPLY_CHARS:,}", text)
    for block in _FENCE.findall(text):
        try:
            return _loads(block.strip())
        except _JSON_ERRORS:
            continue
    pairs = sorted((("{", "}"), ("[", "]")), key=lambda oc: text.find(oc[0]) % (len(text) + 1))
    for opener, closer in pairs:  # a bare list is not mistaken for its first element
        start = text.find(opener)
        tries = 0
        while start != -1 and tries < _MAX_CANDIDATES:
            tries += 1
            end = _balanced_end(text, start, opener, closer)
            if end is None:  # never closed: truncated; its complete inner parts are no answer
                raise ReplyParseError(f"truncated JSON in reply (an unclosed {opener!r})", text)
            try:
                return _loads(text[start:end + 1])
            except _JSON_ERRORS:
                start = text.find(opener, start + 1)
    raise ReplyParseError("no JSON object in reply", text)


MAX_DEPTH = 64
"""Deeper nesting is refused (a judge reply nests three levels)."""
_SPECIAL = re.compile(r'[][{}"\\]')


def _balanced_end(text: str, start: int, opener: str, closer: str) -> int | None:
    """Index of the bracket closing the one at ``start`` (strings and escapes respected), None if
    it never closes; ReplyParseError beyond MAX_DEPTH. Jumps between special characters only."""
    depth, in_str, esc, last = 0, False, False, -2
    for m in _SPECIAL.finditer(text, start):
        i, c = m.start(), m.group()
        if in_str:
            if esc and i == last + 1:
                esc = False
            elif c == "\\":
                esc, last = True, i
            elif c == '"':
                in_str = False
            else:
                esc = False
        elif c == '"':
            in_str, esc = True, False
        elif c == opener:
            depth += 1
            if depth > MAX_DEPTH:
                raise ReplyParseError(f"JSON nested deeper than {MAX_DEPTH} levels in reply", text)
        elif c == closer:
            depth -= 1
            if depth == 0:
                return i
    return None


def to_bool(value, what: str, raw: str) -> bool:
    """A strict boolean from true/false, yes/no and synonyms; anything else raises."""
    if isinstance(value, bool):
        return value
    if isinstance(value, (int, float)) and value in (0, 1):
        return bool(value)
    if isinstance(value, str):
        v = value.strip().lower().rstrip(".!")
        if v in _TRUE:
            return True
        if v in _FALSE:
            return False
    raise ReplyParseError(f"{what} is not a yes/no answer ({value!r})", raw)


def _norm(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", " ", str(name).lower()).strip()


def parse_judge_reply(text: str, pois: Sequence[POI]) -> list[Judgement]:
    """One Judgement per asked POI, in the order asked.

    Accepted shapes: ``{"pois": [{"name", "visible", "relation_ok", "reason"}, ...]}``, a bare
    list of those, or (for a single POI) one such object without "name".
    """
    data = extract_json(text)
    if isinstance(data, dict) and "pois" in data:
        items = data["pois"]
    elif isinstance(data, list):
        items = data
    elif isinstance(data, dict) and len(pois) == 1:
        items = [{"name": pois[0].name, **data}]
    else:
        raise ReplyParseError("reply JSON has no 'pois' list", text)
    if not isinstance(items, list):
        raise ReplyParseError("'pois' is not a list", text)
    by_name = {}
    for it in items:
        if not isinstance(it, dict):
            raise ReplyParseError("a POI answer is not an object", text)
        name = it.get("name", pois[0].name if len(pois) == 1 else None)
        if name is None:
            raise ReplyParseError("a POI answer has no 'name'", text)
        key = _norm(name)
        if key in by_name and by_name[key] != it:
            raise ReplyParseError(f"reply answers POI {str(name)[:60]!r} twice, differently", text)
        by_name[key] = it
    out = []
    for i, p in enumerate(pois):
        it = by_name.get(_norm(p.name))
        if it is None and len(items) == len(pois) and "name" not in items[i]:
            it = items[i]
        if it is None:
            raise ReplyParseError(f"reply does not answer POI {p.name!r}", text)
        if "visible" not in it:
            raise ReplyParseError(f"answer for {p.name!r} lacks 'visible'", text)
        visible = to_bool(it["visible"], f"'visible' for {p.name!r}", text)
        rel_key = next((k for k in ("relation_ok", "relation", "satisfied", "relation_satisfied") if k in it), None)
        if rel_key is None:
            if p.relation != "arbitrary":
                raise ReplyParseError(f"answer for {p.name!r} lacks 'relation_ok'", text)
            relation_ok = True
        else:
            relation_ok = to_bool(it[rel_key], f"'relation_ok' for {p.name!r}", text)
        best = _view_index(it.get("best_view"))
        box = parse_box(it.get("box")) if best is not None else None
        out.append(Judgement(p.name, visible, relation_ok, str(it.get("reason", ""))[:500], text, best, box))
    return out


@dataclass(frozen=True)
class JudgeReplyParser:
    """:func:`parse_judge_reply` bound to the POIs of one judge prompt, and the answers that stand
    in for a reply that never parses (:meth:`fallback`: a 'no' per POI, never a 'yes')."""

    pois: tuple[POI, ...]

    def __call__(self, text: str) -> list[Judgement]:
        return parse_judge_reply(text, self.pois)

    def fallback(self, error: ReplyParseError) -> list[Judgement]:
        """One 'no' per POI (not visible, relation not satisfied), naming the parser's complaint."""
        reason = f"unparseable reply: {getattr(error, 'message', str(error))}"
        return [Judgement(p.name, False, False, reason, error.raw) for p in self.pois]


def parse_box(value) -> tuple[float, float, float, float] | None:
    """(x0, y0, x1, y1) fractions from a judge's box, or None for anything that is not four finite
    numbers in [0, 1] spanning a non-empty box (a bad box is no box, not a failed reply). Boxes in
    0-1000 units (Qwen2.5-VL's habit) are scaled to fractions."""
    if not isinstance(value, (list, tuple)) or len(value) != 4:
        return None
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return None
    try:
        b = [float(v) for v in value]
    except OverflowError:  # an integer beyond any float
        return None
    if not all(math.isfinite(v) for v in b):
        return None
    if max(b) > 1.0 and max(b) <= 1000.0 and min(b) >= 0.0:
        b = [v / 1000.0 for v in b]
    if min(b) < 0.0 or max(b) > 1.0:
        return None
    x0, x1 = sorted((b[0], b[2]))
    y0, y1 = sorted((b[1], b[3]))
    if x1 - x0 <= 0 or y1 - y0 <= 0:
        return None
    return (x0, y0, x1, y1)


def _view_index(best) -> int | None:
    from ..render import VIEW_NAMES

    if isinstance(best, int) and 0 <= best < 6:
        return best
    if isinstance(best, str) and best.strip().upper() in VIEW_NAMES:
        return VIEW_NAMES.index(best.strip().upper())
    return None


def parse_task_reply(text: str) -> Task:
    """A Task from ``{"ordered": [...], "unordered": [...]}`` (prose and fences around it are fine)."""
    data = extract_json(text)
    if isinstance(data, dict) and "task" in data and isinstance(data["task"], dict):
        data = data["task"]
    try:
        return Task.from_dict(data)
    except (TaskError, TypeError, ValueError, RecursionError) as e:
        raise ReplyParseError(f"extraction reply is not a task ({str(e)[:200]})", text) from None
