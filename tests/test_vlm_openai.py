"""openai:<model> against a local OpenAI-compatible test server (no network beyond 127.0.0.1)."""

from __future__ import annotations

import asyncio
import base64
import io
import json
import logging
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

sys.path.insert(0, str(Path(__file__).parent))
from vlmplan.testing import FakeOpenAIServer, Reply, image_urls, user_text  # noqa: E402

from vlmplan.errors import ApiError, BackendUnavailable, ReplyParseError  # noqa: E402
from vlmplan.render import six_views  # noqa: E402
from vlmplan.scenes import SceneBuilder  # noqa: E402
from vlmplan.task import POI, Task  # noqa: E402
from vlmplan.vlm import JudgeQuery, make_vlm  # noqa: E402
from vlmplan.vlm import prompts  # noqa: E402
from vlmplan.vlm.cache import DiskCache, write_transcript  # noqa: E402
from vlmplan.vlm.openai import OpenAIVLM, price_per_1m, public_url  # noqa: E402

KEY = "sk-test-SECRET-0123456789abcdef"
SIZE = 64


@pytest.fixture(scope="module")
def scene():
    b = SceneBuilder("toy")
    b.add(trimesh.creation.box((1, 1, 1)), color=(200, 30, 30), object="box")
    b.annotate("box", aliases=("crate",), front=(1, 0, 0))
    return b.build()


@pytest.fixture(scope="module")
def views(scene):
    return six_views(scene, (3.0, 0.0, 1.0), size=SIZE)


@pytest.fixture
def server():
    with FakeOpenAIServer() as s:
        yield s


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch):
    for var in ("OPENAI_API_KEY", "OPENAI_BASE_URL", "OPENAI_ORG_ID", "OPENAI_PROJECT_ID"):
        monkeypatch.delenv(var, raising=False)


def vlm_for(server, **kw) -> OpenAIVLM:
    opts = dict(base_url=server.base_url, api_key=KEY, cache=False, image_size=SIZE, backoff_s=0.01)
    opts.update(kw)
    return make_vlm(opts.pop("spec", "openai:gpt-4o"), **opts)


POIS = (POI("box", "over"), POI("crate", "in_front"))


# ------------------------------------------------------------------ replies parsed


def test_judge_reply_parsed_into_judgements(server, views):
    server.judge_rule = lambda poi, body: (True, poi["relation"] == "over")
    vlm = vlm_for(server)
    out = vlm.judge(views, POIS, request="fly over the box")
    assert [(j.poi, j.visible, j.relation_ok, j.best_view) for j in out] == [
        ("box", True, True, 5), ("crate", True, False, 5)]
    assert out[0].yes and not out[1].yes and out[0].raw.startswith("{")
    u = vlm.usage
    assert (u.calls, u.images, u.prompt_tokens, u.completion_tokens, u.parse_failures) == (1, 1, 100, 20, 0)
    assert u.cost_usd == pytest.approx(100 * 2.50e-6 + 20 * 10e-6)
    assert '"fly over the box"' in user_text(server.requests[0]["body"])


def test_extract_reply_parsed_into_task(server):
    server.task = {"ordered": [{"name": "box", "relation": "over"}],
                   "unordered": [{"name": "crate", "relation": "around"}]}
    vlm = vlm_for(server)
    task = vlm.extract("first fly over the box, also circle the crate", scene_hint=["box"])
    assert isinstance(task, Task)
    assert [(p.name, p.relation) for p in task.pois] == [("box", "over"), ("crate", "around")]
    body = server.requests[0]["body"]
    assert isinstance(body["messages"][1]["content"], str)  # no image: plain text content
    assert vlm.usage.images == 0


def test_per_poi_mode_sends_one_request_per_poi(server, views):
    vlm = vlm_for(server)
    out = vlm.judge(views, POIS, mode="per_poi")
    assert [j.poi for j in out] == ["box", "crate"] and server.calls == 2 and vlm.usage.calls == 2


