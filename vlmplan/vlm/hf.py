"""Local transformers backend: the Qwen2.5-VL family from a directory, optionally with a LoRA adapter.

``make_vlm("hf:/models/Qwen2.5-VL-7B-Instruct", adapter="runs/sft/adapter", dtype="bfloat16")``

* Weights come from a local directory only (a checkpoint saved with ``save_pretrained`` or a
  downloaded hub snapshot); nothing is fetched. A missing directory, a directory without a model,
  or missing torch / transformers / peft raise :class:`~vlmplan.errors.BackendUnavailable` with
  one line saying what to do.
* The processor is built without torchvision: the PIL image processor
  (``Qwen2VLImageProcessorPil`` in transformers 5, the slow ``Qwen2VLImageProcessor`` before) and
  a :class:`Qwen2_5_VLProcessor` subclass that has no video processor. Tokenizer, image-processor
  settings and chat template come from the model directory (a Qwen-style default template when the
  directory has none).
* Decoding is greedy (``do_sample=False``), so answers are reproducible and cacheable.
  :meth:`HFVLM.judge_many` runs all prompts through ``generate`` in left-padded batches of
  ``batch_size``; greedy results equal one-at-a-time results.
* Prompt building, strict reply parsing, the disk cache and usage accounting are shared with the
  other prompted backends (:class:`~vlmplan.vlm.base.PromptedVLM`): a reply the parser rejects is
  a counted failure, never a 'yes', and is never cached. It is not re-asked either
  (``reparse_retries = 0``): greedy decoding would only repeat it.

``import vlmplan.vlm.hf`` is cheap: torch, transformers and peft are imported when a model is made.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import fields
from functools import lru_cache
from pathlib import Path

from ..errors import BackendUnavailable, ReplyParseError, VlmError
from .base import JudgeMode, JudgeQuery, Judgement, Prompt, PromptedVLM

DTYPES = ("auto", "float32", "bfloat16", "float16")

#: Used when the model directory ships no chat template: Qwen's format (system / user / assistant
#: turns between <|im_start|> and <|im_end|>, each image as <|vision_start|><|image_pad|><|vision_end|>).
DEFAULT_CHAT_TEMPLATE = (
    "{% for m in messages %}<|im_start|>{{ m['role'] }}\n"
    "{% if m['content'] is string %}{{ m['content'] }}"
    "{% else %}{% for c in m['content'] %}"
    "{% if c['type'] == 'image' or 'image' in c %}<|vision_start|><|image_pad|><|vision_end|>"
    "{% elif c['type'] == 'text' %}{{ c['text'] }}{% endif %}"
    "{% endfor %}{% endif %}<|im_end|>\n{% endfor %}"
    "{% if add_generation_prompt %}<|im_start|>assistant\n{% endif %}"
)

_WEIGHT_FILES = ("model.safetensors", "model.safetensors.index.json", "pytorch_model.bin",
                 "pytorch_model.bin.index.json")


# --------------------------------------------------------------------------------------------
# helpers shared with vlmplan.segment.groundedsam and vlmplan.clip_score
# --------------------------------------------------------------------------------------------

def require_torch_transformers(what: str) -> None:
    """Raise BackendUnavailable (one line) when torch or transformers cannot be imported."""
    try:
        import torch  # noqa: F401
        import transformers  # noqa: F401
    except ImportError as e:
        raise BackendUnavailable(f"{what} needs torch and transformers ({e}); install them with "
                                 "pip install 'vlmplan[hf]'") from None


def model_dir(path, what: str, hint: str = "") -> Path:
    """``path`` as a directory holding a transformers model (config.json + weights), else
    BackendUnavailable naming what is missing."""
    if path is None or str(path).strip() == "":
        raise BackendUnavailable(f"{what}: no model path given{'; ' + hint if hint else ''}")
    p = Path(path).expanduser()
    if not p.is_dir():
        raise BackendUnavailable(f"{what}: no model directory at {p}{'; ' + hint if hint else ''}")
    if not (p / "config.json").is_file() or not any((p / f).is_file() for f in _WEIGHT_FILES):
        raise BackendUnavailable(f"{what}: {p} holds no transformers model (config.json and "
                                 f"model.safetensors or pytorch_model.bin expected){'; ' + hint if hint else ''}")
    return p


def pil_image_processor_class(name: str):
    """The torchvision-free image processor: ``<name>Pil`` (transformers >= 5), else ``<name>``
    (in transformers 4 the class without 'Fast' is the PIL/numpy one)."""
    import transformers

    cls = getattr(transformers, name + "Pil", None)
    if cls is None:
        cls = getattr(transformers, name, None)
    if cls is None:
        raise BackendUnavailable(f"this transformers ({transformers.__version__}) has no {name}")
    return cls


def resolve_device(device: str) -> str:
    """'auto' -> 'cuda' when available, else 'cpu'; anything else is passed to torch."""
    import torch

    if device in (None, "", "auto"):
        return "cuda" if torch.cuda.is_available() else "cpu"
    return str(device)


def resolve_dtype(dtype, device: str):
    """'auto' -> bfloat16 on a GPU that supports it (float16 on one that does not), float32 on CPU."""
    import torch

    if not isinstance(dtype, str):
        return dtype
    if dtype not in DTYPES:
        raise VlmError(f"unknown dtype {dtype!r}; valid: {', '.join(DTYPES)}")
    if dtype == "auto":
        if device.startswith("cuda"):
            return torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
        return torch.float32
    return getattr(torch, dtype)


def dtype_kwarg() -> str:
    """from_pretrained's keyword for the dtype: 'dtype' from transformers 4.56 on, 'torch_dtype' before."""
    import transformers
    from packaging.version import Version

    return "dtype" if Version(transformers.__version__) >= Version("4.56") else "torch_dtype"


