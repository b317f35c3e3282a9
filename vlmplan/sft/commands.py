"""The ``vlmplan sft-data`` and ``vlmplan sft-train`` subcommands (parsers and runners; vlmplan.cli
adds them). Every user mistake is checked before any rendering or loading and is one line."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import VlmplanError
from ..relations import RELATION_NAMES


def add_parsers(sub) -> None:
    """Add sft-data and sft-train to the `vlmplan` subparsers."""
    d = sub.add_parser("sft-data", help="SFT records on the paper's spatial relations (six views + judge prompt + "
                       "ground-truth answer)", formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    d.add_argument("--scene", action="append", required=True, help="annotated scene (built-in name or mesh path), "
                   "repeatable; keep them disjoint from the evaluation scenes")
    d.add_argument("--points", type=int, default=60, help="datapoints (viewpoints) per scene, spread over the relations")
    d.add_argument("--relations", default="over,inside,in_front,around", help="comma-separated relations")
    d.add_argument("--format", default="hf", help="hf (hf.jsonl, what sft-train reads), openai (openai.jsonl), or both")
    d.add_argument("--seed", type=int, default=0)
    d.add_argument("--render-size", type=int, default=256, help="pixels per side of each of the six views")
    d.add_argument("--image-size", type=int, default=512, help="pixels per view side in the composite the judge sees "
                   "(match the backend's image_size)")
    d.add_argument("--no-cross-relations", action="store_true", help="label each datapoint only under the relation "
                   "it was sampled for")
    d.add_argument("--out", required=True, help="output directory")

    t = sub.add_parser("sft-train", help="LoRA fine-tuning of a local Qwen2.5-VL on sft-data records",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    t.add_argument("--data", required=True, help="an sft-data output directory (reads hf.jsonl)")
    t.add_argument("--base", required=True, help="base model directory (Qwen2.5-VL, saved with save_pretrained)")
    t.add_argument("--out", required=True, help="adapter directory to write")
    t.add_argument("--epochs", type=float, default=3.0)
    t.add_argument("--lr", type=float, default=2e-4)
    t.add_argument("--lora-r", type=int, default=16)
    t.add_argument("--lora-alpha", type=int, default=32)
    t.add_argument("--lora-dropout", type=float, default=0.05)
    t.add_argument("--max-steps", type=int, default=None, help="stop after this many optimiser steps")
    t.add_argument("--batch-size", type=int, default=1)
    t.add_argument("--grad-accum", type=int, default=8, help="gradient accumulation steps per optimiser step")
    t.add_argument("--max-pixels", type=int, default=None, help="pixel bound per image (default: the model's)")
    t.add_argument("--device", default="auto", help="auto, cpu, cuda, cuda:1, ...")
    t.add_argument("--dtype", default="auto", help="auto (bfloat16 on a GPU, float32 on CPU), float32, bfloat16")
    t.add_argument("--gradient-checkpointing", action="store_true", help="trade compute for activation memory")
    t.add_argument("--seed", type=int, default=0)


def run_sft_data(args) -> int:
    from .data import SftDataConfig
    from .generate import generate_sft_data
    from .formats import formats_of

    relations = tuple(r.strip() for r in args.relations.split(",") if r.strip())
    bad = [r for r in relations if r not in RELATION_NAMES]
    if bad or not relations:
        raise VlmplanError(f"unknown relation(s) {', '.join(bad) or '(none)'}; valid: {', '.join(RELATION_NAMES)}")
    try:
        formats_of(args.format)
        config = SftDataConfig(points=args.points, relations=relations, seed=args.seed, render_size=args.render_size,
                               image_size=args.image_size, cross_relations=not args.no_cross_relations)
    except ValueError as e:
        raise VlmplanError(str(e)) from None
    try:  # every scene is loaded (and checked for annotations) before any rendering
        m = generate_sft_data(list(args.scene), args.out, config, fmt=args.format)
    except ValueError as e:
        raise VlmplanError(str(e)) from None
    counts = ", ".join(f"{r} {c['positive']}+/{c['negative']}-" for r, c in m["counts"].items())
    print(f"wrote {m['records']} records from {m['datapoints']} datapoints ({m['images']} views) of "
          f"{', '.join(s['name'] for s in m['scenes'])} to {args.out}: {counts}; files "
          f"{', '.join(m['files'].values())}, manifest.json")
    return 0


def run_sft_train(args) -> int:
    from .train import SftTrainConfig, train_lora

    data = Path(args.data)
    if not (data / "hf.jsonl").is_file():
        raise VlmplanError(f"no hf.jsonl in {data}; run `vlmplan sft-data --format hf` (or both) first")
    base = Path(args.base).expanduser()
    if not (base / "config.json").is_file():
        raise VlmplanError(f"no model at {base} (config.json expected); pass a Qwen2.5-VL checkpoint directory")
    try:
        config = SftTrainConfig(epochs=args.epochs, lr=args.lr, lora_r=args.lora_r, lora_alpha=args.lora_alpha,
                                lora_dropout=args.lora_dropout, max_steps=args.max_steps, batch_size=args.batch_size,
                                grad_accum=args.grad_accum, max_pixels=args.max_pixels, device=args.device,
                                dtype=args.dtype, gradient_checkpointing=args.gradient_checkpointing, seed=args.seed)
    except ValueError as e:
        raise VlmplanError(str(e)) from None
    result = train_lora(data, base, args.out, config)
    print(f"trained {result['steps']} steps on {result['records']} records ({result['device']}, {result['dtype']}): "
          f"loss {result['first_loss']:.4f} -> {result['last_loss']:.4f}; wrote {args.out} (adapter, "
          f"sft_manifest.json, train_log.csv, loss.png)")
    print(f"use it as --vlm hf:{base} --adapter {args.out}  (or the spec hf:{base}+adapter={args.out})")
    return 0