def test_request_shape_and_images(server, views):
    vlm = vlm_for(server, max_tokens=77)
    vlm.judge(views, POIS[:1])
    body = server.requests[0]["body"]
    assert body["model"] == "gpt-4o" and body["temperature"] == 0 and body["max_tokens"] == 77
    assert "response_format" not in body
    sys_msg, user = body["messages"]
    assert sys_msg == {"role": "system", "content": prompts.JUDGE_SYSTEM}
    assert user["role"] == "user" and user["content"][0]["type"] == "text"
    (img,) = image_urls(body)
    assert img["detail"] == "high" and img["url"].startswith("data:image/png;base64,")
    from PIL import Image

    decoded = np.asarray(Image.open(io.BytesIO(base64.b64decode(img["url"].split(",", 1)[1]))))
    expected = prompts.views_image(views, SIZE)
    assert decoded.shape == expected.shape == (2 * SIZE + 4, 3 * SIZE + 8, 3)
    assert np.array_equal(decoded, expected)  # PNG is lossless
    assert server.requests[0]["headers"]["authorization"] == f"Bearer {KEY}"


def test_jpeg_detail_json_mode_and_resize(server, views):
    vlm = vlm_for(server, image_format="jpeg", jpeg_quality=70, detail="low", json_mode=True, image_size=32)
    vlm.judge(views, POIS[:1])
    body = server.requests[0]["body"]
    assert body["response_format"] == {"type": "json_object"}
    (img,) = image_urls(body)
    assert img["detail"] == "low" and img["url"].startswith("data:image/jpeg;base64,")
    from PIL import Image

    decoded = Image.open(io.BytesIO(base64.b64decode(img["url"].split(",", 1)[1])))
    assert decoded.format == "JPEG" and decoded.size == (3 * 32 + 8, 2 * 32 + 4)
    assert "detail=low" in vlm.backend_id and "jpeg=70" in vlm.backend_id


# ------------------------------------------------------------------ retries and errors


def test_429_retry_after_is_honoured(server, views):
    server.push(Reply.rate_limited(retry_after=1))
    vlm = vlm_for(server)
    out = vlm.judge(views, POIS[:1])
    assert out[0].yes
    t0, t1 = (r["time"] for r in server.requests)
    assert t1 - t0 >= 1.0
    assert vlm.usage.api_retries == 1 and vlm.usage.retries == 0 and vlm.usage.calls == 1


def test_repeated_500s_exhaust_retries(server, views):
    server.push(*[Reply.error(500)] * 4)
    vlm = vlm_for(server, max_retries=3)
    with pytest.raises(ApiError) as e:
        vlm.judge(views, POIS[:1])
    msg = str(e.value)
    assert "HTTP 500" in msg and "gpt-4o" in msg and "4 attempts" in msg and "\n" not in msg
    assert server.calls == 4 and vlm.usage.api_retries == 3 and vlm.usage.calls == 0


def test_503_then_success(server, views):
    server.push(Reply.error(503), Reply.error(502))
    vlm = vlm_for(server)
    assert vlm.judge(views, POIS[:1])[0].yes and vlm.usage.api_retries == 2 and vlm.usage.retries == 0


def test_timeout_is_retried_then_api_error(server, views):
    server.push(Reply.slow(1.0), Reply.slow(1.0))
    vlm = vlm_for(server, timeout_s=0.25, max_retries=1)
    t0 = time.monotonic()
    with pytest.raises(ApiError, match="timed out after 0.25 s after 2 attempts"):
        vlm.judge(views, POIS[:1])
    assert time.monotonic() - t0 < 3 and server.calls == 2 and vlm.usage.api_retries == 1


def test_connection_error_is_retried_then_api_error(views):
    with FakeOpenAIServer() as s:
        url = s.base_url
    vlm = make_vlm("openai:gpt-4o", base_url=url, cache=False, image_size=SIZE, backoff_s=0.01,
                   max_retries=2)
    with pytest.raises(ApiError, match="connection error.*after 3 attempts"):
        vlm.judge(views, POIS[:1])
    assert vlm.usage.api_retries == 2


@pytest.mark.parametrize("status", [401, 403])
def test_key_rejected_without_retries(server, views, status):
    server.push(Reply.error(status, "Incorrect API key provided: sk-tes***cdef"))
    vlm = vlm_for(server)
    with pytest.raises(ApiError, match=f"key rejected \\(HTTP {status}\\)"):
        vlm.judge(views, POIS[:1])
    assert server.calls == 1 and vlm.usage.api_retries == 0


