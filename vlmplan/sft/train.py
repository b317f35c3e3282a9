"""LoRA fine-tuning of a local Qwen2.5-VL on ``sft-data`` records, with transformers + peft.

* LoRA adapters on the **language model's** linear layers only (attention q/k/v/o and the MLP's
  gate/up/down projections; the regex :data:`LANGUAGE_LORA_TARGETS` skips the vision tower); every
  other weight, the vision tower and its merger included, is frozen.
* Each record is formatted exactly as the ``hf:`` backend formats a judge prompt at inference
  (:func:`vlmplan.vlm.hf.chat_text`: the base directory's chat template, system turn, user text
  then the composite image, opened assistant turn), followed by the answer and the end-of-turn
  token. The loss is on the answer tokens only (every prompt token, image tokens included, is
  masked with -100).
* bfloat16 on a GPU that has it (else float32), float32 on CPU; AdamW with linear warm-up and
  decay, gradient clipping, gradient accumulation, optional gradient checkpointing.
* Writes the adapter (``adapter_config.json``, ``adapter_model.safetensors``), ``train_log.csv``
  (one row per optimiser step), ``loss.png`` and ``sft_manifest.json`` (:mod:`.manifest`).

A plain loop rather than TRL's ``SFTTrainer``: it needs nothing beyond transformers and peft and
keeps the prompt formatting identical to inference by construction. torch, transformers and peft
are imported when :func:`train_lora` runs, never at import.
"""

from __future__ import annotations

import csv
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from ..errors import BackendUnavailable, VlmplanError

LANGUAGE_LORA_TARGETS = r"^(?!.*\bvisual\b).*\.(q_proj|k_proj|v_proj|o_proj|gate_proj|up_proj|down_proj)$"
"""PEFT ``target_modules`` regex: the language model's projections, never the vision tower's
(``model.visual.*`` in transformers 5, ``visual.*`` in 4)."""


@dataclass(frozen=True)
class SftTrainConfig:
    """How ``sft-train`` fine-tunes (the defaults are a common LoRA recipe for Qwen2.5-VL-7B)."""

    epochs: float = 3.0
    """Passes over the records (fractions allowed); ``max_steps`` stops earlier."""
    lr: float = 2e-4
    """Peak learning rate of AdamW."""
    lora_r: int = 16
    """LoRA rank."""
    lora_alpha: int = 32
    """LoRA scaling numerator (the update is scaled by alpha / r)."""
    lora_dropout: float = 0.05
    """Dropout on the LoRA branch."""
    target_modules: str = LANGUAGE_LORA_TARGETS
    """PEFT target_modules (a regex on module names): the language model's projections."""
    max_steps: int | None = None
    """Stop after this many optimiser steps (None: ``epochs`` decides)."""
    batch_size: int = 1
    """Records per forward pass."""
    grad_accum: int = 8
    """Forward passes per optimiser step (effective batch = batch_size x grad_accum)."""
    warmup_ratio: float = 0.03
    """Fraction of the steps spent warming the learning rate up linearly (then linear decay to 0)."""
    weight_decay: float = 0.0
    """AdamW weight decay."""
    max_grad_norm: float = 1.0
    """Gradient clipping."""
    min_pixels: int | None = None
    """Pixel bounds of each image (None: the model directory's); use the same at inference."""
    max_pixels: int | None = None
    """Upper pixel bound of each image (None: the model directory's)."""
    device: str = "auto"
    """'auto' (cuda if available, else cpu), 'cpu', 'cuda', 'cuda:1', ..."""
    dtype: str = "auto"
    """'auto' (bfloat16 on a GPU that has it, else float32), 'float32', 'bfloat16'."""
    gradient_checkpointing: bool = False
    """Recompute activations in the backward pass (less memory, about 30% slower)."""
    shuffle: bool = True
    """Shuffle the records each epoch (seeded)."""
    seed: int = 0
    """Seed of the LoRA initialisation and the shuffling."""

    def __post_init__(self):
        if self.epochs <= 0 and not self.max_steps:
            raise ValueError("epochs must be > 0 (or give max_steps)")
        if self.lr <= 0 or self.lora_r < 1 or self.lora_alpha <= 0 or self.batch_size < 1 or self.grad_accum < 1:
            raise ValueError("lr, lora_alpha must be > 0 and lora_r, batch_size, grad_accum >= 1")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")
        if self.dtype not in ("auto", "float32", "bfloat16"):
            raise ValueError(f"unknown dtype {self.dtype!r}; valid: auto, float32, bfloat16")


