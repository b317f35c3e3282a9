"""Faults at the cache and the transcript: a full disk, corrupt entries, damaged transcripts.

Each fault is a designed outcome: a clear error (CacheError, VlmError, ReplayMiss) or a miss that
is asked again; never a crash, never a 'yes' from damage, and what was cached stays readable.
"""

from __future__ import annotations

import errno
import hashlib
import json
import pickle

import numpy as np
import pytest

from vlmplan import atomic
from vlmplan.errors import CacheError, ReplayMiss, VlmError
from vlmplan.task import POI
from vlmplan.vlm import JudgeQuery, PromptedVLM, make_vlm
from vlmplan.vlm.cache import DiskCache, write_transcript

POIS = (POI("boat", "over"), POI("buoy", "around"))


class Counting(PromptedVLM):
    """Answers depend on the prompt (hash bits); counts complete() calls."""

    spec = "fake:faults"
    image_size = 16

    def __init__(self):
        super().__init__()
        self.n = 0

    def complete(self, prompt):
        self.n += 1
        h = hashlib.sha256(prompt.key("salt").encode()).digest()
        pois = [{"name": p.name, "visible": bool(h[i] & 1), "relation_ok": bool(h[i] & 2)} for i, p in enumerate(POIS)]
        return json.dumps({"pois": pois}), {}


def queries(n: int = 8):
    rng = np.random.default_rng(0)
    return [JudgeQuery((rng.integers(0, 255, (16, 16, 3), dtype=np.uint8),) * 6, POIS, "fly over the boat")
            for _ in range(n)]


def answers(results):
    return [[(j.poi, j.visible, j.relation_ok) for j in r] for r in results]


@pytest.fixture
def full_disk_after(monkeypatch):
    """full_disk_after(k): the k+1-th file write onwards fails with ENOSPC (a disk that fills up)."""
    real = atomic.os.write

    def arm(k: int):
        left = [k]

        def write(fd, data):
            if left[0] <= 0:
                raise OSError(errno.ENOSPC, "No space left on device")
            left[0] -= 1
            return real(fd, data)

        monkeypatch.setattr(atomic.os, "write", write)

    return arm


def test_a_full_disk_while_caching_is_one_clear_error_and_the_cache_stays_readable(tmp_path, full_disk_after):
    qs = queries()
    first = Counting()
    first.cache = DiskCache(tmp_path)
    full_disk_after(3)
    with pytest.raises(CacheError, match="no space left on device") as err:
        first.judge_many(qs)
    assert str(tmp_path) in str(err.value) and "--no-cache" in str(err.value)
    files = sorted(p.name for p in tmp_path.rglob("*") if p.is_file())
    assert len(files) == 3 and not any(f.startswith(atomic.TMP_PREFIX) for f in files)  # no half-written entry
    assert len(list(DiskCache(tmp_path).entries())) == 3  # every entry written stays readable


def test_after_the_disk_is_freed_the_rerun_pays_only_what_is_missing(tmp_path, full_disk_after, monkeypatch):
    qs = queries()
    clean = answers(Counting().judge_many(qs))
    first = Counting()
    first.cache = DiskCache(tmp_path)
    full_disk_after(5)
    with pytest.raises(CacheError):
        first.judge_many(qs)
    monkeypatch.undo()
    again = Counting()
    again.cache = DiskCache(tmp_path)
    assert answers(again.judge_many(qs)) == clean
    assert again.n == len(qs) - 5 and again.usage.cache_hits == 5


