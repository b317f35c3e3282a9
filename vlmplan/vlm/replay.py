"""``replay:FILE``: answers from a recorded transcript, with no key or weights, on any machine.

A transcript is JSON lines: a header ``{"transcript": 2, "backend": "<original spec>"}`` then
``{"key", "kind", "reply"}`` per call, with ``asked`` (what the prompt's image shows, in words)
and ``images`` (its thumbnail, base64 PNG) for judge prompts. The prompts are rebuilt as the
original run built them; their keys name what was asked (the scene's render identity and the
camera poses to a millimetre, vlmplan.vlm.types.Prompt.key), not the pixels, so a transcript
recorded on one machine replays on another whose renders differ in last bits. Each hit's image
is compared with the recorded thumbnail: a scene that changed since is a ReplayMiss saying so,
never a reply for another picture. A query the transcript lacks is a ReplayMiss naming it.
Version 1 transcripts (keys that hash the pixels) still replay where the pixels match.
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
from .types import OnParseFailure, Prompt, images_agree


class ReplayVLM(PromptedVLM):
    """Answers from a transcript (see the module docstring)."""

    def __init__(self, path: str | Path, on_parse_failure: OnParseFailure = "no"):
        super().__init__(on_parse_failure)
        self.path = Path(path)
        self.original, self.answers, self.image_size, self.images = read_transcript(self.path)
        self.spec = f"replay:{self.path}"

    @property
    def backend_id(self) -> str:
        return self.original

    def complete(self, prompt: Prompt) -> tuple[str, dict]:
        key = prompt.key(self.backend_id)
        if key not in self.answers:  # a transcript recorded before keys named what was asked
            key = next((k for k in (prompt.pixel_key(self.backend_id),) if k in self.answers), key)
        if key in self.answers:
            agree, worst = images_agree(prompt, self.images.get(key))
            if not agree:
                raise ReplayMiss(f"transcript {self.path.name}: the recorded image for this {prompt.kind} query "
                                 f"(key {key[:12]}) differs from this render in {100 * worst:.0f}% of its "
                                 "thumbnail's pixels: the scene's geometry or colours changed since the recording; "
                                 "replay on the recorded scene")
        else:
            lines = prompt.text.splitlines() or [""]
            # the line that names the query: the POIs asked, or the request to extract
            head = next((x for x in lines if x.startswith(("POIs to judge", "Now the real request"))), lines[-1])
            raise ReplayMiss(f"transcript {self.path.name} ({len(self.answers)} answers recorded by "
                             f"{self.original}) has no answer for this {prompt.kind} query (key {key[:12]}; "
                             f"{head[:120]}); replay with the scene, request or task, config and seed of the "
                             "recorded run")
        return self.answers[key], {}


def read_transcript(path: Path) -> tuple[str, dict[str, str], int, dict[str, list[str]]]:
    """(original backend id, {key: reply}, image size, {key: recorded thumbnails}) from a
    transcript file (version 1 or 2, vlmplan.vlm.cache.TRANSCRIPT_VERSION); VlmError naming the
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
    if not isinstance(header, dict) or header.get("transcript") not in (1, 2) or not isinstance(header.get("backend"), str):
        raise VlmError(f"replay transcript {path} lacks its header line "
                       '{"transcript": 1, "backend": ...} (is it a transcript written by vlmplan?)')
    answers: dict[str, str] = {}
    images: dict[str, list[str]] = {}
    for n, e in rows[1:]:
        if not (isinstance(e, dict) and isinstance(e.get("key"), str) and isinstance(e.get("reply"), str)):
            raise VlmError(f"replay transcript {path} line {n} is not an entry "
                           '{"key": ..., "kind": ..., "reply": ...}; was it edited?')
        if answers.get(e["key"], e["reply"]) != e["reply"]:
            raise VlmError(f"replay transcript {path} line {n} answers key {e['key'][:12]} again, differently; "
                           "was it edited or concatenated from two runs?")
        answers[e["key"]] = e["reply"]
        if isinstance(e.get("images"), list) and all(isinstance(b, str) for b in e["images"]):
            images[e["key"]] = e["images"]
    size = header.get("image_size", 512)
    if isinstance(size, bool) or not isinstance(size, int) or not 8 <= size <= 8192:
        raise VlmError(f"replay transcript {path}: image_size must be a whole number of pixels, got {size!r}")
    return header["backend"], answers, size, images