def train_lora(data_dir, base_dir, out_dir, config: SftTrainConfig = SftTrainConfig(), progress: bool = True) -> dict:
    """Fine-tune LoRA adapters of ``base_dir`` on ``data_dir/hf.jsonl``; write them to ``out_dir``.
    Returns a summary: steps, records, first_loss, last_loss, losses, device, dtype, seconds."""
    from .formats import read_jsonl
    from .manifest import ADAPTER_MANIFEST, read_manifest, write_json

    data_dir, base_dir, out_dir = Path(data_dir), Path(base_dir).expanduser(), Path(out_dir)
    if not (data_dir / "hf.jsonl").is_file():
        raise VlmplanError(f"no hf.jsonl in {data_dir}; run `vlmplan sft-data --format hf` first")
    records = read_jsonl(data_dir / "hf.jsonl")
    if not records:
        raise VlmplanError(f"{data_dir / 'hf.jsonl'} has no records")
    data_manifest = read_manifest(data_dir) if (data_dir / "manifest.json").is_file() else {}
    torch, model, tokenizer, processor, template, device, dtype = _load(base_dir, config)
    examples = [_example(r, data_dir) for r in records]

    n_batches = math.ceil(len(examples) / config.batch_size)
    steps_per_epoch = max(1, math.ceil(n_batches / config.grad_accum))
    total = config.max_steps or max(1, math.ceil(config.epochs * steps_per_epoch))
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=config.lr, weight_decay=config.weight_decay)
    warm = int(config.warmup_ratio * total)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: (s + 1) / max(1, warm) if s < warm else max(0.0, (total - s) / max(1, total - warm)))
    gen = torch.Generator().manual_seed(config.seed)
    rows, t0 = [], time.perf_counter()
    bar = _progress(total, progress)
    model.train()
    step, micro, epoch, acc_loss, acc_n, acc_tokens = 0, 0, 0, 0.0, 0, 0
    while step < total:
        order = torch.randperm(len(examples), generator=gen).tolist() if config.shuffle else list(range(len(examples)))
        batches = [order[i:i + config.batch_size] for i in range(0, len(order), config.batch_size)]
        for bi, idx in enumerate(batches):
            enc, labels = _encode(processor, tokenizer, template, [examples[i] for i in idx], device, dtype)
            loss = model(**enc, labels=labels).loss
            (loss / config.grad_accum).backward()
            acc_loss, acc_n, acc_tokens = acc_loss + float(loss.detach()), acc_n + 1, acc_tokens + int((labels != -100).sum())
            micro += 1
            if micro % config.grad_accum and bi != len(batches) - 1:
                continue
            torch.nn.utils.clip_grad_norm_(params, config.max_grad_norm)
            opt.step()
            sched.step()
            opt.zero_grad(set_to_none=True)
            step += 1
            row = {"step": step, "epoch": round(epoch + (bi + 1) / len(batches), 4), "loss": acc_loss / acc_n,
                   "lr": sched.get_last_lr()[0], "answer_tokens": acc_tokens,
                   "seconds": round(time.perf_counter() - t0, 3)}
            rows.append(row)
            acc_loss, acc_n, acc_tokens, micro = 0.0, 0, 0, 0
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{row['loss']:.4f}")
            if step >= total:
                break
        epoch += 1
    if bar is not None:
        bar.close()

    out_dir.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(out_dir)
    _write_log(out_dir / "train_log.csv", rows)
    _plot(out_dir / "loss.png", rows)
    losses = [r["loss"] for r in rows]
    summary = {"steps": step, "records": len(records), "first_loss": losses[0], "last_loss": losses[-1],
               "losses": losses, "device": str(device), "dtype": str(dtype).replace("torch.", ""),
               "seconds": round(time.perf_counter() - t0, 2)}
    write_json(out_dir / ADAPTER_MANIFEST, {
        "version": 1, "kind": "vlmplan-sft-adapter", "base": str(base_dir.resolve()), "data": str(data_dir.resolve()),
        "chat_template_sha": _sha(template), "config": asdict(config),
        "result": {k: v for k, v in summary.items() if k != "losses"},
        "scenes": [s.get("name") for s in data_manifest.get("scenes", [])], "data_manifest": data_manifest})
    return summary


# --------------------------------------------------------------------------------------------