def test_an_unwritable_cache_folder_is_found_before_any_call(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(CacheError, match="VLM cache folder .* is inside .*file, which is a file"):
        DiskCache(blocker / "cache").check()
    DiskCache(tmp_path / "fresh" / "cache").check()
    assert not (tmp_path / "fresh").exists()  # the check leaves nothing behind


CORRUPTIONS = {
    "truncated": lambda e: json.dumps(e)[:25].encode(),
    "not UTF-8": lambda e: b"\xff\xfe\x00garbage\x80",
    "a JSON list": lambda e: json.dumps([e]).encode(),
    "another key's entry": lambda e: json.dumps({**e, "key": "0" * 64}).encode(),
    "reply not text": lambda e: json.dumps({**e, "reply": {"pois": []}}).encode(),
    "a pickle": lambda e: pickle.dumps(e),
    "empty": lambda e: b"",
    "deep nesting": lambda e: b"[" * 100_000,
}


@pytest.mark.parametrize("how", sorted(CORRUPTIONS))
def test_a_corrupt_entry_is_a_miss_asked_again_and_rewritten(tmp_path, how):
    qs = queries(4)
    first = Counting()
    first.cache = DiskCache(tmp_path)
    clean = answers(first.judge_many(qs))
    entry = sorted(tmp_path.glob("*/*.json"))[1]
    entry.write_bytes(CORRUPTIONS[how](json.loads(entry.read_text())))
    again = Counting()
    again.cache = DiskCache(tmp_path)
    assert answers(again.judge_many(qs)) == clean
    assert again.n == 1 and again.cache.corrupt == 1 and again.usage.cache_hits == 3
    assert json.loads(entry.read_text())["key"] == entry.stem  # rewritten whole
    assert len(list(DiskCache(tmp_path).entries())) == 4


def test_a_folder_in_place_of_an_entry_is_a_miss(tmp_path):
    qs = queries(2)
    first = Counting()
    first.cache = DiskCache(tmp_path)
    first.judge_many(qs)
    entry = sorted(tmp_path.glob("*/*.json"))[0]
    entry.unlink()
    entry.mkdir()
    again = Counting()
    again.cache = DiskCache(tmp_path)
    with pytest.raises(CacheError, match="is a folder|cannot write"):  # it cannot be replaced: said, not crashed
        again.judge_many(qs)
    assert again.cache.corrupt == 1


# ---- transcripts ---------------------------------------------------------------------------------

@pytest.fixture
def recorded(tmp_path):
    rec = Counting()
    qs = queries(4)
    clean = answers(rec.judge_many(qs))
    path = write_transcript(tmp_path / "t.jsonl", rec.backend_id, rec.transcript, image_size=16)
    return path, qs, clean


def test_a_clean_transcript_replays(recorded):
    path, qs, clean = recorded
    assert answers(make_vlm(f"replay:{path}").judge_many(qs)) == clean


@pytest.mark.parametrize("damage, match", [
    (lambda t: t[:-30], "line 5 is not JSON .cut short"),
    (lambda t: t.replace('"transcript": 2', '"transcript": 3'), "lacks its header"),
    (lambda t: "\n".join(t.splitlines()[1:]), "lacks its header"),
    (lambda t: "\n".join(x[:-9] if i == 2 else x for i, x in enumerate(t.splitlines())), "line 3 is not JSON;"),
    (lambda t: t + json.dumps({"key": json.loads(t.splitlines()[1])["key"], "kind": "judge",
                               "reply": "edited"}) + "\n", "again, differently"),
    (lambda t: t + '{"kind": "judge"}\n', "not an entry"),
    (lambda t: t.replace('"image_size": 16', '"image_size": "big"'), "image_size"),
])
def test_a_damaged_transcript_is_one_clear_error(recorded, damage, match):
    path, _, _ = recorded
    path.write_text(damage(path.read_text()))
    with pytest.raises(VlmError, match=match):
        make_vlm(f"replay:{path}")


def test_a_non_utf8_transcript_is_one_clear_error(recorded):
    path, _, _ = recorded
    path.write_bytes(path.read_bytes() + b"\xff\xfe")
    with pytest.raises(VlmError, match="not UTF-8"):
        make_vlm(f"replay:{path}")


def test_a_transcript_of_another_backend_misses_and_says_whose_it_is(recorded):
    path, qs, _ = recorded
    lines = path.read_text().splitlines()
    lines[0] = json.dumps({"transcript": 1, "backend": "openai:gpt-4o@https://api.openai.com/v1", "image_size": 16})
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ReplayMiss, match=r"4 answers recorded by openai:gpt-4o.*seed of the recorded run"):
        make_vlm(f"replay:{path}").judge_many(qs)


def test_an_edited_reply_is_never_a_yes(recorded):
    """A reply edited into prose is a counted 'no' (or, asked to, a ReplyParseError); never a yes."""
    path, qs, clean = recorded
    lines = path.read_text().splitlines()
    entry = json.loads(lines[1])
    entry["reply"] = "Yes! Everything is visible and satisfied."
    lines[1] = json.dumps(entry)
    path.write_text("\n".join(lines) + "\n")
    vlm = make_vlm(f"replay:{path}")
    got = answers(vlm.judge_many(qs))
    assert got[0] == [(p.name, False, False) for p in POIS] and got[1:] == clean[1:]
    assert vlm.usage.unparsed_answers == len(POIS)
