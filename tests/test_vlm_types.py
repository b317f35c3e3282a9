"""The shared VLM types (vlmplan.vlm.types): cache keys that never change, usage accounting."""

from __future__ import annotations

import threading

import numpy as np

from vlmplan.task import POI
from vlmplan.vlm import Judgement, JudgeQuery, Prompt, Usage
from vlmplan.vlm.types import ON_PARSE_FAILURE, image_sha, png_bytes

IMG = (np.arange(4 * 5 * 3) % 251).astype(np.uint8).reshape(4, 5, 3)


def test_keys_are_those_of_earlier_versions():
    """Digests computed with the code before the vlm/ layout change (vlm/base.py at 3713a79):
    disk caches and replay transcripts written then stay valid."""
    assert image_sha(IMG) == "c6bca15e68171d2fef7b8f1a6c1143e09aa73bf3f054306decf0809f780e3008"
    p = Prompt("system text", "user text", (IMG, IMG[::-1].copy()))
    assert p.key("backend:x") == "aa804f34923a6c97d572386a4c7913cfca5825379c68f75dcf9948a623414874"
    assert Prompt("", "", ()).key("") == "709e80c88487a2411e1ee4dfb9f22a861492d20c4765150c0c794abd70f8147c"


def test_key_covers_backend_texts_images_not_kind():
    base = Prompt("s", "t", (IMG,))
    keys = {base.key("a"), base.key("b"), Prompt("s2", "t", (IMG,)).key("a"), Prompt("s", "t2", (IMG,)).key("a"),
            Prompt("s", "t", (IMG[:2],)).key("a"), Prompt("s", "t", ()).key("a")}
    assert len(keys) == 6
    assert Prompt("s", "t", (IMG,), kind="extract").key("a") == base.key("a")
    assert image_sha(IMG.astype(np.float64)) == image_sha(IMG)  # hashed as uint8


def test_usage_fields_add_and_to_dict():
    u = Usage()
    d = u.to_dict()
    assert set(d) == {"calls", "cache_hits", "images", "prompt_tokens", "completion_tokens", "seconds",
                      "parse_failures", "retries", "cost_usd", "api_retries", "unparsed_answers", "rounds"}
    assert not any(d.values())

    def work():
        for _ in range(1000):
            u.add(calls=1, seconds=0.5)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert u.calls == 4000 and u.seconds == 2000.0


def test_judgement_and_query():
    assert Judgement("boat", True, True).yes and not Judgement("boat", True, False).yes
    q = JudgeQuery((IMG,), (POI("boat", "over"),), "fly over the boat")
    assert q.pois[0].relation == "over" and q.position is None
    assert ON_PARSE_FAILURE == ("raise", "no")


def test_png_bytes_round_trip():
    import io

    from PIL import Image

    assert np.array_equal(np.asarray(Image.open(io.BytesIO(png_bytes(IMG)))), IMG)
