"""``openai:<model>``: any OpenAI-compatible chat-completions API, through the official SDK.

One class, :class:`OpenAIVLM`, for OpenAI itself (``gpt-4o``, ``gpt-4o-mini``, fine-tuned
``ft:gpt-4o-2024-08-06:org::id``) and for local servers that speak the same protocol (vLLM,
Ollama, LM Studio serving Qwen2.5-VL): pass ``base_url=``. The ``openai`` package is imported
only when a backend is made, never by ``import vlmplan``.

How a call goes:

* the prompt (vlmplan.vlm.prompts) becomes a system message and a user message with the text and
  the six-view composite as a base64 PNG (or JPEG) data URL; temperature 0;
* :meth:`OpenAIVLM.send_many`, the backend's hook into the shared call loop
  (vlmplan.vlm.calls), sends every prompt of a ``judge_many`` call on the SDK's async client, at
  most ``concurrency`` in flight (an asyncio semaphore) on a private event loop; inside Jupyter,
  where a loop already runs, that private loop runs in a worker thread;
* 429, 5xx, timeouts and connection errors are retried with exponential backoff and jitter,
  honouring ``Retry-After`` (vlmplan.vlm.openai_retry), each counted in ``usage.api_retries``;
  401/403 fail at once ("key rejected"), 400 with the server's message;
* the call loop parses each reply with the shared strict parser (vlmplan.vlm.parse) as it
  arrives, and caches it only if it parses. A reply that does not parse is counted
  (``usage.parse_failures``) and the same prompt re-sent up to ``reparse_retries`` times
  (``usage.retries``); then it is a 'no' or a ReplyParseError (``on_parse_failure``), never a
  yes. A malformed reply is never written to the disk cache, so it is never replayed from it.

The API key is held privately: it is never logged, cached, written to a plan or transcript, shown
by ``repr``/``describe()`` or part of ``spec``/``backend_id`` (which name the model and the
server, so caches of different servers never mix).
"""

from __future__ import annotations

import asyncio
import base64
import inspect
import io
import os
import random
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Literal
from urllib.parse import urlsplit, urlunsplit

import numpy as np

from ..errors import ApiError, BackendUnavailable, VlmError
from .base import PromptedVLM
from .calls import OnReply
from .openai_retry import Secret, backoff_s, one_line, retry_after_s, server_message
from .types import OnParseFailure, Prompt

OPENAI_BASE_URL = "https://api.openai.com/v1"

# USD per 1M tokens (input, output), OpenAI's list prices for the models the paper uses.
PRICES_PER_1M: dict[str, tuple[float, float]] = {
    "gpt-4o": (2.50, 10.00),
    "gpt-4o-2024-11-20": (2.50, 10.00),
    "gpt-4o-2024-08-06": (2.50, 10.00),
    "gpt-4o-2024-05-13": (5.00, 15.00),
    "gpt-4o-mini": (0.15, 0.60),
    "gpt-4o-mini-2024-07-18": (0.15, 0.60),
    # fine-tuned models (``ft:<base>:<org>::<id>``) are priced by their base
    "ft:gpt-4o-2024-08-06": (3.75, 15.00),
    "ft:gpt-4o-mini-2024-07-18": (0.30, 1.20),
}

ImageFormat = Literal["png", "jpeg"]
Detail = Literal["high", "low", "auto"]


def price_per_1m(model: str) -> tuple[float, float] | None:
    """(input, output) USD per 1M tokens for ``model``, or None for an unknown price."""
    if model in PRICES_PER_1M:
        return PRICES_PER_1M[model]
    if model.startswith("ft:"):
        base = model.split(":")[1] if model.count(":") >= 1 else ""
        return PRICES_PER_1M.get("ft:" + base)
    return None


def public_url(url: str) -> str:
    """``url`` without credentials, query or fragment, and without a trailing slash."""
    parts = urlsplit(url.strip())
    host = parts.hostname or ""
    if parts.port is not None:
        host = f"{host}:{parts.port}"
    return urlunsplit((parts.scheme, host, parts.path.rstrip("/"), "", ""))


def is_openai_url(url: str) -> bool:
    """True for OpenAI's own endpoints (api.openai.com and its regional hosts)."""
    host = (urlsplit(url).hostname or "").lower()
    return host == "openai.com" or host.endswith(".openai.com")


def image_data_url(img: np.ndarray, fmt: ImageFormat = "png", quality: int = 90) -> str:
    """An (H, W, 3) uint8 image as a ``data:image/...;base64,`` URL. PNG at zlib level 1: still
    lossless, 2.5x faster to encode than PIL's default level 6 for a 1544 x 1028 composite (53 vs
    133 ms here) for a file 1.4x larger (0.27 vs 0.19 MB), which a chat API uploads in far less
    than its latency."""
    from PIL import Image

    buf = io.BytesIO()
    pil = Image.fromarray(np.asarray(img, np.uint8))
    if fmt == "jpeg":
        pil.save(buf, format="JPEG", quality=int(quality))
    else:
        pil.save(buf, format="PNG", compress_level=1)
    return f"data:image/{fmt};base64," + base64.b64encode(buf.getvalue()).decode("ascii")


