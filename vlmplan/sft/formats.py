"""SFT records as chat messages: HF chat for Qwen2.5-VL (what ``sft-train`` reads) and OpenAI
vision fine-tuning JSONL.

Both carry the judge prompt exactly as the toolkit sends it at inference (vlmplan.vlm.hf's
``format_prompt`` and vlmplan.vlm.openai's ``messages``): a system turn, a user turn with the
prompt text followed by the composite image, and the ground-truth reply as the assistant turn.

* ``hf.jsonl``: one full record per line (``id``, ``scene``, ``position``, ``poi``, ``object``,
  ``relation``, ``label``, ``visible``, ``images``, ...) with ``messages`` in the HF / TRL
  convention: ``{"role": "user", "content": [{"type": "text", "text": ...}, {"type": "image",
  "image": "images/<scene>/0000_composite.png"}]}``, image paths relative to the data directory.
* ``openai.jsonl``: ``{"messages": [...]}`` per line and nothing else (OpenAI's file format), the
  image as a PNG data URL (``image_url`` part, ``detail: high`` as the openai: backend sends it);
  line *i* is record *i* of ``labels.jsonl``.
* ``labels.jsonl``: the records without their prompt texts (always written).
"""

from __future__ import annotations

import base64
import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Literal

from .data import SftRecord

Format = Literal["hf", "openai", "both"]
FORMATS: tuple[str, ...] = ("hf", "openai", "both")
FILES = {"hf": "hf.jsonl", "openai": "openai.jsonl", "labels": "labels.jsonl"}


def formats_of(fmt: str) -> tuple[str, ...]:
    """('hf',), ('openai',) or both; an unknown name is a ValueError naming the valid ones."""
    if fmt not in FORMATS:
        raise ValueError(f"unknown format {fmt!r}; valid: {', '.join(FORMATS)}")
    return ("hf", "openai") if fmt == "both" else (fmt,)


def hf_messages(record: SftRecord) -> list[dict]:
    """System, user (text, then the composite image by path), assistant (the answer)."""
    return [{"role": "system", "content": record.system},
            {"role": "user", "content": [{"type": "text", "text": record.user},
                                         {"type": "image", "image": record.composite}]},
            {"role": "assistant", "content": record.answer}]


def openai_messages(record: SftRecord, data_dir: Path, detail: str | None = "high") -> list[dict]:
    """The openai: backend's messages (system, user text + image_url data URL) plus the answer."""
    png = (Path(data_dir) / record.composite).read_bytes()
    part = {"url": "data:image/png;base64," + base64.b64encode(png).decode("ascii")}
    if detail is not None:
        part["detail"] = detail
    return [{"role": "system", "content": record.system},
            {"role": "user", "content": [{"type": "text", "text": record.user},
                                         {"type": "image_url", "image_url": part}]},
            {"role": "assistant", "content": record.answer}]


def hf_line(record: SftRecord) -> dict:
    return {**record.meta(), "messages": hf_messages(record)}


def write_records(records: Sequence[SftRecord], data_dir: Path, fmt: Format = "hf") -> dict[str, str]:
    """Write labels.jsonl and the chosen formats under ``data_dir``; {kind: file name}."""
    data_dir = Path(data_dir)
    written = {"labels": FILES["labels"]}
    _write_jsonl(data_dir / FILES["labels"], (r.meta() for r in records))
    for f in formats_of(fmt):
        if f == "hf":
            _write_jsonl(data_dir / FILES["hf"], (hf_line(r) for r in records))
        else:
            _write_jsonl(data_dir / FILES["openai"], ({"messages": openai_messages(r, data_dir)} for r in records))
        written[f] = FILES[f]
    return written


def read_jsonl(path: Path) -> list[dict]:
    """The objects of a JSON-lines file (blank lines skipped)."""
    with open(path, encoding="utf-8") as fh:
        return [json.loads(line) for line in fh if line.strip()]


def prompt_parts(messages: Sequence[dict]) -> tuple[str, str, list[str], str]:
    """(system, user text, image paths, answer) of an HF chat record's messages."""
    by_role = {m["role"]: m["content"] for m in messages}
    missing = [r for r in ("system", "user", "assistant") if r not in by_role]
    if missing:
        raise ValueError(f"record messages lack the {', '.join(missing)} turn(s)")
    user = by_role["user"]
    if isinstance(user, str):
        return _text(by_role["system"]), user, [], _text(by_role["assistant"])
    text = "".join(c.get("text", "") for c in user if c.get("type") == "text")
    images = [c["image"] for c in user if c.get("type") == "image"]
    return _text(by_role["system"]), text, images, _text(by_role["assistant"])


def _text(content) -> str:
    if isinstance(content, str):
        return content
    return "".join(c.get("text", "") for c in content if c.get("type") == "text")


def _write_jsonl(path: Path, rows: Iterable[dict]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        for row in rows:
            fh.write(json.dumps(row) + "\n")
    tmp.replace(path)


__all__ = ["Format", "FORMATS", "FILES", "formats_of", "hf_messages", "openai_messages", "hf_line", "write_records",
           "read_jsonl", "prompt_parts"]
