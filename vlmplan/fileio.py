"""Reading small JSON / YAML files (tasks, configs) with one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

MAX_MAPPING_BYTES = 10_000_000
"""Task and config files larger than this are refused (they are a few hundred bytes)."""


def read_mapping_file(path: str | Path, error: type[Exception], what: str):
    """The parsed content of a .json, .yaml or .yml file; ``error(...)`` if missing or malformed.

    YAML is read with ``yaml.safe_load`` (no object construction) and JSON with ``json.loads``:
    a file is data, never code.
    """
    path = Path(path)
    if not path.exists():
        raise error(f"{what} file not found: {path}")
    if path.is_dir():
        raise error(f"{what} file {path} is a folder; give the JSON or YAML file")
    suffix = path.suffix.lower()
    if suffix not in (".json", ".yaml", ".yml"):
        raise error(f"{what} file {path} must end in .json, .yaml or .yml")
    try:
        size = path.stat().st_size
        if size > MAX_MAPPING_BYTES:
            raise error(f"{what} file {path} is {size:,} bytes; a {what} file is a small JSON or YAML mapping")
        raw = path.read_bytes()
    except OSError as e:
        raise error(f"cannot read {what} file {path}: {e.strerror or e}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise error(f"{what} file {path} is not UTF-8 text (byte {e.start}); save it as UTF-8") from None
    if not text.strip():
        return None  # empty: the caller says what it needed
    try:
        if suffix in (".yaml", ".yml"):
            import yaml

            return yaml.safe_load(text)
        return json.loads(text)
    except Exception as e:  # json and yaml raise several types (and RecursionError on deep nesting)
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise error(f"cannot parse {what} file {path}: {first[:200]}") from None