def test_wrong_key_against_a_keyed_server(views):
    with FakeOpenAIServer(api_key="sk-the-right-one") as s:
        vlm = vlm_for(s)
        with pytest.raises(ApiError, match="key rejected"):
            vlm.judge(views, POIS[:1])
        assert s.calls == 1


def test_400_carries_the_server_message(server, views):
    server.push(Reply.error(400, "Invalid image: the data URL is too large"))
    vlm = vlm_for(server)
    with pytest.raises(ApiError, match="HTTP 400.*Invalid image: the data URL is too large"):
        vlm.judge(views, POIS[:1])
    assert server.calls == 1


# ------------------------------------------------------------------ malformed replies


def test_malformed_reply_is_a_parse_failure_never_an_answer(server, views, tmp_path):
    server.push(Reply.malformed(), Reply.malformed('{"pois": [{"name": "other", "visible": true}]}'))
    vlm = vlm_for(server, cache=tmp_path / "c", reparse_retries=1, on_parse_failure="raise")
    with pytest.raises(ReplyParseError):
        vlm.judge(views, POIS[:1])
    assert vlm.usage.parse_failures == 2 and vlm.usage.calls == 2 and server.calls == 2
    assert vlm.usage.retries == 1 and vlm.usage.api_retries == 0 and vlm.usage.unparsed_answers == 0
    assert len(DiskCache(tmp_path / "c")) == 0  # a malformed reply is never cached
    # the next run asks again (and gets a good answer), instead of replaying the bad one forever
    again = vlm_for(server, cache=tmp_path / "c")
    assert again.judge(views, POIS[:1])[0].yes and server.calls == 3


def test_reparse_retry_recovers_and_caches_only_the_good_reply(server, views, tmp_path):
    server.push(Reply.malformed("no JSON here"))
    vlm = vlm_for(server, cache=tmp_path / "c")
    assert vlm.judge(views, POIS[:1])[0].yes
    assert vlm.usage.parse_failures == 1 and vlm.usage.calls == 2 and vlm.usage.retries == 1
    (entry,) = DiskCache(tmp_path / "c").entries()
    assert json.loads(entry["reply"])["pois"][0]["name"] == "box"
    again = vlm_for(server, cache=tmp_path / "c")
    again.judge(views, POIS[:1])
    assert server.calls == 2 and again.usage.cache_hits == 1 and again.usage.calls == 0


def test_reparse_retries_zero_and_extract_failure(server):
    server.push(Reply.malformed("the box, then the crate"))
    vlm = vlm_for(server, reparse_retries=0)
    with pytest.raises(ReplyParseError):
        vlm.extract("fly over the box")
    assert vlm.usage.parse_failures == 1 and server.calls == 1


def test_judge_many_parse_failure_keeps_the_other_answers(server, views, tmp_path):
    server.judge_rule = lambda poi, body: "nope" if poi["name"] == "p2" else (True, True)
    vlm = vlm_for(server, cache=tmp_path / "c", concurrency=4, reparse_retries=0, on_parse_failure="raise")
    queries = [JudgeQuery(tuple(views), (POI(f"p{i}"),)) for i in range(5)]
    with pytest.raises(ReplyParseError):
        vlm.judge_many(queries)
    assert len(DiskCache(tmp_path / "c")) == 4 and vlm.usage.parse_failures == 1


def test_judge_many_parse_failure_is_a_counted_no_by_default(server, views, tmp_path, caplog):
    server.judge_rule = lambda poi, body: "nope" if poi["name"] == "p2" else (True, True)
    vlm = vlm_for(server, cache=tmp_path / "c", concurrency=4)
    queries = [JudgeQuery(tuple(views), (POI(f"p{i}"),)) for i in range(5)]
    with caplog.at_level(logging.WARNING, logger="vlmplan.vlm"):
        out = vlm.judge_many(queries)
    assert [r[0].yes for r in out] == [True, True, False, True, True]
    no = out[2][0]
    assert (no.poi, no.visible, no.relation_ok, no.raw) == ("p2", False, False, "nope")
    assert no.reason.startswith("unparseable reply: no JSON object")
    u = vlm.usage
    assert (u.calls, u.parse_failures, u.retries, u.unparsed_answers) == (6, 2, 1, 1)  # p2 asked twice
    assert "p2" in caplog.text and "answered no" in caplog.text
    assert len(DiskCache(tmp_path / "c")) == 4  # the malformed reply is not cached
    server.judge_rule = None  # the server is fixed: a rerun asks only the prompt that failed
    calls = server.calls
    again = vlm_for(server, cache=tmp_path / "c", concurrency=4)
    assert all(r[0].yes for r in again.judge_many(queries))
    assert server.calls == calls + 1 and again.usage.cache_hits == 4


