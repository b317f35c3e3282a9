"""SFT on the paper's spatial relations (section IV-A, Table I +SFT rows): data, LoRA training,
and the manifests that keep evaluation off the training scenes.

An application layer (like :mod:`vlmplan.eval`, whose protocol and relation definitions it uses):
the core never imports it, and importing it imports neither torch, transformers nor peft
(:mod:`.train` does that when training starts).

* :mod:`.data`: datapoints from the Table I protocol, their six views, balanced records
  (datapoint x POI x relation) with the judge prompt and the ground-truth answer
  (:func:`scene_records`); :mod:`.generate`: over scenes, with images, formats and manifest
  (:func:`generate_sft_data`, what ``vlmplan sft-data`` runs);
* :mod:`.formats`: HF chat records (``hf.jsonl``, what ``sft-train`` reads), OpenAI vision
  fine-tuning JSONL (``openai.jsonl``), ``labels.jsonl``;
* :mod:`.train`: LoRA on Qwen2.5-VL's language model with transformers + peft
  (:func:`train_lora`, what ``vlmplan sft-train`` runs);
* :mod:`.manifest`: ``manifest.json`` / ``sft_manifest.json`` and :func:`check_not_trained_on`.

The adapter is used as ``hf:BASE_DIR+adapter=ADAPTER_DIR`` (or ``--vlm hf:BASE --adapter DIR``).
"""

from __future__ import annotations

from .data import PAPER_RELATIONS, SftDataConfig, SftRecord, points_per_relation, scene_records
from .generate import generate_sft_data
from .formats import FORMATS, hf_messages, openai_messages, prompt_parts, read_jsonl, write_records
from .train import LANGUAGE_LORA_TARGETS, SftTrainConfig, train_lora
from .manifest import (ADAPTER_MANIFEST, DATA_MANIFEST, ManifestError, TrainingOverlap, check_not_trained_on,
                       read_manifest, trained_scenes)

__all__ = ["PAPER_RELATIONS", "SftDataConfig", "SftRecord", "generate_sft_data", "points_per_relation",
           "scene_records", "FORMATS", "hf_messages", "openai_messages", "prompt_parts", "read_jsonl",
           "write_records", "ADAPTER_MANIFEST", "DATA_MANIFEST", "ManifestError", "TrainingOverlap",
           "check_not_trained_on", "read_manifest", "trained_scenes",
           "LANGUAGE_LORA_TARGETS", "SftTrainConfig", "train_lora"]
