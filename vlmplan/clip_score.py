"""CLIP score: cosine similarity of CLIP image and text embeddings (the paper's view-quality metric).

The paper reports, per POI, the CLIP score of the best of the views taken at its visit (max over
views), with ViT-B/32 and ViT-B/16. ``clip_score`` gives the (n_images, n_texts) cosine
similarities; ``poi_clip_scores`` gives the max over each POI's views of the similarity to the
POI's name. Weights come from a local directory (e.g. ``openai/clip-vit-base-patch32`` saved with
``save_pretrained``); without one the functions raise
:class:`~vlmplan.errors.BackendUnavailable`. Image processing is the PIL one (no torchvision);
torch and transformers are imported on first use, never by ``import vlmplan``.
"""

from __future__ import annotations

import importlib.util
import json
from collections.abc import Mapping, Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import BackendUnavailable
from .hf_models import load_error, pil_image_processor_class, require_torch_transformers, resolve_device


def _missing(model_path) -> BackendUnavailable:
    return BackendUnavailable(f"CLIP weights not found at {model_path}; CLIP scores need a local model dir "
                              "(e.g. openai/clip-vit-base-patch32 saved with save_pretrained)")


def clip_available(model_path) -> bool:
    """True when ``model_path`` is a local CLIP checkpoint and torch + transformers are installed."""
    if model_path is None:
        return False
    p = Path(model_path).expanduser()
    cfg = p / "config.json"
    if not cfg.is_file():
        return False
    if not any((p / f).is_file() for f in ("model.safetensors", "model.safetensors.index.json", "pytorch_model.bin",
                                           "pytorch_model.bin.index.json")):
        return False
    try:
        if json.loads(cfg.read_text()).get("model_type") != "clip":
            return False
    except (OSError, json.JSONDecodeError):
        return False
    return importlib.util.find_spec("torch") is not None and importlib.util.find_spec("transformers") is not None


@lru_cache(maxsize=2)
def _load(path: str, device: str):
    require_torch_transformers("CLIP score")
    from transformers import AutoTokenizer, CLIPModel, CLIPProcessor

    try:
        ip = pil_image_processor_class("CLIPImageProcessor").from_pretrained(path)
        tok = AutoTokenizer.from_pretrained(path)
        processor = CLIPProcessor(image_processor=ip, tokenizer=tok)
        dev = resolve_device(device)
        model = CLIPModel.from_pretrained(path).to(dev).eval()
    except (OSError, ValueError, KeyError, TypeError, RuntimeError) as e:
        raise load_error("CLIP", path, e) from None
    return model, processor, dev


def _unit(x):
    return x / x.norm(dim=-1, keepdim=True).clamp_min(1e-12)


def clip_score(images: Sequence[np.ndarray], texts: Sequence[str], model_path, device: str = "auto",
               batch_size: int = 32) -> np.ndarray:
    """(n_images, n_texts) float cosine similarities in [-1, 1] between CLIP image embeddings of
    ``images`` ((H, W, 3) uint8 arrays or Views) and text embeddings of ``texts``."""
    if not clip_available(model_path):
        if Path(str(model_path)).expanduser().is_dir() and (Path(str(model_path)).expanduser() / "config.json").is_file():
            require_torch_transformers("CLIP score")
        raise _missing(model_path)
    images, texts = list(images), [str(t) for t in texts]
    if not images or not texts:
        return np.zeros((len(images), len(texts)), np.float32)
    import torch
    from PIL import Image

    model, processor, dev = _load(str(Path(model_path).expanduser().resolve()), device)
    with torch.inference_mode():
        t = processor(text=texts, return_tensors="pt", padding=True, truncation=True).to(dev)
        rows = []
        for i in range(0, len(images), batch_size):
            pil = [Image.fromarray(np.asarray(getattr(im, "rgb", im), np.uint8)) for im in images[i:i + batch_size]]
            x = processor(images=pil, return_tensors="pt").to(dev)
            # CLIPModel.forward returns unit-norm image_embeds / text_embeds in every transformers version
            out = model(input_ids=t["input_ids"], attention_mask=t.get("attention_mask"),
                        pixel_values=x["pixel_values"].to(model.dtype))
            rows.append(_unit(out.image_embeds) @ _unit(out.text_embeds).T)
        sim = torch.cat(rows)
    return sim.float().cpu().numpy().clip(-1.0, 1.0)


def poi_clip_scores(views_per_poi: Mapping[str, Sequence], model_path, template: str = "{}",
                    device: str = "auto") -> dict[str, float]:
    """Per POI, the max over its views of the CLIP score between the view and the POI's name
    (``template.format(name)``, e.g. ``"a photo of {}"``); NaN for a POI without views."""
    if not clip_available(model_path):
        clip_score([], ["x"], model_path, device)  # raises the right error
    out: dict[str, float] = {}
    for name, views in views_per_poi.items():
        views = list(views)
        if not views:
            out[name] = float("nan")
            continue
        s = clip_score(views, [template.format(name)], model_path, device)
        out[name] = float(s[:, 0].max())
    return out
