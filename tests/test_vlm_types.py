"""The shared VLM types (vlmplan.vlm.types): cache keys that never change and name what was asked,
the thumbnail check, usage accounting."""

from __future__ import annotations

import threading

import numpy as np

from vlmplan.task import POI
from vlmplan.vlm import Judgement, JudgeQuery, Prompt, Usage
from vlmplan.vlm.types import ON_PARSE_FAILURE, image_sha, png_bytes

IMG = (np.arange(4 * 5 * 3) % 251).astype(np.uint8).reshape(4, 5, 3)


def test_keys_are_those_of_earlier_versions():
    """Digests computed with the code before the vlm/ layout change (vlm/base.py at 3713a79):
    disk caches and replay transcripts written then stay valid. Exact on every machine by
    construction: what is hashed is text and uint8 images made by integer arithmetic, no float."""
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


# ---- keys that name what was asked, and the thumbnail check -----------------------------------

def test_a_key_names_what_was_asked_not_the_pixels():
    """With ``asked``, the pixels do not enter the key (another CPU's last bits may flip an edge
    pixel); what was asked does. Without it (an image of unknown origin) the key is the pixel key."""
    other = IMG.copy()
    other[0, 0, 0] ^= 1
    a = Prompt("s", "t", (IMG,), asked=("scene x at_mm [1, 2, 3]",))
    assert a.key("b") == Prompt("s", "t", (other,), asked=a.asked).key("b")
    assert a.key("b") != Prompt("s", "t", (IMG,), asked=("scene x at_mm [1, 2, 4]",)).key("b")
    assert a.key("b") != a.pixel_key("b")
    assert Prompt("s", "t", (IMG,)).key("b") == Prompt("s", "t", (IMG,)).pixel_key("b")
    assert Prompt("s", "t", (other,)).key("b") != Prompt("s", "t", (IMG,)).key("b")


def test_views_asked_rounds_poses_to_a_millimetre(toy_scene):
    from vlmplan.render import six_views
    from vlmplan.vlm.prompts import views_asked, views_image

    p = np.array([1.0, -2.0, 3.0])
    base = views_asked(six_views(toy_scene, p, 16), 16)
    assert base is not None and "at_mm [1000, -2000, 3000]" in base and toy_scene.render_identity in base
    assert views_asked(six_views(toy_scene, p + 1e-7, 16), 16) == base
    assert views_asked(six_views(toy_scene, p + [0.002, 0, 0], 16), 16) != base
    assert views_asked(six_views(toy_scene, p, 16), 32) != base  # another image size
    assert views_asked([views_image(six_views(toy_scene, p, 16), 16)], 16) is None  # pixels only


def _scene_image(seed: int = 0) -> np.ndarray:
    """A 256 x 384 picture with a few flat rectangles, like a render."""
    rng = np.random.default_rng(seed)
    img = np.full((256, 384, 3), 120, np.uint8)
    for _ in range(6):
        y, x = rng.integers(0, 200), rng.integers(0, 320)
        img[y:y + 50, x:x + 60] = rng.integers(0, 255, 3)
    return img


def test_a_thumbnail_agrees_with_last_bit_changes_and_not_with_another_picture():
    from vlmplan.vlm.types import images_agree

    img = _scene_image()
    recorded = Prompt("s", "t", (img,)).thumbnails
    flipped = img.copy()
    flipped[np.random.default_rng(1).integers(0, 256, 40), np.random.default_rng(2).integers(0, 384, 40)] ^= 0xFF
    assert images_agree(Prompt("s", "t", (flipped,)), recorded)[0]  # 40 edge pixels flipped
    moved = np.roll(img, 12, axis=1)  # the picture shifted by 12 px: another viewpoint or a moved scene
    ok, worst = images_agree(Prompt("s", "t", (moved,)), recorded)
    assert not ok and worst > 0.02
    assert not images_agree(Prompt("s", "t", (_scene_image(5),)), recorded)[0]
    assert images_agree(Prompt("s", "t", (img,)), None) == (True, 0.0)  # nothing recorded: an older entry
    assert not images_agree(Prompt("s", "t", (img, img)), recorded)[0]  # another number of images