def load_error(what: str, path, err: Exception) -> BackendUnavailable:
    msg = str(err).strip().splitlines()[0] if str(err).strip() else ""
    return BackendUnavailable(f"{what}: cannot load {path}: {type(err).__name__}: {msg[:300]}")


@lru_cache(maxsize=None)
def _image_only_processor_class():
    """Qwen2_5_VLProcessor without the video processor (every video processor needs torchvision)."""
    from transformers import Qwen2_5_VLProcessor
    from transformers.processing_utils import ProcessorMixin

    class Qwen25VLImageOnlyProcessor(Qwen2_5_VLProcessor):
        """Qwen2_5_VLProcessor for images only (no torchvision needed)."""

        attributes = ["image_processor", "tokenizer"]  # transformers 4 reads this; 5 reads __init__

        def __init__(self, image_processor=None, tokenizer=None, chat_template=None, **kwargs):
            self.image_token = getattr(tokenizer, "image_token", None) or "<|image_pad|>"
            self.video_token = getattr(tokenizer, "video_token", None) or "<|video_pad|>"
            self.image_token_id = tokenizer.convert_tokens_to_ids(self.image_token)
            self.video_token_id = tokenizer.convert_tokens_to_ids(self.video_token)
            ProcessorMixin.__init__(self, image_processor, tokenizer, chat_template=chat_template)

    return Qwen25VLImageOnlyProcessor


def _read_chat_template(path: Path, tokenizer) -> tuple[str, str]:
    """(template, where it came from): the model dir's chat_template.jinja / chat_template.json,
    then the tokenizer's, then :data:`DEFAULT_CHAT_TEMPLATE`."""
    jinja = path / "chat_template.jinja"
    if jinja.is_file():
        return jinja.read_text(), str(jinja)
    js = path / "chat_template.json"
    if js.is_file():
        data = json.loads(js.read_text())
        tmpl = data.get("chat_template") if isinstance(data, dict) else None
        if isinstance(tmpl, str) and tmpl.strip():
            return tmpl, str(js)
    tmpl = getattr(tokenizer, "chat_template", None)
    if isinstance(tmpl, dict):
        tmpl = tmpl.get("default") or next(iter(tmpl.values()), None)
    if isinstance(tmpl, str) and tmpl.strip():
        return tmpl, "tokenizer"
    return DEFAULT_CHAT_TEMPLATE, "default"


