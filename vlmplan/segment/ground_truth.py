"""The ``ground-truth`` segmenter: masks from the renderer's object-id buffer (annotated scenes only).

Saliency: ``unoccluded fraction x size factor``, where the unoccluded fraction is the share of
the object's surface samples that project into the image and land on a pixel that shows the
object (occlusion by other objects lowers it; self-occlusion does not), and the size factor is
``min(1, mask pixels / (min_area_frac * H * W))`` (a speck is not salient). The paper takes
GroundedSAM's predicted IoU as saliency; both are in [0, 1].

It reads the scene's annotations, so it is chosen by name only (the default for the ``oracle``
and ``sim:`` judges); on a scene without annotated objects it is a one-line error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import SegmenterError
from .types import Segmentation, segmentation_from_mask

@dataclass(frozen=True)
class GroundTruthSegmenter:
    """Masks from the renderer's object-id buffer; saliency as the module docstring defines."""

    n_samples: int = 400
    """Surface samples per object for the unoccluded fraction."""
    min_area_frac: float = 0.01
    """Mask area (fraction of the image) at which the size factor reaches 1."""

    spec = "ground-truth"

    def check_scene(self, scene) -> None:
        """A one-line error for a scene this segmenter cannot serve (no annotated objects)."""
        if scene is None or not scene.objects:
            name = getattr(scene, "name", "?")
            raise SegmenterError(f"the {self.spec} segmenter needs annotated objects and scene {name!r} has none; "
                                 "choose --segmenter groundedsam[:DINO_DIR,SAM_DIR] or vlm-box")

    def segment(self, view, poi_name: str, scene=None, judgement=None, view_index: int | None = None) -> Segmentation:
        if scene is None:
            raise SegmenterError("the ground-truth segmenter needs the scene")
        obj = scene.object(poi_name)
        mask = view.object_id == obj.index
        area = int(mask.sum())
        if area == 0:
            return Segmentation(mask, None, None, 0.0)
        frac = self.unoccluded_fraction(view, obj, scene)
        h, w = mask.shape
        size = min(1.0, area / (self.min_area_frac * h * w))
        return segmentation_from_mask(mask, frac * size)

    def unoccluded_fraction(self, view, obj, scene) -> float:
        pts = object_samples(scene, obj.index, self.n_samples)
        uv, z = view.camera.project(pts)
        h, w = view.object_id.shape
        ok = (z > 1e-6) & np.all(np.isfinite(uv), axis=1)
        ok &= (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        if not ok.any():
            return 0.0
        u = uv[ok, 0].astype(int)
        v = uv[ok, 1].astype(int)
        return float(np.mean(view.object_id[v, u] == obj.index))


def object_samples(scene, index: int, n: int = 400) -> np.ndarray:
    """(n, 3) area-weighted surface samples of object ``index`` (seeded, cached on the scene)."""
    cache = scene.__dict__.setdefault("_object_samples", {})
    key = (index, n)
    if key not in cache:
        obj = scene.objects[index]
        tri = scene.vertices[scene.faces[obj.face_ids]]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        rng = np.random.default_rng(index)
        pick = rng.choice(len(tri), size=n, p=area / area.sum())
        r1, r2 = rng.random(n), rng.random(n)
        s = np.sqrt(r1)
        bary = np.stack([1 - s, s * (1 - r2), s * r2], 1)
        cache[key] = np.einsum("nk,nkd->nd", bary, tri[pick])
    return cache[key]
