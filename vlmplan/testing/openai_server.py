"""A test double: a tiny scriptable OpenAI-compatible chat-completions server (stdlib only), for
tests and for running the openai: code path offline. It is not a VLM: its default answers are
scripted (yes to every judge question), and the planner never uses it.

    server = FakeOpenAIServer().start()          # 127.0.0.1, ephemeral port, in a thread
    vlm = make_vlm("openai:gpt-4o", base_url=server.base_url, api_key="sk-test", cache=False)
    server.push(Reply.rate_limited(retry_after=1), Reply.ok('{"pois": []}'))
    ...
    server.stop()

Behaviour per request: the next scripted :class:`Reply` from the queue (``push``), else the
"smart" default: a judge prompt (``POIs to judge from this point: [...]``) gets valid JSON for
every asked POI (visible and relation_ok true, or what ``judge_rule`` says), an extraction prompt
gets ``task`` as JSON. Every request is recorded (:attr:`requests`: path, headers, parsed body,
arrival time, and ``delivered`` once the whole reply was written; header names lower-case) and the peak number of requests in flight is :attr:`max_in_flight`.

Reuse:

    from vlmplan.testing import FakeOpenAIServer, Reply

    @pytest.fixture
    def openai_server():
        with FakeOpenAIServer() as s:
            yield s
"""

from __future__ import annotations

import json
import re
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

DEFAULT_TASK = {"ordered": [{"name": "box", "relation": "over"}], "unordered": []}
_POIS = re.compile(r"POIs to judge from this point: (\[.*?\])\n", re.S)


@dataclass
class Reply:
    """One scripted response."""

    status: int = 200
    content: str | None = None
    """Assistant message text (status 200); None = the smart answer for the request."""
    prompt_tokens: int = 100
    completion_tokens: int = 20
    headers: dict = field(default_factory=dict)
    delay: float = 0.0
    """Seconds to wait before answering (longer than the client's timeout = a timeout)."""
    body: bytes | None = None
    """Raw response body, overriding everything else."""
    message: str = ""
    """Error message for non-200 replies."""
    cut_after: int | None = None
    """Send only this many bytes of the body (Content-Length still says all), then close."""

    @staticmethod
    def ok(content: str | None = None, prompt_tokens: int = 100, completion_tokens: int = 20,
           delay: float = 0.0) -> Reply:
        return Reply(200, content, prompt_tokens, completion_tokens, delay=delay)

    @staticmethod
    def rate_limited(retry_after: float | None = 1) -> Reply:
        h = {"Retry-After": f"{retry_after:g}"} if retry_after is not None else {}
        return Reply(429, headers=h, message="Rate limit reached for requests")

    @staticmethod
    def error(status: int = 500, message: str = "The server had an error") -> Reply:
        return Reply(status, message=message)

    @staticmethod
    def slow(seconds: float) -> Reply:
        return Reply(200, delay=seconds)

    @staticmethod
    def malformed(content: str = "Sure! The box is clearly visible, yes.") -> Reply:
        return Reply(200, content)

    @staticmethod
    def not_json(body: bytes = b"<html><body>502 Bad Gateway</body></html>") -> Reply:
        """HTTP 200 whose body is not JSON (a proxy's error page)."""
        return Reply(200, body=body)

    @staticmethod
    def reset_mid_body(keep: int = 20) -> Reply:
        """HTTP 200 that announces the whole body but sends only ``keep`` bytes, then drops the
        connection (a connection reset mid-body)."""
        return Reply(200, cut_after=keep)


JudgeRule = Callable[[dict, dict], "tuple[bool, bool] | str"]
"""(asked POI {"name", "relation"}, request body) -> (visible, relation_ok), or a raw reply text."""


