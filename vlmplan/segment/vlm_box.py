"""The ``vlm-box`` segmenter: the judge's own box for a visible POI, cut to the nearest surface.

A judge asked with boxes (the judge prompt's ``box`` field) names, for each POI it sees, the view
that shows it best and a box in that view, as fractions ``[x0, y0, x1, y1]`` of the view's width
and height. The mask is the box's pixels on the surface nearest the camera: with ``d_near`` the
5th percentile of the depths inside the box and ``w`` the larger metric side of the box at that
depth (box pixels x depth / focal length), a pixel belongs to the mask when its depth is at most
``d_near + w`` (an object is about as deep as it is wide; what lies farther behind is background).

Saliency: ``fill x size factor``, where ``fill`` is the mask's share of the box's pixels (a box
that mostly frames distant background is not salient) and the size factor is
``min(1, box pixels / (min_area_frac * H * W))`` (a speck is not salient). Views other than the
one the judge named get an empty mask. It reads nothing but the judge's answer and the render's
depth buffer, so it works on meshes without annotations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .types import Segmentation, segmentation_from_mask


def box_pixels(box_frac, shape: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """(x0, y0, x1, y1) integer pixel bounds of a fractional box in an image of ``shape`` (H, W),
    or None for a box that is not a box (NaN, outside [0, 1] by more than rounding, empty)."""
    try:
        b = np.asarray(box_frac, float).reshape(4)
    except (TypeError, ValueError):
        return None
    if not np.all(np.isfinite(b)) or np.any(b < -0.01) or np.any(b > 1.01):
        return None
    h, w = shape
    x0, x1 = sorted((b[0], b[2]))
    y0, y1 = sorted((b[1], b[3]))
    px, py = int(np.floor(np.clip(x0, 0, 1) * w)), int(np.floor(np.clip(y0, 0, 1) * h))
    qx, qy = int(np.ceil(np.clip(x1, 0, 1) * w)), int(np.ceil(np.clip(y1, 0, 1) * h))
    if qx - px < 1 or qy - py < 1:
        return None
    return px, py, qx, qy


@dataclass(frozen=True)
class VlmBoxSegmenter:
    """Masks from the judge's boxes and the depth buffer (see the module docstring)."""

    min_area_frac: float = 0.01
    """Box area (fraction of the image) at which the size factor reaches 1."""
    near_quantile: float = 0.05
    """Quantile of the box's depths taken as the nearest surface."""

    spec = "vlm-box"
    needs_judgement = True
    """It reads the judge's box, so perception cannot segment before judging (no gating)."""

    def check_scene(self, scene) -> None:
        """Any scene will do: nothing here reads annotations."""

    def segment(self, view, poi_name: str, scene=None, judgement=None, view_index: int | None = None) -> Segmentation:
        h, w = view.depth.shape
        empty = Segmentation(np.zeros((h, w), bool), None, None, 0.0)
        box = getattr(judgement, "box", None) if judgement is not None else None
        named = getattr(judgement, "best_view", None) if judgement is not None else None
        if box is None or named is None or (view_index is not None and view_index != named):
            return empty
        px = box_pixels(box, (h, w))
        if px is None:
            return empty
        x0, y0, x1, y1 = px
        depth = view.depth[y0:y1, x0:x1]
        finite = np.isfinite(depth)
        if not finite.any():
            return empty
        d_near = float(np.quantile(depth[finite], self.near_quantile))
        fx, fy = view.camera.K[0, 0], view.camera.K[1, 1]
        width_m = max((x1 - x0) / fx, (y1 - y0) / fy) * d_near
        inside = finite & (depth <= d_near + width_m)
        mask = np.zeros((h, w), bool)
        mask[y0:y1, x0:x1] = inside
        area = (x1 - x0) * (y1 - y0)
        fill = inside.sum() / area
        size = min(1.0, area / (self.min_area_frac * h * w))
        return segmentation_from_mask(mask, float(fill * size))
