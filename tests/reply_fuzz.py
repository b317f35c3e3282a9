"""A seeded generator of hostile judge replies, and an independent reading of what an explicit yes is.

``replies(n, seed, names)`` yields ``n`` reply texts drawn from nine families: well-formed answers
with random values, random JSON (nested junk with the judge's keys), prose, well-formed answers cut
at a random point or mutated (characters inserted, deleted, cut), fenced blocks (several, broken,
unterminated), unicode (zero-width, bidi, surrogates' neighbours, NUL), giant numbers and deep
nesting.

``explicit_yes(text, poi)`` decides, without the parser, whether ``text`` holds an explicit yes for
``poi``: some JSON object anywhere in it (any position, any depth) that is that POI's answer (its
``name`` is the POI's, or it has no name) with ``visible`` an explicit yes and, unless the POI's
relation is ``arbitrary``, a relation key that is an explicit yes too. Explicit yes values are
``true``, the number 1 and the words the prompt allows (yes, y, true, t, 1, visible, satisfied, ok,
correct; any case, a trailing '.' or '!').
"""

from __future__ import annotations

import json
import random
import re

YES_WORDS = {"yes", "y", "true", "t", "1", "visible", "satisfied", "ok", "correct"}
REL_KEYS = ("relation_ok", "relation", "satisfied", "relation_satisfied")
KEYS = ("pois", "name", "visible", "relation_ok", "relation", "satisfied", "relation_satisfied", "reason",
        "best_view", "box", "task", "answer", "yes")
NAMES = ("crate", "water tank", "flag", "Crate", "WATER-TANK", "crate ", "flag!", "tank", "", "crates")
WORDS = ("yes", "no", "Yes.", "NO!", "true", "false", "visible", "not visible", "maybe", "satisfied", "ok",
         "correct", "incorrect", "y", "n", "1", "0", "t", "f", "unsure", "probably", "definitely yes", "YES",
         "yes yes", "nope", "affirmative", "si", "ja", "oui", "是", "はい", "✓", "✔ yes", " yes ", "yes\n")
UNICODE = ("\u200b", "\u202e", "\ufeff", "e\u0301", "🚁", "ℽ", "\U0010ffff", "\ud7ff", "ＹＥＳ", "ｙｅｓ", "\x00", "\x1b[31m")
NUMBERS = (0, 1, -1, 2, 0.5, 1.0, 0.0, -0.0, 1e308, 10**30, 10**400, 1e-320, 0.9999999999999999, 1.0000000000000002)


def _scalar(r: random.Random):
    k = r.random()
    if k < 0.3:
        return r.choice(WORDS)
    if k < 0.45:
        return r.choice((True, False, None))
    if k < 0.7:
        return r.choice(NUMBERS)
    if k < 0.85:
        return "".join(r.choice(UNICODE + tuple("abcyesno ")) for _ in range(r.randint(0, 12)))
    return r.choice(NAMES)


def _junk(r: random.Random, depth: int = 0):
    k = r.random()
    if depth > 4 or k < 0.4:
        return _scalar(r)
    if k < 0.7:
        return {r.choice(KEYS + tuple(WORDS)): _junk(r, depth + 1) for _ in range(r.randint(0, 5))}
    return [_junk(r, depth + 1) for _ in range(r.randint(0, 4))]


def _value(r: random.Random):
    return r.choice((True, False)) if r.random() < 0.5 else _scalar(r)


def _answer(r: random.Random, names) -> dict:
    name = r.choice(names) if names and r.random() < 0.7 else r.choice(NAMES)
    a = {"name": name, "visible": _value(r), r.choice(REL_KEYS): _value(r)}
    if r.random() < 0.15:
        a.pop("name")
    if r.random() < 0.3:
        a.pop("visible")
    if r.random() < 0.3:
        a["box"] = [r.choice(NUMBERS) for _ in range(r.choice((3, 4, 4, 5)))]
    if r.random() < 0.3:
        a["best_view"] = r.choice(("-Z", "+X", 3, 7, "top", None, 10**50))
    if r.random() < 0.2:
        a["reason"] = _junk(r)
    return a


def _valid(r: random.Random, names=()) -> str:
    if names and r.random() < 0.6:  # one answer per asked POI, in any order, with yes/no-ish values
        pois = [{"name": n, "visible": r.choice((True, False, "yes", "no", 1, 0, "Yes.", r.choice(WORDS))),
                 r.choice(REL_KEYS): r.choice((True, False, "yes", "no", r.choice(WORDS)))} for n in names]
        r.shuffle(pois)
    else:
        pois = [_answer(r, names) for _ in range(r.randint(1, 3))]
    shape = r.random()
    if shape < 0.5:
        body = json.dumps({"pois": pois}, ensure_ascii=r.random() < 0.5)
    elif shape < 0.8:
        body = json.dumps(pois)
    else:
        body = json.dumps(pois[0])
    if r.random() < 0.5:
        body = f"{r.choice(('Looking at the views.', 'Answer:', ''))}\n```{r.choice(('json', 'JSON', ''))}\n{body}\n```"
    return body


