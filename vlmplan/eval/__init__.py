"""Evaluation: ground truth from a scene's annotations, graded with the paper's definitions.

Nothing in the planner imports this package except the ground-truth judges and segmenter a user
chooses by name (``oracle``, ``sim:*``, ``ground-truth``). Everything that grades a plan or labels
data comes from here, and every relation is decided by :mod:`vlmplan.relations` (paper IV-A):

* :mod:`.truth`: visibility, relation and apparent size of an annotated object from a viewpoint.
"""

from __future__ import annotations

from .truth import (
    annotated_box,
    apparent_size_deg,
    relation_truth_at,
    require_annotated,
    visible_pixels,
)

__all__ = ["annotated_box", "apparent_size_deg", "relation_truth_at", "require_annotated", "visible_pixels"]
