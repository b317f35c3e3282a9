"""Checking a frozen dataclass config against its own type hints and a table of allowed ranges.

:func:`check_fields` walks a config (nested dataclasses included), checks every value against
the field's annotation (``int``, ``float``, ``bool``, ``str``, ``Literal[...]``, ``tuple[...]``,
unions, ``None``, classes) and against a range rule, and raises one ConfigError naming the field
by its dotted path, what it must be and what it got::

    config.roadmap.n_samples must be an integer >= 1, got 0

Numbers are strict: ``True`` is not an integer, ``"3"`` is not a number, and floats must be
finite. JSON and YAML lists arrive as tuples (see ``PlanConfig.from_dict``); lists are accepted
for tuple fields too.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from .errors import ConfigError

MAX_SEED = 2**32 - 1
"""Seeds are integers in [0, MAX_SEED] (plan seeds, roadmap seeds, soak seeds)."""


@dataclass(frozen=True)
class Rule:
    """An allowed range for one field."""

    ok: Callable[[object], bool]
    """True when the (type-checked) value is allowed."""
    text: str
    """What the value must be, for the message ('>= 1', 'in (0, 1]')."""


def _num(x: float) -> str:
    return str(x) if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def at_least(lo: float) -> Rule:
    return Rule(lambda v: v >= lo, f">= {_num(lo)}")


def above(lo: float) -> Rule:
    return Rule(lambda v: v > lo, f"> {_num(lo)}")


def one_of(valid) -> Rule:
    valid = tuple(valid)
    return Rule(lambda v: v in valid, "one of " + ", ".join(map(str, valid)))


def between(lo: float, hi: float, open_lo: bool = False, open_hi: bool = False) -> Rule:
    def ok(v) -> bool:
        return (v > lo if open_lo else v >= lo) and (v < hi if open_hi else v <= hi)

    return Rule(ok, f"in {'(' if open_lo else '['}{_num(lo)}, {_num(hi)}{')' if open_hi else ']'}")


def each(rule: Rule) -> Rule:
    """The rule for every element of a tuple value."""
    return Rule(lambda v: all(rule.ok(x) for x in v), f"numbers each {rule.text}")


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_number(v) -> bool:
    return (_is_int(v) or isinstance(v, float)) and math.isfinite(v)


def matches(value, hint) -> bool:
    """True when ``value`` fits the type annotation ``hint``."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is type(None) or hint is None:
        return value is None
    if origin in (typing.Union, types.UnionType):
        return any(matches(value, a) for a in args)
    if origin is typing.Literal:
        return any(value == a and type(value) is type(a) for a in args)
    if origin is tuple or hint is tuple:
        if not isinstance(value, (tuple, list)):
            return False
        if not args:
            return True
        if len(args) == 2 and args[1] is Ellipsis:
            return all(matches(v, args[0]) for v in value)
        return len(value) == len(args) and all(matches(v, a) for v, a in zip(value, args))
    if hint is int:
        return _is_int(value)
    if hint is float:
        return _is_number(value)
    if hint is bool:
        return isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True  # an annotation this checker does not know: accept


def describe(hint) -> str:
    """The annotation in words: 'an integer', 'a number or null', 'one of "batched", "per_poi"'."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if hint is type(None) or hint is None:
        return "null"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(dict.fromkeys(describe(a) for a in args))
    if origin is typing.Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin is tuple or hint is tuple:
        if not args or (len(args) == 2 and args[1] is Ellipsis):
            return "a list"
        inner = set(describe(a) for a in args)
        kind = inner.pop() if len(inner) == 1 else "values"
        return f"a list of {len(args)} {kind.removeprefix('an ').removeprefix('a ')}s"
    return {int: "an integer", float: "a number", bool: "true or false", str: "a string"}.get(
        hint, f"a {getattr(hint, '__name__', hint)}")


def check_fields(obj, where: str, rules: Mapping[str, Rule] = {}) -> None:
    """ConfigError for the first field of the dataclass ``obj`` (nested ones included) whose value
    does not fit its annotation or its rule; ``rules`` maps dotted field paths below ``obj``
    ('roadmap.n_samples') to their :class:`Rule`."""
    _check(obj, where, "", rules)


def _check(obj, where: str, prefix: str, rules: Mapping[str, Rule]) -> None:
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        path = prefix + f.name
        hint = hints.get(f.name, object)
        if dataclasses.is_dataclass(value) and not isinstance(value, type) and dataclasses.is_dataclass(hint):
            _check(value, where, path + ".", rules)
            continue
        if not matches(value, hint):
            raise ConfigError(f"{where}.{path} must be {describe(hint)}, got {value!r}")
        rule = rules.get(path)
        if rule is not None and value is not None and not rule.ok(value):
            raise ConfigError(f"{where}.{path} must be {rule.text}, got {value!r}")
