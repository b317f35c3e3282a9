"""Checks before work: what a run needs is verified before its first render or (paid) VLM call.

The command line runs these before planning, so a mistake costs seconds, not a computed plan or
a bill: an unwritable ``--out`` fails before the scene is even loaded, a full or read-only cache
folder, a server that does not answer, a rejected or expired key and a model the server does not
serve fail before the first render. (Keys missing altogether, model and adapter directories and
segmenter weights are checked when the judge and the segmenter are made, which the command line
also does before planning.)
"""

from __future__ import annotations

from pathlib import Path

from .atomic import check_writable
from .errors import OutputError


def check_output_folder(path: str | Path, what: str = "output folder") -> Path:
    """``path`` as a Path once a folder can be written there (OutputError naming the cause)."""
    return check_writable(path, f"output folder ({what})" if what.startswith("--") else what)


def check_output_file(path: str | Path, what: str = "output file") -> Path:
    """``path`` as a Path once a file can be written there: not a folder, its folder writable."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{what} {path} is a folder; give a file name (e.g. {path / 'results.csv'})")
    check_writable(path.parent if str(path.parent) else Path("."), f"folder of {what} {path}")
    return path


def check_judge(vlm) -> None:
    """The judge can work: its disk cache (if any) can be written, and a judge with a server
    (``openai:``) reaches it with a key it accepts and a model it serves (``vlm.check()``)."""
    cache = getattr(vlm, "cache", None)
    if cache is not None and hasattr(cache, "check"):
        cache.check()
    check = getattr(vlm, "check", None)
    if callable(check):
        check()
