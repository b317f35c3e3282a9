"""Segmenters: a mask and a saliency per POI and view, chosen by a spec string like the judge.

=================================  ===========================================================
``ground-truth``                   the renderer's object-id buffer; annotated scenes only
                                   (default for the ``oracle`` judge)
``groundedsam[:DINO_DIR,SAM_DIR]`` GroundingDINO + SAM through transformers, from the given
                                   directories or, without them, the local model cache
                                   (default for ``openai:``, ``hf:`` and ``replay:`` judges
                                   when its weights are found)
``vlm-box``                        the judge's own box per visible POI, cut to the nearest
                                   surface with the depth buffer (works with any prompted judge)
``sim``                            ground-truth masks with a real segmenter's mistakes at stated
                                   rates (bleeding, the wrong object, masks for absent POIs);
                                   annotated scenes only (default for the ``sim:`` judges)
=================================  ===========================================================

A real judge never silently gets ground truth: :func:`default_segmenter_spec` picks
``groundedsam`` for it and, when no weights are found, raises one line naming the choices.
Segmenters are imported lazily (GroundedSAM needs torch and transformers).
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

from ..errors import SegmenterError, UnknownSegmenter
from .types import SALIENCY_THRESHOLD, Segmentation, Segmenter, best_view, segmentation_from_mask

_REGISTRY: dict[str, str] = {
    "ground-truth": "vlmplan.segment.ground_truth:GroundTruthSegmenter",
    "groundedsam": "vlmplan.segment.groundedsam:GroundedSAMSegmenter",
    "vlm-box": "vlmplan.segment.vlm_box:VlmBoxSegmenter",
    "sim": "vlmplan.segment.simulated:SimulatedSegmenter",
}
GROUND_TRUTH_JUDGES = ("oracle", "sim")
"""Judge prefixes that answer from annotations, and so default to the ground-truth segmenter."""
DINO_REPOS = ("IDEA-Research/grounding-dino-tiny", "IDEA-Research/grounding-dino-base")
SAM_REPOS = ("facebook/sam-vit-base", "facebook/sam-vit-large", "facebook/sam-vit-huge")


def available_segmenters() -> list[str]:
    """Spec forms that make_segmenter accepts."""
    return ["ground-truth", "groundedsam", "groundedsam:DINO_DIR,SAM_DIR", "vlm-box", "sim"]


def _hub_cache() -> Path:
    env = os.environ.get("HF_HUB_CACHE") or os.environ.get("HUGGINGFACE_HUB_CACHE")
    if env:
        return Path(env)
    home = os.environ.get("HF_HOME")
    return (Path(home) if home else Path.home() / ".cache" / "huggingface") / "hub"


def _cached_snapshot(repo: str) -> Path | None:
    """The newest local snapshot of a hub repo that holds a config and weights, or None."""
    snaps = _hub_cache() / f"models--{repo.replace('/', '--')}" / "snapshots"
    if not snaps.is_dir():
        return None
    for d in sorted(snaps.iterdir(), key=lambda p: p.stat().st_mtime, reverse=True):
        if (d / "config.json").is_file() and any(d.glob("*.safetensors")) | any(d.glob("*.bin")):
            return d
    return None


def find_groundedsam_weights() -> tuple[Path, Path] | None:
    """(GroundingDINO dir, SAM dir) from $VLMPLAN_GROUNDING_DINO / $VLMPLAN_SAM or the local
    Hugging Face cache, or None. Looks on disk only; downloads nothing."""
    dino = os.environ.get("VLMPLAN_GROUNDING_DINO")
    sam = os.environ.get("VLMPLAN_SAM")
    d = Path(dino) if dino else next((p for p in map(_cached_snapshot, DINO_REPOS) if p), None)
    s = Path(sam) if sam else next((p for p in map(_cached_snapshot, SAM_REPOS) if p), None)
    return (d, s) if d is not None and s is not None else None


def default_segmenter_spec(vlm_spec: str) -> str:
    """The segmenter a judge gets when none is chosen: ground truth for the oracle, the simulated
    segmenter (ground truth with a real one's mistakes) for the simulated judges, GroundedSAM
    (when its weights are on disk) for every real judge, else a one-line error."""
    prefix = str(vlm_spec).partition(":")[0]
    if prefix == "sim":
        return "sim"
    if prefix in GROUND_TRUTH_JUDGES:
        return "ground-truth"
    if find_groundedsam_weights() is not None:
        return "groundedsam"
    raise SegmenterError(
        f"the {vlm_spec} judge needs a segmenter and no GroundedSAM weights are on disk; choose one: "
        "--segmenter groundedsam:DINO_DIR,SAM_DIR (local GroundingDINO and SAM checkpoints), "
        "--segmenter vlm-box (the judge's own boxes), or --segmenter ground-truth (annotated scenes only)")


def make_segmenter(spec: str | Segmenter | None, **options) -> Segmenter:
    """A segmenter from its spec (see the module table); a segmenter instance passes through."""
    if spec is not None and not isinstance(spec, str):
        return spec
    if not isinstance(spec, str) or not spec.strip():
        raise UnknownSegmenter(str(spec), available_segmenters())
    name, _, arg = spec.strip().partition(":")
    if name not in _REGISTRY or (arg and name != "groundedsam"):
        raise UnknownSegmenter(spec, available_segmenters())
    module, _, cls = _REGISTRY[name].partition(":")
    factory = getattr(importlib.import_module(module), cls)
    if name != "groundedsam":
        return factory(**options)
    if arg:
        dirs = [x.strip() for x in arg.split(",")]
        if len(dirs) != 2 or not all(dirs):
            raise SegmenterError(f"groundedsam takes two directories, groundedsam:DINO_DIR,SAM_DIR; got {spec!r}")
    else:
        found = find_groundedsam_weights()
        if found is None:
            raise SegmenterError("groundedsam: no GroundingDINO and SAM weights in $VLMPLAN_GROUNDING_DINO / "
                                 f"$VLMPLAN_SAM or the local model cache ({_hub_cache()}); give "
                                 "groundedsam:DINO_DIR,SAM_DIR, or choose vlm-box or ground-truth")
        dirs = [str(p) for p in found]
    return factory(dirs[0], dirs[1], **options)


def seeded_segmenter(spec: str | Segmenter, seed: int = 0) -> Segmenter:
    """:func:`make_segmenter`, with a run's seed for the ``sim`` segmenter (its mistakes are drawn
    per seed, like the sim judges' errors); other specs and instances as make_segmenter makes them."""
    if isinstance(spec, str) and spec.strip() == "sim":
        return make_segmenter(spec, seed=int(seed))
    return make_segmenter(spec)


__all__ = ["SALIENCY_THRESHOLD", "seeded_segmenter", "Segmentation", "Segmenter", "best_view", "segmentation_from_mask",
           "available_segmenters", "make_segmenter", "default_segmenter_spec", "find_groundedsam_weights"]
