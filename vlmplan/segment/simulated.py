"""The ``sim`` segmenter: ground-truth masks with the mistakes a real open-vocabulary segmenter makes.

A stand-in for GroundedSAM on annotated scenes (the default for the ``sim:`` judges), so that a
simulated world is as unkind as a real one: exact masks and an exact located box are what only
the ``ground-truth`` segmenter (still available by name) gives. Per POI and view, at stated rates:

* **bleeding** (``bleed_rate``): the mask grows by ``bleed_frac`` of the view's size onto
  whatever lies around the object, background and other objects included, so its lifted points
  reach behind and beside it (a taller object behind raises a located box's top);
* **the wrong object** (``wrong_rate``): with another annotated object in view, the mask is that
  object's (the largest other one), with its saliency: grounding a phrase on the wrong thing;
* **a mask for an absent POI** (``phantom_rate``): the POI is not in the view, another object
  is, and the segmenter returns that object's mask with saliency ``phantom_saliency``.

Each mistake is drawn from a hash of (seed, POI name, view position to a millimetre, view
direction), so the same view always gets the same mask and nearby views do not share a draw.
Saliency is the ground-truth segmenter's (vlmplan.segment.ground_truth) of the returned mask's
object, times ``bleed_saliency`` for a bled mask. It reads the scene's annotations, like the
ground-truth segmenter, so it is chosen by name only; numbers measured with it are a
simulation's, never a model's.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .ground_truth import GroundTruthSegmenter
from .types import Segmentation, segmentation_from_mask


@dataclass(frozen=True)
class SimulatedSegmenter(GroundTruthSegmenter):
    """Ground-truth masks with stated errors (module docstring)."""

    bleed_rate: float = 0.15
    """Share of views whose mask bleeds onto its surroundings."""
    bleed_frac: float = 0.06
    """How far a bled mask grows, as a fraction of the view's width."""
    bleed_saliency: float = 0.9
    """A bled mask's saliency, relative to the clean one's."""
    wrong_rate: float = 0.05
    """Share of views with another object in them where the mask is that object's."""
    phantom_rate: float = 0.05
    """Share of views without the POI (and with another object) that still get a mask."""
    phantom_saliency: float = 0.6
    """The saliency of such a mask (above the 0.5 threshold: a confident mistake)."""
    seed: int = 0
    """Seeds the draws (plan() passes the plan's seed)."""

    spec = "sim"

    def _draw(self, view, poi_name: str, what: str) -> float:
        """A uniform number in [0, 1) fixed by the seed, the POI, the view's pose and ``what``."""
        c = view.camera
        pos = np.round(np.asarray(c.position, float) * 1000).astype(np.int64).tolist()
        fwd = np.round(np.asarray(c.forward, float) * 1000).astype(np.int64).tolist()
        key = f"{self.seed}|{poi_name.strip().lower()}|{pos}|{fwd}|{what}".encode()
        return int.from_bytes(hashlib.sha256(key).digest()[:8], "little") / 2.0**64

    def _other(self, view, index: int) -> int | None:
        """The largest annotated object in view other than ``index``, or None."""
        ids, counts = np.unique(view.object_id[(view.object_id >= 0) & (view.object_id != index)], return_counts=True)
        return int(ids[np.argmax(counts)]) if len(ids) else None

    def segment(self, view, poi_name: str, scene=None, judgement=None, view_index: int | None = None) -> Segmentation:
        clean = super().segment(view, poi_name, scene, judgement, view_index)
        obj = scene.object(poi_name)
        other = self._other(view, obj.index)
        if clean.area == 0:
            if other is not None and self._draw(view, poi_name, "phantom") < self.phantom_rate:
                return segmentation_from_mask(view.object_id == other, self.phantom_saliency)
            return clean
        if other is not None and self._draw(view, poi_name, "wrong") < self.wrong_rate:
            return super().segment(view, scene.objects[other].name, scene, judgement, view_index)
        if self._draw(view, poi_name, "bleed") < self.bleed_rate:
            grow = max(1, int(round(self.bleed_frac * view.object_id.shape[1])))
            mask = ndimage.binary_dilation(clean.mask, iterations=grow)
            return segmentation_from_mask(mask, clean.saliency * self.bleed_saliency)
        return clean