class FakeOpenAIServer:
    """See the module docstring. Thread-safe; start()/stop() or use as a context manager."""

    def __init__(self, judge_rule: JudgeRule | None = None, task: dict | None = None,
                 delay: float = 0.0, api_key: str | None = None, model_name: str | None = None,
                 on_request: Callable[[dict], bool | None] | None = None):
        self.judge_rule = judge_rule
        self.task = task if task is not None else DEFAULT_TASK
        self.delay = delay
        """Delay of smart (unscripted) replies, seconds."""
        self.api_key = api_key
        """If set, requests without ``Authorization: Bearer <api_key>`` get 401."""
        self.model_name = model_name
        self.on_request = on_request
        """Called with each chat request's record before it is answered; returning False drops the
        connection without a reply (a fault injector, or a test that kills the client there)."""
        """The model ``GET /models`` lists; None: an empty list (the server does not say)."""
        self.queue: deque[Reply] = deque()
        self.requests: list[dict] = []
        self.in_flight = 0
        self.max_in_flight = 0
        self._lock = threading.Lock()
        self._httpd: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ control

    def start(self) -> FakeOpenAIServer:
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):  # keep test output clean
                pass

            def do_GET(self):
                server._handle(self, None)

            def do_POST(self):
                n = int(self.headers.get("Content-Length") or 0)
                server._handle(self, self.rfile.read(n) if n else b"")

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, kwargs={"poll_interval": 0.05},
                                        daemon=True, name="fake-openai")
        self._thread.start()
        return self

    def stop(self) -> None:
        if self._httpd is not None:
            self._httpd.shutdown()
            self._httpd.server_close()
            self._httpd = None

    def __enter__(self) -> FakeOpenAIServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def port(self) -> int:
        assert self._httpd is not None, "server not started"
        return self._httpd.server_address[1]

    @property
    def base_url(self) -> str:
        """The API root to pass as ``base_url`` (``http://127.0.0.1:PORT/v1``)."""
        return f"http://127.0.0.1:{self.port}/v1"

    def push(self, *replies: Reply) -> FakeOpenAIServer:
        with self._lock:
            self.queue.extend(replies)
        return self

    def reset(self) -> None:
        with self._lock:
            self.queue.clear()
            self.requests.clear()
            self.in_flight = self.max_in_flight = 0

    @property
    def calls(self) -> int:
        """Chat-completion requests received."""
        with self._lock:
            return sum(1 for r in self.requests if r["path"].endswith("/chat/completions"))

    # ------------------------------------------------------------------ serving

    def _handle(self, h: BaseHTTPRequestHandler, raw: bytes | None) -> None:
        try:
            body = json.loads(raw) if raw else None
        except json.JSONDecodeError:
            body = None
        with self._lock:
            self.requests.append({"method": h.command, "path": h.path, "headers": {k.lower(): v for k, v in h.headers.items()},
                                  "body": body, "raw": raw, "time": time.monotonic()})
            self.in_flight += 1
            self.max_in_flight = max(self.max_in_flight, self.in_flight)
            record = self.requests[-1]
            scripted = self.queue.popleft() if self.queue and raw is not None else None
        if self.on_request is not None and raw is not None and self.on_request(record) is False:
            with self._lock:
                self.in_flight -= 1
            h.close_connection = True
            return
        try:
            status, headers, payload = self._respond(h, body, scripted)
            try:
                h.send_response(status)
                h.send_header("Content-Type", "application/json")
                h.send_header("Content-Length", str(len(payload)))
                for k, v in headers.items():
                    h.send_header(k, v)
                h.end_headers()
                if scripted is not None and scripted.cut_after is not None:
                    h.wfile.write(payload[:scripted.cut_after])
                    h.wfile.flush()
                    h.close_connection = True
                    h.connection.shutdown(2)  # drop it mid-body
                    return
                h.wfile.write(payload)
                h.wfile.flush()
                record["delivered"] = True  # the whole reply left the server
            except (BrokenPipeError, ConnectionResetError, OSError):  # the client gave up (timeout)
                pass
        finally:
            with self._lock:
                self.in_flight -= 1

    def _respond(self, h, body, reply: Reply | None) -> tuple[int, dict, bytes]:
        if self.api_key is not None and h.headers.get("Authorization") != f"Bearer {self.api_key}":
            return 401, {}, _error("Incorrect API key provided.", "invalid_request_error", "invalid_api_key")
        if h.command == "GET":
            if h.path.rstrip("/").endswith("/models"):
                listed = [] if self.model_name is None else [self.model_name]
                return 200, {}, json.dumps({"object": "list", "data": [
                    {"id": m, "object": "model", "created": 0, "owned_by": "test"} for m in listed]}).encode()
            return 404, {}, _error("not found", "invalid_request_error")
        if not h.path.rstrip("/").endswith("/chat/completions") or not isinstance(body, dict):
            return 404, {}, _error(f"unknown endpoint {h.path}", "invalid_request_error")
        reply = reply or Reply(delay=self.delay)
        if reply.delay:
            time.sleep(reply.delay)
        if reply.body is not None:
            return reply.status, reply.headers, reply.body
        if reply.status != 200:
            kind = {400: "invalid_request_error", 401: "invalid_request_error", 429: "requests"}.get(
                reply.status, "server_error")
            return reply.status, reply.headers, _error(reply.message or f"HTTP {reply.status}", kind)
        content = reply.content if reply.content is not None else self.smart_content(body)
        return 200, reply.headers, json.dumps({
            "id": f"chatcmpl-{len(self.requests)}", "object": "chat.completion", "created": int(time.time()),
            "model": body.get("model", self.model_name or "fake"),
            "choices": [{"index": 0, "message": {"role": "assistant", "content": content},
                         "finish_reason": "stop"}],
            "usage": {"prompt_tokens": reply.prompt_tokens, "completion_tokens": reply.completion_tokens,
                      "total_tokens": reply.prompt_tokens + reply.completion_tokens},
        }).encode()

    def smart_content(self, body: dict) -> str:
        """The default answer: judge prompts from their POI list, extraction prompts with ``task``."""
        text = user_text(body)
        m = _POIS.search(text)
        if m:
            answers = []
            for poi in json.loads(m.group(1)):
                verdict = self.judge_rule(poi, body) if self.judge_rule else (True, True)
                if isinstance(verdict, str):
                    return verdict
                visible, rel = verdict
                answers.append({"name": poi["name"], "visible": bool(visible), "relation_ok": bool(rel),
                                "best_view": "-Z", "reason": "fake server"})
            return json.dumps({"pois": answers})
        if "Now the real request:" in text:
            return "Reasoning: the fake server always answers the same.\nAnswer:\n```json\n" \
                + json.dumps(self.task) + "\n```"
        return "I do not understand this prompt."


def user_text(body: dict) -> str:
    """The text of the last user message of a chat request."""
    for msg in reversed(body.get("messages", [])):
        if msg.get("role") == "user":
            c = msg.get("content")
            if isinstance(c, str):
                return c
            return "\n".join(p.get("text", "") for p in c if p.get("type") == "text")
    return ""


def image_urls(body: dict) -> list[dict]:
    """The ``image_url`` parts ({"url", "detail"}) of a chat request, in order."""
    out = []
    for msg in body.get("messages", []):
        c = msg.get("content")
        if isinstance(c, list):
            out.extend(p["image_url"] for p in c if p.get("type") == "image_url")
    return out


def _error(message: str, kind: str, code: str | None = None) -> bytes:
    return json.dumps({"error": {"message": message, "type": kind, "param": None, "code": code}}).encode()