def _fingerprint(path: Path) -> str:
    """Size and mtime of a directory's weight files (so a retrained adapter in the same place does
    not reuse cached answers)."""
    h = hashlib.sha256()
    for f in sorted(path.glob("*.safetensors")) + sorted(path.glob("*.bin")):
        st = f.stat()
        h.update(f"{f.name}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:12]


# --------------------------------------------------------------------------------------------
# the backend
# --------------------------------------------------------------------------------------------

class HFVLM(PromptedVLM):
    """A local transformers Qwen2.5-VL (any ``AutoModelForImageTextToText`` checkpoint whose
    processor is Qwen2.5-VL's), greedy decoding, optional PEFT/LoRA adapter.

    Options (all keyword, passed through ``make_vlm("hf:PATH", ...)``):

    adapter: directory of a PEFT adapter (``adapter_config.json`` + weights) from an SFT run.
    dtype: 'auto' (bfloat16 on GPU, float32 on CPU), 'float32', 'bfloat16', 'float16'.
    device: 'auto' (cuda if available, else cpu), 'cpu', 'cuda', 'cuda:1', ...
    max_new_tokens: generation budget per reply.
    min_pixels, max_pixels: bounds on the pixels of each image fed to the vision tower (Qwen
        resizes to a multiple of 28 within them); None keeps the model directory's settings.
    batch_size: prompts per ``generate`` call in :meth:`judge_many`.
    image_size: pixels a side of each of the six views in the composite image.
    attn_implementation: passed to from_pretrained ('sdpa', 'flash_attention_2', 'eager').
    chat_template: a Jinja template to use instead of the model directory's.
    repetition_penalty: overrides the model's generation_config (Qwen2.5-VL ships 1.05).
    reparse_retries: re-asks after a reply that does not parse (0: greedy would repeat it).
    An unknown option is a VlmError that lists these.
    """

    concurrency = 1
    reparse_retries = 0
    """Greedy decoding gives the same reply to the same prompt, so a reply that does not parse is
    not re-asked (it is counted and raised at once)."""

    def __init__(self, path: str, adapter: str | None = None, dtype: str = "auto", device: str = "auto",
                 max_new_tokens: int = 512, min_pixels: int | None = None, max_pixels: int | None = None,
                 batch_size: int = 4, image_size: int = 512, attn_implementation: str | None = None,
                 chat_template: str | None = None, repetition_penalty: float | None = None,
                 reparse_retries: int = 0, **unknown):
        super().__init__()
        if unknown:
            import inspect

            valid = [n for n in inspect.signature(HFVLM.__init__).parameters if n not in ("self", "path", "unknown")]
            raise VlmError(f"hf: unknown option(s) {', '.join(sorted(unknown))}; valid: {', '.join(valid)}")
        self.reparse_retries = int(reparse_retries)
        self.spec = f"hf:{path}"
        self.path = model_dir(path, "hf", "pass a local Qwen2.5-VL checkpoint directory, e.g. "
                                          "hf:/models/Qwen2.5-VL-7B-Instruct")
        self.adapter = None
        if adapter:
            a = Path(adapter).expanduser()
            if not (a / "adapter_config.json").is_file():
                raise BackendUnavailable(f"hf: no PEFT adapter at {a} (adapter_config.json expected)")
            self.adapter = a
        if int(batch_size) < 1 or int(max_new_tokens) < 1 or int(image_size) < 8:
            raise VlmError("hf: batch_size and max_new_tokens must be >= 1 and image_size >= 8")
        self.batch_size = int(batch_size)
        self.max_new_tokens = int(max_new_tokens)
        self.image_size = int(image_size)

        require_torch_transformers("hf")
        import torch
        from transformers import AutoModelForImageTextToText, AutoTokenizer

        self.device = resolve_device(device)
        self.dtype = resolve_dtype(dtype, self.device)
        try:
            tokenizer = AutoTokenizer.from_pretrained(self.path)
            ip_kwargs = {k: v for k, v in (("min_pixels", min_pixels), ("max_pixels", max_pixels)) if v is not None}
            image_processor = pil_image_processor_class("Qwen2VLImageProcessor").from_pretrained(self.path, **ip_kwargs)
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise load_error("hf", self.path, e) from None
        tokenizer.padding_side = "left"
        if tokenizer.pad_token is None:
            tokenizer.pad_token = tokenizer.eos_token
        if chat_template is not None:
            self.chat_template, self.chat_template_source = chat_template, "option"
        else:
            self.chat_template, self.chat_template_source = _read_chat_template(self.path, tokenizer)
        self.tokenizer = tokenizer
        self.processor = _image_only_processor_class()(image_processor=image_processor, tokenizer=tokenizer,
                                                       chat_template=self.chat_template)

        kw = {dtype_kwarg(): self.dtype}
        if attn_implementation:
            kw["attn_implementation"] = attn_implementation
        if self.device != "cpu":
            kw["device_map"] = self.device
        try:
            model = AutoModelForImageTextToText.from_pretrained(self.path, **kw)
        except (OSError, ValueError, KeyError, TypeError, RuntimeError) as e:
            raise load_error("hf", self.path, e) from None
        if self.device == "cpu":
            model = model.to(self.device)
        gc = model.generation_config.__class__.from_dict(model.generation_config.to_dict())
        eos = gc.eos_token_id if gc.eos_token_id is not None else tokenizer.eos_token_id
        self.eos_ids = frozenset([eos] if isinstance(eos, int) else list(eos or []))
        gc.eos_token_id = sorted(self.eos_ids) if len(self.eos_ids) > 1 else next(iter(self.eos_ids), None)
        gc.pad_token_id = tokenizer.pad_token_id if gc.pad_token_id is None else gc.pad_token_id
        gc.do_sample = False
        gc.num_beams = 1
        gc.temperature = gc.top_p = gc.top_k = None
        gc.max_new_tokens = self.max_new_tokens
        gc.max_length = None
        if repetition_penalty is not None:
            gc.repetition_penalty = float(repetition_penalty)
        model.generation_config = gc  # generate() fills unset flags from the model's own config
        self.generation_config = gc
        if self.adapter is not None:
            try:
                from peft import PeftModel
            except ImportError as e:
                raise BackendUnavailable(f"hf: adapter= needs peft ({e}); pip install 'vlmplan[hf]'") from None
            try:
                model = PeftModel.from_pretrained(model, str(self.adapter))
            except (OSError, ValueError, KeyError, RuntimeError) as e:
                raise load_error("hf adapter", self.adapter, e) from None
        self.model = model.eval()
        self._torch = torch

    # ---------------------------------------------------------------------------- identity
    @property
    def pixel_bounds(self) -> tuple[int | None, int | None]:
        """(min_pixels, max_pixels) the image processor actually uses."""
        ip = self.processor.image_processor
        size = getattr(ip, "size", None) or {}
        get = size.get if isinstance(size, dict) else (lambda k, d=None: getattr(size, k, d))
        lo = get("shortest_edge", None) or getattr(ip, "min_pixels", None)
        hi = get("longest_edge", None) or getattr(ip, "max_pixels", None)
        return lo, hi

    @property
    def backend_id(self) -> str:
        """Model path, adapter (with a fingerprint of its weights), dtype and generation settings."""
        lo, hi = self.pixel_bounds
        parts = [f"hf:{self.path.resolve()}"]
        if self.adapter is not None:
            parts.append(f"adapter={self.adapter.resolve()}@{_fingerprint(self.adapter)}")
        tmpl = hashlib.sha256(self.chat_template.encode()).hexdigest()[:8]
        rp = self.generation_config.repetition_penalty
        parts.append(f"dtype={str(self.dtype).replace('torch.', '')} greedy max_new_tokens={self.max_new_tokens} "
                     f"pixels={lo}-{hi} rep={rp} template={tmpl}")
        return "|".join(parts)

    # ---------------------------------------------------------------------------- encoding
    def format_prompt(self, prompt: Prompt) -> str:
        """The chat-formatted text of one prompt (system turn, user turn with the text then one
        image placeholder per image, assistant turn opened)."""
        content = [{"type": "text", "text": prompt.text}] + [{"type": "image"} for _ in prompt.images]
        messages = ([{"role": "system", "content": prompt.system}] if prompt.system else [])
        messages.append({"role": "user", "content": content})
        return self.tokenizer.apply_chat_template(messages, chat_template=self.chat_template, tokenize=False,
                                                  add_generation_prompt=True)

    def encode(self, prompts: Sequence[Prompt]):
        """Model inputs for a batch of prompts: left-padded input_ids / attention_mask,
        mm_token_type_ids, pixel_values and image_grid_thw, on the model's device."""
        from PIL import Image
        import numpy as np

        texts = [self.format_prompt(p) for p in prompts]
        images = [Image.fromarray(np.asarray(im, np.uint8)) for p in prompts for im in p.images]
        kw = dict(text=texts, padding=True, return_tensors="pt")
        if images:
            kw["images"] = images
        enc = self.processor(**kw)
        enc = enc.to(self.model.device)
        if "pixel_values" in enc:
            enc["pixel_values"] = enc["pixel_values"].to(self.dtype)
        return enc

    # ---------------------------------------------------------------------------- generation
    def complete_many(self, prompts: Sequence[Prompt]) -> list[tuple[str, dict]]:
        """Greedy replies for many prompts, ``batch_size`` per ``generate`` call; each with its
        usage (prompt_tokens without padding, completion_tokens up to and including the stop token)."""
        out: list[tuple[str, dict]] = []
        for i in range(0, len(prompts), self.batch_size):
            chunk = list(prompts[i:i + self.batch_size])
            enc = self.encode(chunk)
            oom = getattr(self._torch.cuda, "OutOfMemoryError", MemoryError)
            try:
                with self._torch.inference_mode():
                    seq = self.model.generate(**enc, generation_config=self.generation_config)
            except oom:
                raise VlmError(f"hf: out of GPU memory with {len(chunk)} prompts per batch; lower batch_size= "
                               "or max_pixels= (or image_size=)") from None
            new = seq[:, enc["input_ids"].shape[1]:].tolist()
            n_prompt = enc["attention_mask"].sum(dim=1).tolist()
            for ids, n_in in zip(new, n_prompt):
                n = next((k + 1 for k, t in enumerate(ids) if t in self.eos_ids), len(ids))
                text = self.tokenizer.decode(ids[:n], skip_special_tokens=True).strip()
                out.append((text, {"prompt_tokens": int(n_in), "completion_tokens": n}))
        return out

    def complete(self, prompt: Prompt) -> tuple[str, dict]:
        return self.complete_many([prompt])[0]

    def ask_many(self, prompts: Sequence[Prompt], parses: Sequence | None = None) -> list:
        """:meth:`ask` for many prompts at once, with the same cache, accounting and re-ask rules,
        misses generated in batches of ``batch_size`` (identical prompts once).

        ``parses``: one function of the reply text per prompt (or None for raw texts). Only
        replies that parse are cached and recorded; a cached reply that does not parse is a miss;
        a fresh one that does not parse is counted in ``usage.parse_failures`` and re-asked up to
        ``reparse_retries`` times. Returns one value per prompt, or, for a prompt whose last
        reply did not parse, the ReplyParseError (the caller decides when to raise it).
        """
        import time

        n = len(prompts)
        parses = list(parses) if parses is not None else [None] * n
        keys = [p.key(self.backend_id) for p in prompts]
        unset = object()
        values: list = [unset] * n
        todo: dict[str, list[int]] = {}

        def parsed(i: int, text: str):
            return parses[i](text) if parses[i] is not None else text

        for i, k in enumerate(keys):
            if k in todo:
                todo[k].append(i)
                continue
            hit = self.cache.get(k) if self.cache is not None else None
            if hit is not None:
                try:
                    values[i] = parsed(i, hit)
                except ReplyParseError:
                    pass  # a stale malformed entry: ask again and overwrite it
                else:
                    self.usage.add(cache_hits=1)
                    self._record(k, prompts[i], hit)
                    continue
            todo[k] = [i]
        attempts = 1 + (max(0, int(self.reparse_retries)) if any(f is not None for f in parses) else 0)
        pending = list(todo.items())
        for attempt in range(attempts):
            again = []
            for b in range(0, len(pending), self.batch_size):
                chunk = pending[b:b + self.batch_size]
                batch = [prompts[idx[0]] for _, idx in chunk]
                t0 = time.perf_counter()
                results = self.complete_many(batch)
                self.usage.add(seconds=time.perf_counter() - t0)
                for (k, idx), p, (text, info) in zip(chunk, batch, results):
                    self.usage.add(calls=1, images=len(p.images), prompt_tokens=info.get("prompt_tokens", 0),
                                   completion_tokens=info.get("completion_tokens", 0))
                    try:
                        got = [parsed(i, text) for i in idx]
                    except ReplyParseError as e:
                        self.usage.add(parse_failures=1)
                        if attempt < attempts - 1:
                            self.usage.add(retries=1)
                            again.append((k, idx))
                        else:
                            for i in idx:
                                values[i] = e
                        continue
                    if self.cache is not None:
                        self.cache.put(k, text, backend=self.backend_id, kind=p.kind, text=p.text)
                    self._record(k, p, text)
                    for i, v in zip(idx, got):
                        values[i] = v
            pending = again
            if not pending:
                break
        return values

    # ---------------------------------------------------------------------------- judging
    def judge(self, views: Sequence, pois, request: str | None = None, scene=None,
              mode: JudgeMode = "batched") -> list[Judgement]:
        return self.judge_many([JudgeQuery(views, tuple(pois), request)], scene=scene, mode=mode)[0]

    def judge_many(self, queries: Sequence[JudgeQuery], scene=None, mode: JudgeMode = "batched",
                   progress=None) -> list[list[Judgement]]:
        """All prompts of all queries (one per viewpoint, or one per POI with mode='per_poi')
        through :meth:`ask_many`: generated in batches of ``batch_size``, parsed strictly, only
        parseable replies cached. As with the openai backend, a reply that does not parse does not
        stop the other queries; once all are done the first ReplyParseError in query order is
        raised (each failure already counted in ``usage.parse_failures``)."""
        from . import parse, prompts

        flat, parses, sizes = [], [], []
        for q in queries:
            image = prompts.views_image(q.views, self.image_size)
            groups = [list(q.pois)] if mode == "batched" else [[p] for p in q.pois]
            for g in groups:
                flat.append(prompts.judge_prompt(g, image, q.request))
                parses.append(lambda text, g=g: parse.parse_judge_reply(text, g))
            sizes.append(len(groups))
        values = self.ask_many(flat, parses)
        results: list[list[Judgement]] = []
        first_error: ReplyParseError | None = None
        pos = 0
        for size in sizes:
            mine, pos = values[pos:pos + size], pos + size
            errors = [v for v in mine if isinstance(v, ReplyParseError)]
            if errors:
                first_error = first_error or errors[0]
                results.append([])
            else:
                results.append([j for v in mine for j in v])
            if progress is not None:
                progress.update(1)
        if first_error is not None:
            raise first_error
        return results

    def describe(self) -> dict:
        lo, hi = self.pixel_bounds
        usage = {f.name: getattr(self.usage, f.name) for f in fields(self.usage) if not f.name.startswith("_")}
        return {"backend": self.spec, **usage, "model": str(self.path), "adapter": str(self.adapter) if self.adapter else None,
                "device": self.device, "dtype": str(self.dtype).replace("torch.", ""),
                "max_new_tokens": self.max_new_tokens, "min_pixels": lo, "max_pixels": hi}
