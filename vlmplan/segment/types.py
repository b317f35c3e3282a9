"""What every segmenter returns: a mask, box, centroid and saliency per POI and view.

The candidate test is the paper's: saliency > 0.5 (:data:`SALIENCY_THRESHOLD`) in at least one of
a node's six views. Each segmenter defines its saliency in its own module docstring.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

SALIENCY_THRESHOLD = 0.5


@dataclass(frozen=True, eq=False)
class Segmentation:
    """One POI in one view."""

    mask: np.ndarray
    """(H, W) bool pixels of the POI."""
    box: np.ndarray | None
    """(4,) x0, y0, x1, y1 pixels, or None when the mask is empty."""
    centroid: np.ndarray | None
    """(2,) u, v pixel centroid of the mask, or None."""
    saliency: float
    """In [0, 1]."""

    @property
    def area(self) -> int:
        return int(self.mask.sum())


class Segmenter(Protocol):
    """Anything that segments a named POI in a rendered view. ``judgement`` is the judge's answer
    for that POI at that viewpoint (the vlm-box segmenter reads its box; others ignore it)."""

    spec: str

    def segment(self, view, poi_name: str, scene=None, judgement=None, view_index: int | None = None) -> Segmentation: ...


def segmentation_from_mask(mask: np.ndarray, saliency: float) -> Segmentation:
    if not mask.any():
        return Segmentation(mask, None, None, 0.0)
    rows, cols = np.nonzero(mask)
    box = np.array([cols.min(), rows.min(), cols.max() + 1, rows.max() + 1], float)
    centroid = np.array([cols.mean() + 0.5, rows.mean() + 0.5])
    return Segmentation(mask, box, centroid, float(saliency))


def best_view(segmenter: Segmenter, views, poi_name: str, scene=None, judgement=None) -> tuple[int, Segmentation]:
    """The view index with the highest saliency for the POI (the first on ties), and its segmentation."""
    segs = [segmenter.segment(v, poi_name, scene, judgement, i) for i, v in enumerate(views)]
    i = int(np.argmax([s.saliency for s in segs]))
    return i, segs[i]
