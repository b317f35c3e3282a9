"""``replay:FILE``: answers from a recorded transcript, bit for bit, with no key or weights.

A transcript is JSON lines: a header ``{"transcript": 1, "backend": "<original spec>"}`` then
``{"key", "kind", "reply"}`` per call. The prompts are rebuilt exactly as the original run
built them, so the keys match; a query the transcript lacks is a ReplayMiss naming it.
Transcripts come from ``Plan.vlm_transcript`` (written by Plan.save as transcript.jsonl) or
``DiskCache.export_transcript``. Replies are looked up one prompt at a time (:meth:`complete`,
the simplest hook of the shared call loop in vlmplan.vlm.calls); parsing, accounting and the
``on_parse_failure`` policy are those of every prompted backend.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ReplayMiss, VlmError
from .base import PromptedVLM
from .types import OnParseFailure, Prompt


class ReplayVLM(PromptedVLM):
    """Answers from a transcript (see the module docstring)."""

    def __init__(self, path: str | Path, on_parse_failure: OnParseFailure = "no"):
        super().__init__(on_parse_failure)
        self.path = Path(path)
        self.original, self.answers, self.image_size = read_transcript(self.path)
        self.spec = f"replay:{self.path}"

    @property
    def backend_id(self) -> str:
        return self.original

    def complete(self, prompt: Prompt) -> tuple[str, dict]:
        key = prompt.key(self.backend_id)
        if key not in self.answers:
            lines = prompt.text.splitlines() or [""]
            # the line that names the query: the POIs asked, or the request to extract
            head = next((x for x in lines if x.startswith(("POIs to judge", "Now the real request"))), lines[-1])
            raise ReplayMiss(f"transcript {self.path.name} ({len(self.answers)} answers recorded by "
                             f"{self.original}) has no answer for this {prompt.kind} query (key {key[:12]}; "
                             f"{head[:120]}); replay with the scene, request or task, config and seed of the "
                             "recorded run")
        return self.answers[key], {}


def read_transcript(path: Path) -> tuple[str, dict[str, str], int]:
    """(original backend id, {key: reply}, image size) from a transcript file; VlmError naming the
    file, the line and what is wrong (missing, not UTF-8, not JSON lines, no header, an entry
    without key or reply, a key answered twice differently). Plain JSON only: never evaluated."""
    if not path.exists():
        raise VlmError(f"replay transcript not found: {path}")
    if path.is_dir():
        raise VlmError(f"replay transcript {path} is a folder; give its transcript.jsonl")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise VlmError(f"replay transcript {path} is not UTF-8 text (byte {e.start}); was it edited?") from None
    except OSError as e:
        raise VlmError(f"cannot read replay transcript {path}: {e.strerror or e}") from None
    lines = text.splitlines()
    rows = []
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rows.append((n, json.loads(line)))
        except (ValueError, RecursionError):
            cut = " (cut short: the recording was interrupted or the file truncated)" if n == len(lines) else ""
            raise VlmError(f"replay transcript {path} is not JSON lines: line {n} is not JSON{cut}; record it "
                           "again or delete that line") from None
    header = rows[0][1] if rows else None
    if not isinstance(header, dict) or header.get("transcript") != 1 or not isinstance(header.get("backend"), str):
        raise VlmError(f"replay transcript {path} lacks its header line "
                       '{"transcript": 1, "backend": ...} (is it a transcript written by vlmplan?)')
    answers: dict[str, str] = {}
    for n, e in rows[1:]:
        if not (isinstance(e, dict) and isinstance(e.get("key"), str) and isinstance(e.get("reply"), str)):
            raise VlmError(f"replay transcript {path} line {n} is not an entry "
                           '{"key": ..., "kind": ..., "reply": ...}; was it edited?')
        if answers.get(e["key"], e["reply"]) != e["reply"]:
            raise VlmError(f"replay transcript {path} line {n} answers key {e['key'][:12]} again, differently; "
                           "was it edited or concatenated from two runs?")
        answers[e["key"]] = e["reply"]
    size = header.get("image_size", 512)
    if isinstance(size, bool) or not isinstance(size, int) or not 8 <= size <= 8192:
        raise VlmError(f"replay transcript {path}: image_size must be a whole number of pixels, got {size!r}")
    return header["backend"], answers, size
