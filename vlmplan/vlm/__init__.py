"""The VLM boundary: a registry of backends chosen by a spec string, imported lazily.

=====================  =================================================================
``oracle``             ground truth from the scene's annotations (default offline)
``sim:<model>``        oracle + structured errors calibrated to paper Table I: gpt-4o,
                       gpt-4o-mini, qwen2.5-vl-7b, each also with +sft; ``sim:p=0.9`` flat
``openai:<model>``     OpenAI-compatible chat API (official SDK); ``base_url=`` for
                       vLLM / Ollama / LM Studio; key from OPENAI_API_KEY
``hf:<path>``          local transformers Qwen2.5-VL (optional ``adapter=<path>``)
``replay:<file>``      answers from a recorded transcript
=====================  =================================================================

Modules: ``types`` (Judgement, Usage, Prompt, JudgeQuery), ``prompts`` and ``parse`` (what is
asked, how replies are read), ``calls`` (the one cache -> send -> parse -> re-ask loop of the
prompted backends), ``base`` (the protocol), ``cache``, and one module per backend family.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from ..errors import UnknownBackend
from .base import VLM, PromptedVLM
from .cache import DiskCache
from .types import Judgement, JudgeMode, JudgeQuery, OnParseFailure, Prompt, Usage


@dataclass(frozen=True)
class BackendEntry:
    prefix: str
    """Spec prefix before ':' (or the whole spec when ``takes_arg`` is False)."""
    target: str
    """'module:factory' imported only when the backend is made."""
    help: str
    """One line for `available_backends()`."""
    takes_arg: bool = True
    paid: bool = False
    """Cache by default (each call costs money or minutes)."""


_REGISTRY: dict[str, BackendEntry] = {}


def register_backend(entry: BackendEntry) -> None:
    _REGISTRY[entry.prefix] = entry


for _e in (
    BackendEntry("oracle", "vlmplan.vlm.oracle:OracleJudge", "ground truth from the scene", takes_arg=False),
    BackendEntry("sim", "vlmplan.vlm.simulated:SimulatedJudge", "oracle + errors calibrated to Table I (sim:gpt-4o, sim:p=0.9)"),
    BackendEntry("openai", "vlmplan.vlm.openai:OpenAIVLM", "OpenAI-compatible chat API (openai:gpt-4o)", paid=True),
    BackendEntry("hf", "vlmplan.vlm.hf:HFVLM", "local transformers Qwen2.5-VL (hf:/path/to/model)", paid=True),
    BackendEntry("replay", "vlmplan.vlm.replay:ReplayVLM", "recorded transcript (replay:run/transcript.jsonl)"),
):
    register_backend(_e)


def available_backends() -> list[str]:
    """Spec forms that make_vlm accepts."""
    return [e.prefix if not e.takes_arg else f"{e.prefix}:<{'model' if e.prefix != 'replay' else 'file'}>"
            for e in _REGISTRY.values()]


def make_vlm(spec: str | VLM, cache: bool | str | Path | None = None, **options) -> VLM:
    """A backend from its spec string (see the module table); a VLM instance passes through.

    cache: True = the default disk cache, a path = a cache there, False = none, None = on for
    paid backends (openai, hf) only. Other options go to the backend (seed=, base_url=, ...);
    every prompted backend (openai, hf, replay) takes ``on_parse_failure='no'|'raise'``: what a
    judge reply that never parses becomes (default 'no': a counted, logged 'no' per POI).
    """
    if isinstance(spec, VLM):
        return spec
    if not isinstance(spec, str) or not spec.strip():
        raise UnknownBackend(str(spec), available_backends())
    prefix, _, arg = spec.strip().partition(":")
    entry = _REGISTRY.get(prefix)
    if entry is None or (entry.takes_arg and not arg) or (not entry.takes_arg and arg):
        raise UnknownBackend(spec, available_backends())
    module, _, name = entry.target.partition(":")
    factory = getattr(importlib.import_module(module), name)
    vlm = factory(arg, **options) if entry.takes_arg else factory(**options)
    if isinstance(vlm, PromptedVLM):
        use = entry.paid if cache is None else cache
        if use:
            vlm.cache = DiskCache(None if use is True else use)
    return vlm


__all__ = ["VLM", "PromptedVLM", "Judgement", "JudgeMode", "JudgeQuery", "OnParseFailure", "Prompt", "Usage",
           "make_vlm", "available_backends", "register_backend", "BackendEntry"]