def _load(base_dir: Path, config: SftTrainConfig):
    from ..hf_models import dtype_kwarg, load_error, model_dir, pil_image_processor_class, require_torch_transformers, resolve_device
    from ..vlm.hf_processor import image_only_processor_class, read_chat_template

    require_torch_transformers("sft-train")
    try:
        from peft import LoraConfig, get_peft_model
    except ImportError as e:
        raise BackendUnavailable(f"sft-train needs peft ({e}); pip install 'vlmplan[hf]'") from None
    import torch
    from transformers import AutoModelForImageTextToText, AutoTokenizer

    base_dir = model_dir(str(base_dir), "sft-train", "pass --base a local Qwen2.5-VL checkpoint directory")
    device = resolve_device(config.device)
    if config.dtype == "auto":
        dtype = torch.bfloat16 if device != "cpu" and torch.cuda.is_bf16_supported() else torch.float32
    else:
        dtype = getattr(torch, config.dtype)
    torch.manual_seed(config.seed)
    try:
        tokenizer = AutoTokenizer.from_pretrained(base_dir)
        kw = {k: v for k, v in (("min_pixels", config.min_pixels), ("max_pixels", config.max_pixels)) if v is not None}
        image_processor = pil_image_processor_class("Qwen2VLImageProcessor").from_pretrained(base_dir, **kw)
        model = AutoModelForImageTextToText.from_pretrained(base_dir, **{dtype_kwarg(): dtype})
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as e:
        raise load_error("sft-train", base_dir, e) from None
    tokenizer.padding_side = "right"
    if tokenizer.pad_token is None:
        tokenizer.pad_token = tokenizer.eos_token
    template, _ = read_chat_template(base_dir, tokenizer)
    processor = image_only_processor_class()(image_processor=image_processor, tokenizer=tokenizer,
                                              chat_template=template)
    model = model.to(device)
    model.requires_grad_(False)
    if config.gradient_checkpointing:
        model.gradient_checkpointing_enable(gradient_checkpointing_kwargs={"use_reentrant": False})
        model.enable_input_require_grads()
    lora = LoraConfig(r=config.lora_r, lora_alpha=config.lora_alpha, lora_dropout=config.lora_dropout,
                      target_modules=config.target_modules, bias="none")
    model = get_peft_model(model, lora)
    return torch, model, tokenizer, processor, template, device, dtype


def _example(record: dict, data_dir: Path):
    """(Prompt, answer) of one HF chat record, its image loaded from the data directory."""
    import numpy as np
    from PIL import Image

    from ..vlm.types import Prompt
    from .formats import prompt_parts

    system, text, images, answer = prompt_parts(record["messages"])
    imgs = tuple(np.asarray(Image.open(data_dir / p).convert("RGB")) for p in images)
    return Prompt(system, text, imgs, kind="judge"), answer


def _encode(processor, tokenizer, template, batch, device, dtype):
    """Model inputs (right-padded) and labels: -100 everywhere but the answer tokens."""
    from PIL import Image

    from ..vlm.hf import chat_text

    prompts = [chat_text(tokenizer, template, p) for p, _ in batch]
    fulls = [chat_text(tokenizer, template, p, a) for p, a in batch]
    images = [Image.fromarray(im) for p, _ in batch for im in p.images]
    kw = {"images": images} if images else {}
    enc = processor(text=fulls, padding=True, return_tensors="pt", **kw)
    pre_enc = processor(text=prompts, padding=True, return_tensors="pt", **kw)
    pre, pre_len = pre_enc["input_ids"], pre_enc["attention_mask"].sum(dim=1)
    labels = enc["input_ids"].clone()
    for i in range(len(batch)):
        n_pre = int(pre_len[i])
        same = (enc["input_ids"][i, :n_pre] == pre[i, :n_pre])
        n_mask = n_pre if bool(same.all()) else int(same.int().cumprod(0).sum())  # common prefix
        labels[i, :n_mask] = -100
    labels[enc["attention_mask"] == 0] = -100
    enc = enc.to(device)
    if "pixel_values" in enc:
        enc["pixel_values"] = enc["pixel_values"].to(dtype)
    return enc, labels.to(device)


def _write_log(path: Path, rows) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["step", "epoch", "loss", "lr", "answer_tokens", "seconds"])
        w.writeheader()
        w.writerows(rows)


def _plot(path: Path, rows) -> None:
    from matplotlib.figure import Figure  # no pyplot: a notebook's backend stays as it is

    fig = Figure(figsize=(5, 3.2))
    ax = fig.add_subplot()
    ax.plot([r["step"] for r in rows], [r["loss"] for r in rows], marker="." if len(rows) < 50 else None)
    ax.set_xlabel("optimiser step")
    ax.set_ylabel("loss (answer tokens)")
    ax.set_title("sft-train")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _sha(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode()).hexdigest()[:8]


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="sft-train", unit="step")


__all__ = ["LANGUAGE_LORA_TARGETS", "SftTrainConfig", "train_lora"]
