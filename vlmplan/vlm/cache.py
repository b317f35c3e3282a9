"""A disk cache of VLM replies, so nothing paid for is lost and interrupted runs resume.

Key: backend id + prompt texts + what each image shows (vlmplan.vlm.types.Prompt.key: the scene's
render identity and the camera poses to a millimetre, not the pixels), with each image's
thumbnail stored beside the reply and compared on a hit, so a cache filled on one machine answers
on another and never for a scene that has changed. One small JSON file
per reply, written atomically (vlmplan.atomic) as soon as the reply arrives, so a crash loses at
most the calls in flight. ``export_transcript`` writes the entries of one backend as a replay
transcript.

Faults, by design:

* an entry that cannot be used (truncated, not JSON, not UTF-8, the wrong shape, another key's
  content, a folder in its place, unreadable) is a miss, counted in :attr:`DiskCache.corrupt`:
  the prompt is asked again and the entry rewritten; it is never a crash and never a 'yes';
* entries are plain JSON, read with ``json.loads`` only: never unpickled or evaluated;
* a write that fails (a full disk, a quota, a read-only folder) raises CacheError naming the
  folder and the cause; the temporary file is removed and every entry already there stays
  readable (a rerun with space, ``VLMPLAN_CACHE`` elsewhere or ``--no-cache`` goes on).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..atomic import TMP_PREFIX, check_writable, write_text
from ..errors import CacheError, OutputError
from .types import Prompt, images_agree

TRANSCRIPT_VERSION = 2
"""1: keys hashed the images' pixels; 2: keys name what was asked (vlmplan.vlm.types.Prompt.key),
entries keep the images' thumbnails. Both replay."""


def default_cache_dir() -> Path:
    """$VLMPLAN_CACHE, else ~/.cache/vlmplan."""
    env = os.environ.get("VLMPLAN_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "vlmplan"


class DiskCache:
    """Reply store under ``root`` (created on first write)."""

    def __init__(self, root: str | Path | None = None):
        self.root = Path(root) if root is not None else default_cache_dir()
        self.hits = 0
        self.misses = 0
        self.corrupt = 0
        """Entries found but unusable (each also a miss)."""
        self.stale = 0
        """Entries whose recorded image disagrees with the prompt's (each also a miss)."""

    def _path(self, key: str) -> Path:
        return self.root / key[:2] / f"{key}.json"

    def check(self) -> Path:
        """CacheError unless the cache folder can be written (checked before a run's first call)."""
        try:
            return check_writable(self.root, "VLM cache folder")
        except OutputError as e:
            raise CacheError(f"{e} (set VLMPLAN_CACHE to another folder, or pass --no-cache)") from None

    def get(self, key: str, prompt: Prompt | None = None, pixel_key: str | None = None) -> str | None:
        """The cached reply for ``key`` (else, for an entry written before keys named what was
        asked, for ``pixel_key``), or None (a miss) when there is none, it is unusable, or its
        recorded image disagrees with ``prompt``'s (the scene changed since: counted in
        :attr:`stale`)."""
        for k in dict.fromkeys(x for x in (key, pixel_key) if x):
            try:
                data = json.loads(self._path(k).read_bytes().decode("utf-8"))
            except FileNotFoundError:
                continue
            except (OSError, ValueError, RecursionError):  # unreadable, a folder, not UTF-8, not JSON
                return self._bad()
            if not isinstance(data, dict) or data.get("key") != k or not isinstance(data.get("reply"), str):
                return self._bad()
            if prompt is not None and not images_agree(prompt, data.get("images"))[0]:
                self.misses += 1
                self.stale += 1
                return None
            self.hits += 1
            return data["reply"]
        self.misses += 1
        return None

    def _bad(self) -> None:
        self.misses += 1
        self.corrupt += 1
        return None

    def put(self, key: str, reply: str, backend: str = "", kind: str = "", text: str = "",
            prompt: Prompt | None = None) -> None:
        """Store one reply atomically, with what ``prompt`` asked and its images' thumbnails;
        CacheError (the cache left as it was) if it cannot be written."""
        entry = {"key": key, "backend": backend, "kind": kind, "prompt_head": text[:200], "reply": reply}
        if prompt is not None and prompt.images:
            entry.update(asked=list(prompt.asked), images=list(prompt.thumbnails))
        try:
            write_text(self._path(key), json.dumps(entry))
        except OutputError as e:
            cause = getattr(e, "cause", str(e))
            raise CacheError(f"cannot write the VLM cache in {self.root}: {cause}; replies cached so far are "
                             "kept and a rerun reuses them (free space, set VLMPLAN_CACHE to another folder, "
                             "or pass --no-cache)") from None

    def __len__(self) -> int:
        return sum(1 for _ in self._files())

    def _files(self):
        if not self.root.exists():
            return
        yield from (p for p in sorted(self.root.glob("*/*.json")) if not p.name.startswith(TMP_PREFIX))

    def entries(self, backend: str | None = None):
        """Every usable entry (of ``backend``), as dicts; unusable ones are skipped."""
        for p in self._files():
            try:
                e = json.loads(p.read_bytes().decode("utf-8"))
            except (OSError, ValueError, RecursionError):
                continue
            if not (isinstance(e, dict) and isinstance(e.get("key"), str) and isinstance(e.get("reply"), str)
                    and p.stem == e["key"]):
                continue
            if backend is None or e.get("backend") == backend:
                yield e

    def export_transcript(self, path: str | Path, backend: str, image_size: int = 512) -> Path:
        """Write every cached reply of ``backend`` as a replay transcript (JSON lines)."""
        return write_transcript(path, backend, self.entries(backend), image_size)


def write_transcript(path: str | Path, backend: str, entries, image_size: int = 512) -> Path:
    """Write a replay transcript: a header line, then one {key, kind, reply} per line, with, for
    a judge prompt, what it asked and its image's thumbnail (``asked``, ``images``) when known."""
    lines = [json.dumps({"transcript": TRANSCRIPT_VERSION, "backend": backend, "image_size": int(image_size)})]
    for e in entries:
        row = {"key": e["key"], "kind": e.get("kind", ""), "reply": e["reply"]}
        row.update({k: e[k] for k in ("asked", "images") if isinstance(e.get(k), list)})
        lines.append(json.dumps(row))
    return write_text(path, "\n".join(lines) + "\n")  # complete or absent
