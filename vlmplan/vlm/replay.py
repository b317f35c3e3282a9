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
        if not self.path.exists():
            raise VlmError(f"replay transcript not found: {self.path}")
        lines = self.path.read_text().splitlines()
        try:
            header = json.loads(lines[0]) if lines else {}
            entries = [json.loads(x) for x in lines[1:] if x.strip()]
        except json.JSONDecodeError as e:
            raise VlmError(f"replay transcript {self.path} is not JSON lines: {e}") from None
        if header.get("transcript") != 1 or "backend" not in header:
            raise VlmError(f"replay transcript {self.path} lacks its header line "
                           '{"transcript": 1, "backend": ...}')
        self.original = header["backend"]
        self.answers = {e["key"]: e["reply"] for e in entries}
        self.spec = f"replay:{self.path}"
        self.image_size = int(header.get("image_size", 512))

    @property
    def backend_id(self) -> str:
        return self.original

    def complete(self, prompt: Prompt) -> tuple[str, dict]:
        key = prompt.key(self.backend_id)
        if key not in self.answers:
            lines = prompt.text.splitlines() or [""]
            # the line that names the query: the POIs asked, or the request to extract
            head = next((x for x in lines if x.startswith(("POIs to judge", "Now the real request"))), lines[-1])
            raise ReplayMiss(f"transcript {self.path.name} has no answer for this {prompt.kind} query "
                             f"(key {key[:12]}; {head[:120]})")
        return self.answers[key], {}