def test_replies_before_an_api_error_are_cached(server, views, tmp_path):
    """Each reply is cached as it arrives, so an outage mid-run loses nothing already paid for."""
    server.push(Reply.ok(), Reply.ok(), Reply.error(401))
    queries = [JudgeQuery(tuple(views), (POI(f"p{i}"),)) for i in range(5)]
    vlm = vlm_for(server, cache=tmp_path / "c", concurrency=1)
    with pytest.raises(ApiError):
        vlm.judge_many(queries)
    assert len(DiskCache(tmp_path / "c")) == 2 and vlm.usage.calls == 2
    resumed = vlm_for(server, cache=tmp_path / "c", concurrency=1)
    resumed.judge_many(queries)
    assert resumed.usage.cache_hits == 2 and resumed.usage.calls == 3 and server.calls == 3 + 3


def test_api_retries_and_reparse_retries_are_counted_apart(server, views):
    server.push(Reply.error(503), Reply.malformed(), Reply.error(429), Reply.ok())
    vlm = vlm_for(server)
    assert vlm.judge(views, POIS[:1])[0].yes
    u = vlm.usage
    assert (u.calls, u.api_retries, u.retries, u.parse_failures) == (2, 2, 1, 1) and server.calls == 4
    d = vlm.describe()
    assert d["api_retries"] == 2 and d["retries"] == 1 and d["on_parse_failure"] == "no"


def test_on_parse_failure_is_checked():
    from vlmplan.errors import VlmError

    with pytest.raises(VlmError, match="on_parse_failure 'maybe'; valid: raise, no"):
        make_vlm("openai:gpt-4o", api_key=KEY, on_parse_failure="maybe")


# ------------------------------------------------------------------ concurrency


class _Progress:
    def __init__(self):
        self.n = 0
        self._lock = threading.Lock()

    def update(self, k):
        with self._lock:
            self.n += k


def test_concurrency_is_bounded_and_results_in_order(views):
    with FakeOpenAIServer(delay=0.2) as s:
        vlm = vlm_for(s, concurrency=3)
        queries = [JudgeQuery(tuple(views), (POI(f"poi {i}"),)) for i in range(12)]
        progress = _Progress()
        t0 = time.monotonic()
        out = vlm.judge_many(queries, progress=progress)
        wall = time.monotonic() - t0
        assert [r[0].poi for r in out] == [f"poi {i}" for i in range(12)]
        assert s.max_in_flight == 3 and s.calls == 12
        assert progress.n == 12 and vlm.usage.calls == 12
        assert wall < 12 * 0.2 * 0.75  # concurrent, not serial (4 rounds of 0.2 s)


def test_judge_many_inside_a_running_event_loop(server, views):
    """Jupyter already runs a loop in the main thread; judge_many must still work there."""
    vlm = vlm_for(server, concurrency=2)
    queries = [JudgeQuery(tuple(views), POIS) for _ in range(3)]

    async def notebook_cell():
        return vlm.judge_many(queries), vlm.judge(views, POIS[:1]), vlm.extract("fly over the box")

    many, one, task = asyncio.run(notebook_cell())
    assert len(many) == 3 and all(len(r) == 2 for r in many) and one[0].yes and task.pois[0].name == "box"


def test_api_error_in_judge_many_fails_fast(server, views):
    server.push(Reply.error(401))
    vlm = vlm_for(server, concurrency=1)
    queries = [JudgeQuery(tuple(views), (POI(f"p{i}"),)) for i in range(6)]
    with pytest.raises(ApiError, match="key rejected"):
        vlm.judge_many(queries)
    time.sleep(0.1)
    assert server.calls == 1  # the rest were cancelled, not sent


# ------------------------------------------------------------------ cache, key, identity


