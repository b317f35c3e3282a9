"""``replay:FILE``: answers from a recorded transcript, with no key or weights, on any machine.

A transcript is JSON lines: a header ``{"transcript": 2, "backend": "<original spec>"}`` then
``{"key", "kind", "reply"}`` per call, with ``asked`` (what the prompt's image shows, in words)
and ``images`` (its thumbnail, base64 PNG) for judge prompts. The prompts are rebuilt as the
original run built them; their keys name what was asked (the scene's render identity and the
camera poses to a millimetre, vlmplan.vlm.types.Prompt.key), not the pixels, so a transcript
recorded on one machine replays on another whose renders differ in last bits. Each hit's image
is compared with the recorded thumbnail: a scene that changed since is a ReplayMiss saying so,
never a reply for another picture. A photo of the flown camera (vlmplan.flown_check), whose pose
comes out of an optimisation, also hits the same question recorded from within a centimetre
(:meth:`ReplayVLM._nearby_photo`). A query the transcript lacks is a ReplayMiss naming it.
Version 1 transcripts (keys that hash the pixels) still replay where the pixels match.
Transcripts come from ``Plan.vlm_transcript`` (written by Plan.save as transcript.jsonl) or
``DiskCache.export_transcript``. Replies are looked up one prompt at a time (:meth:`complete`,
the simplest hook of the shared call loop in vlmplan.vlm.calls); parsing, accounting and the
``on_parse_failure`` policy are those of every prompted backend.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import numpy as np

from ..errors import ReplayMiss, VlmError
from .base import PromptedVLM
from .types import OnParseFailure, Prompt, images_agree


class ReplayVLM(PromptedVLM):
    """Answers from a transcript (see the module docstring)."""

    def __init__(self, path: str | Path, on_parse_failure: OnParseFailure = "no"):
        super().__init__(on_parse_failure)
        self.path = Path(path)
        self.original, self.answers, self.image_size, self.images, self.asked = read_transcript(self.path)
        self.spec = f"replay:{self.path}"

    @property
    def backend_id(self) -> str:
        return self.original

    def complete(self, prompt: Prompt) -> tuple[str, dict]:
        key = prompt.key(self.backend_id)
        if key not in self.answers:  # a transcript recorded before keys named what was asked
            key = next((k for k in (prompt.pixel_key(self.backend_id),) if k in self.answers), key)
        if key not in self.answers:  # a flown-camera photo, its pose a hair off the recorded one
            key = self._nearby_photo(prompt) or key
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


    def _nearby_photo(self, prompt: Prompt) -> str | None:
        """The recorded key of the same question about one photo (vlmplan.flown_check) whose camera
        stood within :data:`PHOTO_POSITION_MM` and :data:`PHOTO_ROTATION` of this one, or None.
        A flown pose comes out of the trajectory optimisation, so another machine's last bits move
        it by far less than a millimetre, which can still tip its millimetre rounding; six-view
        prompts stand at roadmap nodes and never need this. The thumbnail check still applies."""
        if len(prompt.asked) != 1:
            return None
        mine = photo_pose(prompt.asked[0])
        if mine is None:
            return None
        best, best_d = None, None
        for key, asked in self.asked.items():
            theirs = photo_pose(asked[0]) if len(asked) == 1 else None
            if theirs is None or theirs[0] != mine[0]:
                continue
            dp, dr = float(np.abs(theirs[1] - mine[1]).max()), float(np.abs(theirs[2] - mine[2]).max()) * 1e-6
            if dp > PHOTO_POSITION_MM or dr > PHOTO_ROTATION:
                continue
            if dataclasses.replace(prompt, asked=(asked[0],)).key(self.backend_id) != key:
                continue  # another question (POIs, request, prompt text) about a photo from there
            if best_d is None or dp < best_d:
                best, best_d = key, dp
        return best


PHOTO_POSITION_MM = 10
"""Replay: a photo prompt hits a recorded one whose camera stood this many millimetres away at most."""
PHOTO_ROTATION = 1e-3
"""... and whose rotation matrix differs by at most this much in any entry."""
_POSE = re.compile(r"^(.*composite of 1 at \d+px; \S+ fov [\d.]+ \d+x\d+) at_mm \[([-\d, ]+)\] R_1e6 \[([-\d, ]+)\]$")


def photo_pose(asked: str):
    """(the words before the pose, position (3,) mm, rotation (9,) x 1e6) of a one-photo prompt's
    ``asked`` (vlmplan.vlm.prompts.views_asked), or None for anything else."""
    m = _POSE.match(asked)
    if m is None:
        return None
    pos = np.array([int(x) for x in m.group(2).split(",")], float)
    rot = np.array([int(x) for x in m.group(3).split(",")], float)
    return (m.group(1), pos, rot) if len(pos) == 3 and len(rot) == 9 else None


def read_transcript(path: Path) -> tuple[str, dict[str, str], int, dict[str, list[str]], dict[str, list[str]]]:
    """(original backend id, {key: reply}, image size, {key: recorded thumbnails}, {key: what its
    images showed}) from a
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
    asked: dict[str, list[str]] = {}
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
        if isinstance(e.get("asked"), list) and all(isinstance(a, str) for a in e["asked"]):
            asked[e["key"]] = e["asked"]
    size = header.get("image_size", 512)
    if isinstance(size, bool) or not isinstance(size, int) or not 8 <= size <= 8192:
        raise VlmError(f"replay transcript {path}: image_size must be a whole number of pixels, got {size!r}")
    return header["backend"], answers, size, images, asked