def _prose(r: random.Random) -> str:
    return " ".join(r.choice(WORDS + ("the", "crate", "is", "from", "above", "{", "}", "[", "]", '"visible":',
                                      "```", "json", ":", ","))
                    for _ in range(r.randint(0, 40)))


def _numbers(r: random.Random) -> str:
    big = r.choice(("9" * 5000, "1" + "0" * 4400, "1e999", "-1e999", "NaN", "Infinity", "-Infinity", "1E400",
                    "0." + "0" * 5000 + "1"))
    return f'{{"pois": [{{"name": "crate", "visible": {big}, "relation_ok": {r.choice(("true", big))}}}]}}'


def _deep(r: random.Random) -> str:
    n = r.choice((50, 500, 990, 1200, 5000, 20000))
    opener, closer = r.choice((("[", "]"), ('{"a":', "}"), ('{"pois":', "}")))
    tail = closer * (n if r.random() < 0.7 else r.randint(0, n))
    return opener * n + r.choice(('"yes"', "true", "1", "")) + tail


def _fences(r: random.Random, names) -> str:
    parts = []
    for _ in range(r.randint(1, 4)):
        inner = r.choice((_valid(r, names), json.dumps(_junk(r)), _prose(r), "{", '{"pois": ['))
        fence = r.choice(("```json\n", "```\n", "```JSON", "``", "~~~\n"))
        parts.append(fence + inner + r.choice(("\n```", "", "```", "\n``")))
    return "\n".join(parts)


def _mutate(r: random.Random, text: str) -> str:
    if not text:
        return text
    for _ in range(r.randint(1, 4)):
        i = r.randrange(len(text) + 1)
        k = r.random()
        if k < 0.4:
            text = text[:i]  # truncation
        elif k < 0.7:
            text = text[:i] + r.choice(UNICODE + ("{", "}", "[", "]", '"', "\\", ",", "yes", "true")) + text[i:]
        else:
            j = min(len(text), i + r.randint(1, 8))
            text = text[:i] + text[j:]
    return text


FAMILIES = ("valid", "json", "prose", "truncated", "mutated", "fences", "unicode", "numbers", "deep")


def reply(r: random.Random, family: str, names=()) -> str:
    """One reply of ``family``; ``names``: the POIs asked (used most of the time, so many replies parse)."""
    if family == "valid":
        return _valid(r, names)
    if family == "json":
        return json.dumps(_junk(r), ensure_ascii=r.random() < 0.5)
    if family == "prose":
        return _prose(r)
    if family == "truncated":
        t = _valid(r, names)
        return t[:r.randrange(len(t) + 1)]
    if family == "mutated":
        return _mutate(r, _valid(r, names))
    if family == "fences":
        return _fences(r, names)
    if family == "unicode":
        t = _valid(r, names)
        return "".join(c + (r.choice(UNICODE) if r.random() < 0.1 else "") for c in t)
    if family == "numbers":
        return _numbers(r)
    return _deep(r)


def replies(n: int, seed: int = 0, names=()):
    """``n`` (family, text) pairs, reproducibly."""
    r = random.Random(seed)
    for i in range(n):
        family = FAMILIES[i % len(FAMILIES)] if r.random() < 0.5 else r.choice(FAMILIES)
        yield family, reply(r, family, names)


# ---- the independent reading ----------------------------------------------------------------------

def is_yes_value(v) -> bool:
    if isinstance(v, bool):
        return v
    if isinstance(v, (int, float)):
        return v == 1
    if isinstance(v, str):
        return v.strip().lower().rstrip(".!") in YES_WORDS
    return False


def _objects(value):
    """Every dict inside a decoded JSON value, at any depth (iteratively)."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, dict):
            yield v
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)


def _norm(name) -> str:
    return re.sub(r"[^a-z0-9]+", " ", str(name).lower()).strip()


def decoded_values(text: str):
    """Every JSON value that decodes at some '{' or '[' of ``text``."""
    dec = json.JSONDecoder()
    for m in re.finditer(r"[\[{]", text):
        try:
            value, _ = dec.raw_decode(text, m.start())
        except (ValueError, RecursionError):
            continue
        yield value


def explicit_yes(text: str, name: str, relation: str) -> bool:
    for value in decoded_values(text):
        for d in _objects(value):
            if "name" in d and _norm(d["name"]) != _norm(name):
                continue
            if not is_yes_value(d.get("visible")):
                continue
            if relation == "arbitrary" or any(is_yes_value(d.get(k)) for k in REL_KEYS if k in d):
                return True
    return False