def test_disk_cache_second_run_makes_zero_calls(server, views, tmp_path):
    queries = [JudgeQuery(tuple(views), (POI(f"p{i}", "around"),)) for i in range(4)]
    first = vlm_for(server, cache=tmp_path / "cache")
    a = first.judge_many(queries)
    first.extract("fly over the box")
    assert server.calls == 5
    second = vlm_for(server, cache=tmp_path / "cache")
    b = second.judge_many(queries)
    second.extract("fly over the box")
    assert server.calls == 5 and second.usage.calls == 0 and second.usage.cache_hits == 5
    assert [[j.yes for j in r] for r in a] == [[j.yes for j in r] for r in b]


def test_paid_backend_gets_the_default_disk_cache(server, views, tmp_path, monkeypatch):
    monkeypatch.setenv("VLMPLAN_CACHE", str(tmp_path / "default"))
    vlm = make_vlm("openai:gpt-4o", base_url=server.base_url, api_key=KEY, image_size=SIZE)
    assert vlm.cache is not None and Path(vlm.cache.root) == tmp_path / "default"
    vlm.judge(views, POIS[:1])
    assert len(DiskCache(tmp_path / "default")) == 1


def test_the_key_never_leaks(server, views, tmp_path, caplog, capsys, monkeypatch):
    monkeypatch.setenv("OPENAI_LOG", "debug")
    caplog.set_level(logging.DEBUG)
    server.push(Reply.malformed(), Reply.error(500), Reply.ok())
    vlm = vlm_for(server, cache=tmp_path / "cache")
    vlm.judge(views, POIS)
    vlm.extract("fly over the box")
    print(vlm, vlm.describe(), vlm.usage)
    server.push(Reply.error(401), Reply.error(400, f"bad request from key {KEY}"))
    for _ in range(2):
        with pytest.raises(ApiError) as e:
            vlm.judge(views, (POI("other"),))
        assert KEY not in str(e.value)
    transcript = vlm.cache.export_transcript(tmp_path / "transcript.jsonl", vlm.backend_id)
    write_transcript(tmp_path / "plan" / "transcript.jsonl", vlm.backend_id, vlm.transcript)
    assert server.requests[0]["headers"]["authorization"] == f"Bearer {KEY}"  # it was used...
    written = "".join(p.read_text() for p in tmp_path.rglob("*") if p.is_file())
    out = capsys.readouterr()
    # ...but appears nowhere else
    for text in (written, transcript.read_text(), caplog.text, out.out, out.err, repr(vlm), str(vars(vlm)),
                 json.dumps(vlm.describe()), vlm.backend_id, vlm.spec):
        assert KEY not in text
    assert "sk-test" not in written and "***" in str(vars(vlm)["_key"])
    with pytest.raises(TypeError):
        import pickle

        pickle.dumps(vlm._key)


