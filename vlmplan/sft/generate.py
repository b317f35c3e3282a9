"""``vlmplan sft-data``: records of several scenes, written with their images, formats and manifest."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from .. import __version__
from ..truth import require_annotated
from ..scenes import load_scene
from .data import SftDataConfig, scene_records
from .formats import formats_of, write_records
from .manifest import DATA_MANIFEST, VERSION, write_json


def generate_sft_data(scenes: Sequence, out_dir, config: SftDataConfig = SftDataConfig(), fmt: str = "hf",
                      progress: bool = True) -> dict:
    """Records for every scene (names, paths or Scenes) written under ``out_dir``:
    ``labels.jsonl``, the chosen formats (``hf.jsonl``, ``openai.jsonl``), ``images/`` and
    ``manifest.json``; returns the manifest."""
    formats_of(fmt)  # an unknown format fails before any rendering
    loaded = [(s, s if hasattr(s, "objects") else load_scene(s)) for s in scenes]
    for _, sc in loaded:
        require_annotated(sc, "sft-data (its labels)")
    names = [sc.name for _, sc in loaded]
    if len(set(names)) != len(names):
        raise ValueError(f"scene names must differ (records are keyed by them): {', '.join(names)}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records, per_scene = [], []
    for spec, sc in loaded:
        recs, summary = scene_records(sc, out, config, progress)
        records += recs
        per_scene.append({**summary, "spec": spec if isinstance(spec, str) else sc.name})
    files = write_records(records, out, fmt)
    totals = {rel: {k: sum(s["relations"][rel][k] for s in per_scene) for k in ("records", "positive", "negative")}
              for rel in config.relations}
    manifest = {"version": VERSION, "kind": "vlmplan-sft-data", "vlmplan": __version__,
                "scenes": per_scene, "seed": config.seed, "points": config.points,
                "relations": list(config.relations), "render_size": config.render_size,
                "image_size": config.image_size, "mode": "per_poi", "cross_relations": config.cross_relations,
                "files": files, "records": len(records), "datapoints": sum(s["datapoints"] for s in per_scene),
                "images": 6 * sum(s["datapoints"] for s in per_scene), "counts": totals}
    write_json(out / DATA_MANIFEST, manifest)
    return manifest


__all__ = ["generate_sft_data"]
