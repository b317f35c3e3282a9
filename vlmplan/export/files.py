"""Files: format dispatch, reading plan.json and writing the exported file."""

from __future__ import annotations

import inspect
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

from .. import atomic
from ..errors import ExportError
from .csv_json import to_csv, to_json
from .qgc import to_qgc
from .tello import to_tello

Format = Literal["csv", "qgc", "tello", "json"]
FORMATS: tuple[str, ...] = ("csv", "qgc", "tello", "json")
SUFFIXES: dict[str, str] = {"csv": ".csv", "qgc": ".plan", "tello": ".tello.txt", "json": ".export.json"}

_EXPORTERS: dict[str, Callable[..., Any]] = {"csv": to_csv, "qgc": to_qgc, "tello": to_tello, "json": to_json}


def _render(fmt: str, plan: Mapping[str, Any], options: Mapping[str, Any]) -> str:
    fn = _EXPORTERS[fmt]
    valid = [p for p in inspect.signature(fn).parameters if p != "plan"]
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise ExportError(f"unknown option(s) {', '.join(unknown)} for format {fmt!r}; "
                          f"valid: {', '.join(valid) if valid else '(none)'}")
    result = fn(plan, **options)
    if fmt == "qgc":
        return json.dumps(result, indent=4, allow_nan=False) + "\n"
    if fmt == "tello":
        return "\n".join(result) + "\n"
    return result


def read_plan(path: str | Path) -> dict[str, Any]:
    """Read a plan.json file into a dict (ExportError if missing or not JSON)."""
    path = Path(path)
    try:
        return json.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise ExportError(f"plan file not found: {path}") from None
    except IsADirectoryError:
        raise ExportError(f"{path} is a folder; give the plan.json inside it") from None
    except (OSError, ValueError, RecursionError) as err:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        first = str(err).splitlines()[0][:120] if str(err) else type(err).__name__
        raise ExportError(f"cannot read plan file {path} ({first}): it is not a complete plan.json; "
                          "plan again or restore it") from None


def export_plan(
    plan_or_path: Mapping[str, Any] | str | Path,
    fmt: Format,
    out: str | Path | None = None,
    **options: Any,
) -> str | Path:
    """Export a plan (dict, or path to a plan.json) as ``fmt``: "csv", "qgc", "tello" or "json".

    Writes ``out`` and returns its path. ``out`` may be a directory (the file is then named after
    the plan file, or ``plan``, with suffix ``.csv`` / ``.plan`` / ``.tello.txt`` one command per
    line / ``.export.json``). With ``out=None``: a path input is exported next to itself with that
    name; a dict input is not written and the file's text is returned instead. ``options`` go to
    the format's function (:func:`to_qgc`'s origin, ...); unknown ones raise :class:`ExportError`.
    """
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; valid formats: {', '.join(FORMATS)}")
    src = None if isinstance(plan_or_path, Mapping) else Path(plan_or_path)
    plan = read_plan(src) if src is not None else plan_or_path
    text = _render(fmt, plan, options)
    if out is None and src is None:
        return text
    stem = src.name.removesuffix(".json") if src is not None else "plan"
    if out is None:
        target = src.with_name(stem + SUFFIXES[fmt])
    else:
        target = Path(out)
        if target.is_dir():
            target = target / (stem + SUFFIXES[fmt])
    atomic.write_text(target, text)  # complete or absent; OutputError names the cause
    return target