def test_key_from_the_environment(server, views, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-from-env")
    vlm = make_vlm("openai:gpt-4o", base_url=server.base_url, cache=False, image_size=SIZE)
    vlm.judge(views, POIS[:1])
    assert server.requests[0]["headers"]["authorization"] == "Bearer sk-from-env"


def test_missing_key_for_openai_is_backend_unavailable():
    with pytest.raises(BackendUnavailable, match="OPENAI_API_KEY") as e:
        make_vlm("openai:gpt-4o")
    assert "\n" not in str(e.value)
    with pytest.raises(BackendUnavailable):
        make_vlm("openai:gpt-4o", base_url="https://eu.api.openai.com/v1/")


def test_missing_key_is_fine_for_a_local_server(server, views):
    vlm = make_vlm("openai:Qwen/Qwen2.5-VL-7B-Instruct", base_url=server.base_url, cache=False,
                   image_size=SIZE)
    assert vlm.judge(views, POIS[:1])[0].yes
    req = server.requests[0]
    assert req["headers"]["authorization"] == "Bearer EMPTY"
    assert req["body"]["model"] == "Qwen/Qwen2.5-VL-7B-Instruct"
    assert vlm.usage.cost_usd == 0 and vlm.describe()["price"] == "unknown price"


def test_base_url_from_the_environment(server, monkeypatch):
    monkeypatch.setenv("OPENAI_BASE_URL", server.base_url)
    vlm = make_vlm("openai:gpt-4o-mini", cache=False)
    assert vlm.extract("fly over the box").pois[0].name == "box" and server.calls == 1


def test_backend_id_names_model_and_server_not_the_key():
    a = OpenAIVLM("gpt-4o", base_url="http://user:pw@127.0.0.1:8000/v1/?token=x", api_key=KEY)
    b = OpenAIVLM("gpt-4o", base_url="http://127.0.0.1:8001/v1", api_key=KEY)
    c = OpenAIVLM("gpt-4o", api_key=KEY)
    assert a.backend_id == "openai:gpt-4o@http://127.0.0.1:8000/v1"
    assert len({a.backend_id, b.backend_id, c.backend_id}) == 3
    assert c.backend_id == "openai:gpt-4o@https://api.openai.com/v1" and c.spec == "openai:gpt-4o"
    assert "pw" not in repr(a) + json.dumps(a.describe()) and "token" not in a.backend_id
    assert public_url("https://api.openai.com/v1/") == "https://api.openai.com/v1"


def test_price_table():
    assert price_per_1m("gpt-4o") == (2.50, 10.00) and price_per_1m("gpt-4o-mini") == (0.15, 0.60)
    assert price_per_1m("ft:gpt-4o-2024-08-06:acme::abc123") == (3.75, 15.00)
    assert price_per_1m("qwen2.5-vl-7b") is None
    d = OpenAIVLM("gpt-4o-mini", api_key=KEY).describe()
    assert d["price"].startswith("$0.15") and d["backend"] == "openai:gpt-4o-mini" and "cost_usd" in d
    assert OpenAIVLM("my-model", base_url="http://localhost:1/v1").describe()["price"] == "unknown price"
    assert OpenAIVLM("my-model", base_url="http://localhost:1/v1", price=(1, 2)).price == (1, 2)


def test_fine_tuned_model_name_passes_through(server):
    vlm = vlm_for(server, spec="openai:ft:gpt-4o-mini-2024-07-18:acme::x1y2")
    vlm.extract("fly over the box")
    assert server.requests[0]["body"]["model"] == "ft:gpt-4o-mini-2024-07-18:acme::x1y2"
    assert vlm.usage.cost_usd == pytest.approx((100 * 0.30 + 20 * 1.20) / 1e6)


def test_ask_and_complete_sync_paths(server):
    vlm = vlm_for(server)
    text, info = vlm.complete(prompts.extraction_prompt("fly over the box"))
    assert "ordered" in text and info["prompt_tokens"] == 100
    assert "ordered" in vlm.ask(prompts.extraction_prompt("circle the box"))
    assert vlm.usage.calls == 1  # ask() accounts; complete() alone does not


def test_transcript_replays_without_the_server(server, views, tmp_path):
    """Only parsed replies are recorded, under the backend id, so replay: reproduces the run."""
    server.push(Reply.malformed())
    vlm = vlm_for(server)
    queries = [JudgeQuery(tuple(views), POIS), JudgeQuery(tuple(views), (POI("crate", "around"),))]
    first = vlm.judge_many(queries)
    task = vlm.extract("fly over the box")
    assert len(vlm.transcript) == 3  # the malformed reply is not in it
    path = tmp_path / "transcript.jsonl"
    with path.open("w") as f:  # header as write_transcript writes it, plus the image size used
        f.write(json.dumps({"transcript": 1, "backend": vlm.backend_id, "image_size": SIZE}) + "\n")
        for e in vlm.transcript:
            f.write(json.dumps(e) + "\n")
    calls = server.calls
    replay = make_vlm(f"replay:{path}")
    assert replay.judge_many(queries) == first and replay.extract("fly over the box") == task
    assert server.calls == calls


def test_unknown_option_names_the_valid_ones():
    from vlmplan.errors import VlmError

    with pytest.raises(VlmError, match="unknown option.*seed.*valid: base_url, api_key"):
        make_vlm("openai:gpt-4o", api_key=KEY, seed=3)


def test_import_vlmplan_does_not_import_openai():
    code = ("import sys, vlmplan, vlmplan.vlm, vlmplan.vlm.openai; "
            "assert 'openai' not in sys.modules, 'openai imported'")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
