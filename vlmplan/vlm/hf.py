"""Local transformers backend: the Qwen2.5-VL family from a directory, optionally with a LoRA adapter.

``make_vlm("hf:/models/Qwen2.5-VL-7B-Instruct", adapter="runs/sft/adapter", dtype="bfloat16")``

**"This model with this adapter" as one spec:** ``hf:BASE_DIR+adapter=ADAPTER_DIR`` (the same
as ``make_vlm("hf:BASE_DIR", adapter="ADAPTER_DIR")``), usable wherever a VLM spec is (``--vlm``,
``plan(vlm=...)``, lists of judges to compare). The backend's ``spec`` is written in this form
whenever an adapter is loaded, so results are labelled with base and adapter.

* Weights come from a local directory only (a checkpoint saved with ``save_pretrained`` or a
  downloaded hub snapshot); nothing is fetched. A missing directory, a directory without a model,
  or missing torch / transformers / peft raise :class:`~vlmplan.errors.BackendUnavailable` with
  one line saying what to do.
* The processor is built without torchvision: the PIL image processor
  (``Qwen2VLImageProcessorPil`` in transformers 5, the slow ``Qwen2VLImageProcessor`` before) and
  a :class:`Qwen2_5_VLProcessor` subclass that has no video processor. Tokenizer, image-processor
  settings and chat template come from the model directory (a Qwen-style default template when the
  directory has none).
  (vlmplan.vlm.hf_processor; the loading helpers shared with GroundedSAM and CLIP are in
  vlmplan.hf_models).
* Decoding is greedy (``do_sample=False``), so answers are reproducible and cacheable.
  :meth:`HFVLM.send_many`, the backend's hook into the shared call loop (vlmplan.vlm.calls),
  runs all prompts of a ``judge_many`` call through ``generate`` in left-padded batches of
  ``batch_size``; greedy results equal one-at-a-time results.
* Prompt building, strict reply parsing, the disk cache and usage accounting are shared with the
  other prompted backends (:class:`~vlmplan.vlm.base.PromptedVLM`): a reply the parser rejects is
  a counted failure, never a 'yes', and is never cached. It is not re-asked either
  (``reparse_retries = 0``): greedy decoding would only repeat it; it becomes a 'no' or a
  ReplyParseError (``on_parse_failure``).

``import vlmplan.vlm.hf`` is cheap: torch, transformers and peft are imported when a model is made.
"""

from __future__ import annotations

import hashlib
import inspect
import time
from collections.abc import Sequence
from pathlib import Path

from ..errors import BackendUnavailable, VlmError
from ..hf_models import (dtype_kwarg, load_error, model_dir, pil_image_processor_class, require_torch_transformers,
                         resolve_device, resolve_dtype)
from .base import PromptedVLM
from .calls import OnReply
from .hf_processor import image_only_processor_class, read_chat_template
from .types import OnParseFailure, Prompt


ADAPTER_SEP = "+adapter="
"""Separates the base model directory from the adapter directory in an ``hf:`` spec."""


def split_adapter_spec(arg: str) -> tuple[str, str | None]:
    """('BASE_DIR', 'ADAPTER_DIR' or None) from the part of an ``hf:`` spec after the colon:
    ``BASE_DIR+adapter=ADAPTER_DIR`` or ``BASE_DIR``. An empty side is a VlmError."""
    base, sep, adapter = str(arg).partition(ADAPTER_SEP)
    if not sep:
        return base, None
    if not base.strip() or not adapter.strip() or ADAPTER_SEP in adapter:
        raise VlmError(f"hf: bad spec {'hf:' + str(arg)!r}; the form is hf:BASE_DIR or hf:BASE_DIR{ADAPTER_SEP}ADAPTER_DIR")
    return base, adapter


def adapter_spec(base: str, adapter: str | Path | None) -> str:
    """The ``hf:`` spec of a base model directory with an optional adapter directory."""
    return f"hf:{base}" + (f"{ADAPTER_SEP}{adapter}" if adapter else "")


def _fingerprint(path: Path) -> str:
    """Size and mtime of a directory's weight files (so a retrained adapter in the same place does
    not reuse cached answers)."""
    h = hashlib.sha256()
    for f in sorted(path.glob("*.safetensors")) + sorted(path.glob("*.bin")):
        st = f.stat()
        h.update(f"{f.name}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:12]


def prompt_messages(prompt: Prompt) -> list[dict]:
    """The chat messages of one prompt: a system turn, a user turn with the text then one image
    placeholder per image (the layout SFT records are trained on, vlmplan.sft)."""
    content = [{"type": "text", "text": prompt.text}] + [{"type": "image"} for _ in prompt.images]
    messages = ([{"role": "system", "content": prompt.system}] if prompt.system else [])
    messages.append({"role": "user", "content": content})
    return messages


def chat_text(tokenizer, chat_template: str, prompt: Prompt, answer: str | None = None) -> str:
    """The chat-formatted text of one prompt with the assistant turn opened (as sent at
    inference) or, with ``answer``, that text followed by the answer and the end of the turn
    (as trained: the inference text is always its prefix)."""
    text = tokenizer.apply_chat_template(prompt_messages(prompt), chat_template=chat_template, tokenize=False,
                                         add_generation_prompt=True)
    if answer is None:
        return text
    return text + answer + (tokenizer.eos_token or "")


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
    on_parse_failure: a judge reply that does not parse is a 'no' per POI ('no') or raises ('raise').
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
                 reparse_retries: int = 0, on_parse_failure: OnParseFailure = "no", **unknown):
        super().__init__(on_parse_failure)
        if unknown:
            valid = [n for n in inspect.signature(HFVLM.__init__).parameters if n not in ("self", "path", "unknown")]
            raise VlmError(f"hf: unknown option(s) {', '.join(sorted(unknown))}; valid: {', '.join(valid)}")
        self.reparse_retries = int(reparse_retries)
        path, spec_adapter = split_adapter_spec(path)
        if spec_adapter is not None:
            if adapter and Path(adapter).expanduser().resolve() != Path(spec_adapter).expanduser().resolve():
                raise VlmError(f"hf: two adapters given ({spec_adapter} in the spec, {adapter} as adapter=); give one")
            adapter = spec_adapter
        self.spec = adapter_spec(path, adapter)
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
            self.chat_template, self.chat_template_source = read_chat_template(self.path, tokenizer)
        self.tokenizer = tokenizer
        self.processor = image_only_processor_class()(image_processor=image_processor, tokenizer=tokenizer,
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
        return chat_text(self.tokenizer, self.chat_template, prompt)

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

    def send_many(self, prompts: Sequence[Prompt], on_reply: OnReply) -> None:
        """The call loop's hook: greedy replies in batches of ``batch_size``, each batch's replies
        handed to ``on_reply`` (and so cached) as soon as its ``generate`` returns."""
        for b in range(0, len(prompts), self.batch_size):
            chunk = list(prompts[b:b + self.batch_size])
            t0 = time.perf_counter()
            results = self.complete_many(chunk)
            seconds = (time.perf_counter() - t0) / len(chunk)  # the batch's time, shared by its prompts
            for k, (text, info) in enumerate(results):
                on_reply(b + k, text, {**info, "seconds": seconds})

    def describe(self) -> dict:
        lo, hi = self.pixel_bounds
        return {**super().describe(), "model": str(self.path), "adapter": str(self.adapter) if self.adapter else None,
                "device": self.device, "dtype": str(self.dtype).replace("torch.", ""),
                "max_new_tokens": self.max_new_tokens, "min_pixels": lo, "max_pixels": hi}
