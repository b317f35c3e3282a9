"""What an SFT dataset and an adapter were made from, and the check that keeps evaluation off
the training scenes.

* ``<data>/manifest.json`` (written by ``sft-data``): the scenes (name, the spec given, source
  path), seed, points, relations, render and image sizes, formats, and the counts per scene and
  relation (records, positives, negatives, datapoints).
* ``<adapter>/sft_manifest.json`` (written by ``sft-train``): the base model, the data directory,
  the training config, the loss at the start and end, and a copy of the data manifest, so an
  adapter names the scenes it was trained on wherever it is moved.
* :func:`check_not_trained_on` raises :class:`TrainingOverlap` (one line) when an evaluation scene
  is one of them; ``vlmplan winrate`` calls it before any work unless ``--allow-overlap``.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Iterable
from pathlib import Path

from ..errors import VlmplanError

DATA_MANIFEST = "manifest.json"
ADAPTER_MANIFEST = "sft_manifest.json"
VERSION = 1


class TrainingOverlap(VlmplanError):
    """An evaluation scene is in the adapter's training manifest."""


class ManifestError(VlmplanError):
    """A missing or unreadable SFT manifest."""


def write_json(path: Path, data: dict) -> Path:
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    tmp.replace(path)
    return path


def read_manifest(path: Path) -> dict:
    """A data directory's manifest.json or an adapter's sft_manifest.json (a directory or a file)."""
    p = Path(path).expanduser()
    if p.is_dir():
        p = p / (ADAPTER_MANIFEST if (p / ADAPTER_MANIFEST).is_file() else DATA_MANIFEST)
    if not p.is_file():
        raise ManifestError(f"no SFT manifest at {p} (sft-data writes manifest.json, sft-train sft_manifest.json)")
    try:
        return json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ManifestError(f"unreadable SFT manifest {p}: {e}") from None


def trained_scenes(manifest: dict) -> list[dict]:
    """The scenes an adapter (or a dataset) was made from: [{"name", "spec", "source"}]."""
    data = manifest.get("data_manifest", manifest)
    return list(data.get("scenes", []))


def _keys_of_scene(s) -> set[str]:
    """Names a scene may be asked by: its name, the spec given, its source file (and that file's stem)."""
    keys: set[str] = set()
    if isinstance(s, dict):
        vals = [s.get("name"), s.get("spec"), s.get("source")]
    elif isinstance(s, str):
        vals = [s]
    else:  # a Scene
        vals = [getattr(s, "name", None), getattr(s, "source", None)]
    for v in vals:
        if not v:
            continue
        v = str(v)
        keys.add(v)
        p = Path(v)
        if p.suffix:
            keys.add(p.stem)
            try:
                keys.add(str(p.expanduser().resolve()))
            except OSError:
                pass
    return keys


def adapter_dir_of(vlm_spec_or_adapter_dir) -> Path | None:
    """The adapter directory a VLM (instance or spec) or a path names; None when there is none
    (a base model, a non-hf backend)."""
    a = getattr(vlm_spec_or_adapter_dir, "adapter", None)
    if a is not None:
        return Path(a)
    if not isinstance(vlm_spec_or_adapter_dir, (str, Path)):
        return None
    s = str(vlm_spec_or_adapter_dir)
    if s.startswith("hf:"):
        from ..vlm.hf import split_adapter_spec

        return None if (ad := split_adapter_spec(s[3:])[1]) is None else Path(ad)
    from ..vlm import _REGISTRY

    prefix, colon, _ = s.partition(":")
    if s in _REGISTRY or (colon and prefix in _REGISTRY):  # another backend: no adapter to check
        return None
    return Path(s)


def check_not_trained_on(vlm_spec_or_adapter_dir, scene_names: Iterable, allow_overlap: bool = False) -> list[str]:
    """Raise :class:`TrainingOverlap` when a scene of ``scene_names`` (names, paths or Scenes) is
    in the training manifest of the adapter that ``vlm_spec_or_adapter_dir`` names (an adapter
    directory, ``hf:BASE+adapter=DIR``, or an HF VLM made with an adapter). With
    ``allow_overlap`` it warns instead. Returns the overlapping scenes. A VLM without an adapter
    has nothing to check; an adapter directory without ``sft_manifest.json`` is a
    :class:`ManifestError` unless ``allow_overlap``."""
    adapter = adapter_dir_of(vlm_spec_or_adapter_dir)
    if adapter is None:
        return []
    try:
        manifest = read_manifest(adapter if adapter.is_file() else adapter / ADAPTER_MANIFEST)
    except ManifestError:
        if allow_overlap:
            return []
        raise ManifestError(f"adapter {adapter} has no {ADAPTER_MANIFEST}, so its training scenes are unknown; "
                            "pass --allow-overlap to evaluate it anyway") from None
    trained = trained_scenes(manifest)
    trained_keys = [(t.get("name", "?"), _keys_of_scene(t)) for t in trained]
    overlap = []
    for s in scene_names:
        keys = _keys_of_scene(s)
        for name, tk in trained_keys:
            if keys & tk:
                overlap.append(name)
                break
    if overlap and not allow_overlap:
        raise TrainingOverlap(f"adapter {adapter} was trained on scene(s) {', '.join(overlap)} "
                              f"(its {ADAPTER_MANIFEST}); evaluate on other scenes or pass --allow-overlap")
    if overlap:
        warnings.warn(f"evaluating adapter {adapter} on its training scene(s) {', '.join(overlap)} (--allow-overlap)",
                      stacklevel=2)
    return overlap


__all__ = ["DATA_MANIFEST", "ADAPTER_MANIFEST", "TrainingOverlap", "ManifestError", "write_json", "read_manifest",
           "trained_scenes", "adapter_dir_of", "check_not_trained_on"]