class OpenAIVLM(PromptedVLM):
    """An OpenAI-compatible chat model as a judge and task extractor (see the module docstring).

    model: any model name the server knows (``gpt-4o``, ``ft:...``, ``Qwen/Qwen2.5-VL-7B-Instruct``).
    base_url: the API root (default ``$OPENAI_BASE_URL`` or OpenAI's); e.g.
        ``http://localhost:8000/v1`` (vLLM), ``http://localhost:11434/v1`` (Ollama),
        ``http://localhost:1234/v1`` (LM Studio).
    api_key: else ``$OPENAI_API_KEY``; a server other than OpenAI's may go without (sent as
        ``EMPTY``).
    concurrency: judge calls in flight at once.
    max_retries: retries after the first try on 429 / 5xx / timeouts / connection errors.
    timeout_s: per request.
    backoff_s, max_backoff_s: the exponential backoff (base, cap) between retries; a server's
        ``Retry-After`` overrides it.
    max_tokens: reply length limit.
    image_size: each of the six views is resized to this many pixels a side before compositing.
    image_format, jpeg_quality: how the composite is encoded (PNG is lossless).
    detail: OpenAI's image detail (``high`` / ``low`` / ``auto``; None leaves the field out).
    json_mode: send ``response_format={"type": "json_object"}`` (not every local server has it).
    reparse_retries: re-send the same prompt this many times after a reply that does not parse.
    on_parse_failure: a judge reply that still does not parse is a 'no' per POI ('no') or raises
        ReplyParseError ('raise').
    price: (input, output) USD per 1M tokens, overriding the built-in table.
    """

    def __init__(
        self,
        model: str,
        base_url: str | None = None,
        api_key: str | None = None,
        concurrency: int = 8,
        max_retries: int = 5,
        timeout_s: float = 60.0,
        backoff_s: float = 1.0,
        max_backoff_s: float = 30.0,
        max_tokens: int = 1024,
        image_size: int = 512,
        image_format: ImageFormat = "png",
        jpeg_quality: int = 90,
        detail: Detail | None = "high",
        json_mode: bool = False,
        reparse_retries: int = 1,
        on_parse_failure: OnParseFailure = "no",
        price: tuple[float, float] | None = None,
        **unknown,
    ):
        super().__init__(on_parse_failure)
        if unknown:
            raise VlmError(f"openai: unknown option(s) {', '.join(sorted(unknown))}; valid: "
                           + ", ".join(_option_names()))
        model = str(model).strip()
        if not model:
            raise VlmError("openai: needs a model name, e.g. openai:gpt-4o")
        if image_format not in ("png", "jpeg"):
            raise VlmError(f"openai: image_format {image_format!r}; valid: png, jpeg")
        if detail not in ("high", "low", "auto", None):
            raise VlmError(f"openai: detail {detail!r}; valid: high, low, auto, None")
        if int(concurrency) < 1:
            raise VlmError(f"openai: concurrency must be >= 1 (got {concurrency})")
        try:
            import openai  # noqa: F401  (only checked here; the client is made per run)
        except ImportError:
            raise BackendUnavailable("the openai backend needs the openai package: "
                                     "pip install 'vlmplan[openai]'") from None
        self.model = model
        self.base_url = (base_url or os.environ.get("OPENAI_BASE_URL") or OPENAI_BASE_URL).strip().rstrip("/")
        key = api_key if api_key is not None else os.environ.get("OPENAI_API_KEY")
        if not key:
            if is_openai_url(self.base_url):
                raise BackendUnavailable(f"openai:{model} needs an API key: set OPENAI_API_KEY or pass "
                                         "api_key= (or base_url= for a local server)")
            key = "EMPTY"
        self._key = Secret(key)
        self.spec = f"openai:{model}"
        self.concurrency = int(concurrency)
        self.max_retries = max(0, int(max_retries))
        self.timeout_s = float(timeout_s)
        self.backoff_s = float(backoff_s)
        self.max_backoff_s = float(max_backoff_s)
        self.max_tokens = int(max_tokens)
        self.image_size = int(image_size)
        self.image_format = image_format
        self.jpeg_quality = int(jpeg_quality)
        self.detail = detail
        self.json_mode = bool(json_mode)
        self.reparse_retries = max(0, int(reparse_retries))
        self.price = tuple(price) if price is not None else price_per_1m(model)
        self._rng = random.Random()

    # ------------------------------------------------------------------ identity, no secrets

    @property
    def backend_id(self) -> str:
        """Model, server and what changes the image the model sees; never the key."""
        bid = f"{self.spec}@{public_url(self.base_url)}"
        opts = []
        if self.detail != "high":
            opts.append(f"detail={self.detail}")
        if self.image_format == "jpeg":
            opts.append(f"jpeg={self.jpeg_quality}")
        return bid + ("?" + "&".join(opts) if opts else "")

    def price_text(self) -> str:
        if self.price is None:
            return "unknown price"
        return f"${self.price[0]:.2f} / ${self.price[1]:.2f} per 1M input / output tokens"

    def describe(self) -> dict:
        return {**super().describe(), "model": self.model, "base_url": public_url(self.base_url),
                "price": self.price_text(), "concurrency": self.concurrency}

    def __repr__(self) -> str:
        return f"OpenAIVLM(model={self.model!r}, base_url={public_url(self.base_url)!r})"

    def _scrub(self, text: str) -> str:
        key = self._key.reveal()
        return text.replace(key, "***") if key and key != "EMPTY" else text

    def _where(self) -> str:
        return f"{self.model} at {public_url(self.base_url)}"

    # ------------------------------------------------------------------ one API call

    def messages(self, prompt: Prompt) -> list[dict]:
        """The chat messages for ``prompt`` (system, then user text + images)."""
        if not prompt.images:
            user: str | list = prompt.text
        else:
            user = [{"type": "text", "text": prompt.text}]
            for img in prompt.images:
                part = {"url": image_data_url(img, self.image_format, self.jpeg_quality)}
                if self.detail is not None:
                    part["detail"] = self.detail
                user.append({"type": "image_url", "image_url": part})
        return [{"role": "system", "content": prompt.system}, {"role": "user", "content": user}]

    def _client(self, timeout_s: float | None = None):
        import openai

        return openai.AsyncOpenAI(api_key=self._key.reveal(), base_url=self.base_url, max_retries=0,
                                  timeout=self.timeout_s if timeout_s is None else timeout_s)

    async def _acomplete(self, client, prompt: Prompt) -> tuple[str, dict]:
        """One prompt through the API with retries (each counted in ``usage.api_retries``);
        (reply text, usage info). Raises ApiError."""
        import openai

        messages = await asyncio.to_thread(self.messages, prompt)
        kwargs = dict(model=self.model, messages=messages, temperature=0, max_tokens=self.max_tokens)
        if self.json_mode:
            kwargs["response_format"] = {"type": "json_object"}
        last = ""
        for attempt in range(self.max_retries + 1):
            retry_after = None
            try:
                resp = await client.chat.completions.create(**kwargs)
            except (openai.AuthenticationError, openai.PermissionDeniedError) as e:
                raise ApiError(f"{self._where()}: key rejected (HTTP {e.status_code}); check "
                               "OPENAI_API_KEY or api_key=") from None
            except openai.BadRequestError as e:
                raise ApiError(f"{self._where()}: request rejected (HTTP 400): "
                               f"{self._scrub(one_line(server_message(e)))}") from None
            except openai.NotFoundError as e:
                raise ApiError(f"{self._where()}: HTTP 404: {self._scrub(one_line(server_message(e)))} (check the "
                               "model name, --vlm openai:<model>, and --base-url, which ends in /v1)") from None
            except openai.APIStatusError as e:
                if not (e.status_code in (408, 409, 429) or e.status_code >= 500):
                    raise ApiError(f"{self._where()}: HTTP {e.status_code}: "
                                   f"{self._scrub(one_line(server_message(e)))}") from None
                last = f"HTTP {e.status_code}"
                retry_after = retry_after_s(getattr(e.response, "headers", None))
            except openai.APITimeoutError:
                last = f"timed out after {self.timeout_s:g} s"
            except openai.APIConnectionError as e:
                cause = e.__cause__ or e
                last = f"connection error ({self._scrub(one_line(type(cause).__name__ + ': ' + str(cause)))})"
            except openai.APIResponseValidationError as e:
                raise ApiError(f"{self._where()}: the server's reply is not a chat completion "
                               f"(HTTP {e.status_code})") from None
            except openai.OpenAIError as e:
                raise ApiError(f"{self._where()}: {self._scrub(one_line(type(e).__name__ + ': ' + str(e)))}") from None
            except ValueError:  # a body that is not JSON (the SDK lets json's error through): a proxy's page?
                last = "replies that are not JSON (a proxy's error page, or --base-url is not an OpenAI-compatible API)"
            else:
                return self._reply(resp)
            if attempt < self.max_retries:
                self.usage.add(api_retries=1)
                await asyncio.sleep(backoff_s(attempt, retry_after, self.backoff_s, self.max_backoff_s, self._rng))
        raise ApiError(f"{self._where()}: {last} after {self.max_retries + 1} attempts")

    def _reply(self, resp) -> tuple[str, dict]:
        choices = getattr(resp, "choices", None)
        if not choices:
            raise ApiError(f"{self._where()}: the reply has no choices")
        text = choices[0].message.content or ""
        u = getattr(resp, "usage", None)
        pt = int(getattr(u, "prompt_tokens", 0) or 0) if u is not None else 0
        ct = int(getattr(u, "completion_tokens", 0) or 0) if u is not None else 0
        cost = 0.0 if self.price is None else (pt * self.price[0] + ct * self.price[1]) / 1e6
        return text, {"prompt_tokens": pt, "completion_tokens": ct, "cost_usd": cost}

    # ------------------------------------------------------------------ event loop

    def _run(self, fn, timeout_s: float | None = None):
        """Run ``fn(client)`` (a coroutine function) on a private event loop with a fresh client."""
        async def main():
            client = self._client(timeout_s)
            try:
                return await fn(client)
            finally:
                await client.close()

        try:
            asyncio.get_running_loop()
        except RuntimeError:
            return asyncio.run(main())
        # A loop already runs in this thread (Jupyter): run ours in a worker thread.
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="vlmplan-openai") as pool:
            return pool.submit(asyncio.run, main()).result()

    # ------------------------------------------------------------------ checked before work

    def check(self, timeout_s: float = 15.0) -> None:
        """Before any render or paid call: the server answers, accepts the key and serves the model.

        One free ``GET /models`` (no tokens). Raises ApiError for a refused connection, a timeout
        or a rejected key, and VlmError when the server lists its models and this one is not
        among them. A server without a model list (404, an empty list) passes.
        """
        import openai

        async def listing(client):
            page = await client.models.list()
            return [getattr(m, "id", "") for m in getattr(page, "data", None) or []]

        async def main(client):
            return await asyncio.wait_for(listing(client), timeout=timeout_s)

        try:
            ids = self._run(main, timeout_s=min(self.timeout_s, timeout_s))
        except (openai.AuthenticationError, openai.PermissionDeniedError) as e:
            raise ApiError(f"{self._where()}: key rejected (HTTP {e.status_code}); check OPENAI_API_KEY "
                           "or api_key= (an expired or revoked key is rejected too)") from None
        except (openai.APITimeoutError, TimeoutError):
            raise ApiError(f"{self._where()}: no answer within {min(self.timeout_s, timeout_s):g} s; is the "
                           "server up? (check --base-url)") from None
        except openai.APIConnectionError as e:
            cause = e.__cause__ or e
            raise ApiError(f"cannot reach {public_url(self.base_url)}: "
                           f"{self._scrub(one_line(type(cause).__name__ + ': ' + str(cause), 160))}; "
                           "is the server running? (check --base-url)") from None
        except openai.APIStatusError:
            return  # no model list here (404), or busy: the calls themselves will tell
        except openai.OpenAIError:
            return
        if ids and self.model not in ids:
            shown = ", ".join(ids[:8]) + (f", ... ({len(ids)} in all)" if len(ids) > 8 else "")
            raise VlmError(f"{public_url(self.base_url)} does not serve model {self.model!r}; it serves: {shown} "
                           f"(--vlm openai:<one of them>)")

    # ------------------------------------------------------------------ the call loop's hook

    def complete(self, prompt: Prompt) -> tuple[str, dict]:
        """One prompt, synchronously, with retries (no cache, no accounting: :meth:`ask` adds them)."""
        return self._run(lambda client: self._acomplete(client, prompt))

    def send_many(self, prompts: Sequence[Prompt], on_reply: OnReply) -> None:
        """All prompts concurrently, at most ``concurrency`` in flight, each reply handed to
        ``on_reply`` (parsed and cached by the call loop) as it arrives. An API failure (after
        retries) cancels the prompts not yet answered and raises ApiError."""
        if not prompts:
            return

        async def all_prompts(client):
            sem = asyncio.Semaphore(self.concurrency)

            async def one(i: int, prompt: Prompt):
                async with sem:
                    t0 = time.perf_counter()
                    text, info = await self._acomplete(client, prompt)
                    on_reply(i, text, {**info, "seconds": time.perf_counter() - t0})

            tasks = [asyncio.ensure_future(one(i, p)) for i, p in enumerate(prompts)]
            try:
                await asyncio.gather(*tasks)
            except BaseException:  # an ApiError (or Ctrl-C): stop the rest, then raise
                for t in tasks:
                    t.cancel()
                await asyncio.gather(*tasks, return_exceptions=True)
                raise

        self._run(all_prompts)


def _option_names() -> list[str]:
    return [n for n, p in inspect.signature(OpenAIVLM.__init__).parameters.items()
            if n not in ("self", "model") and p.kind is not p.VAR_KEYWORD]
