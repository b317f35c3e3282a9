"""Evaluation: ground truth from a scene's annotations, graded with the paper's definitions.

Nothing in the planner imports this package except the ground-truth judges and segmenter a user
chooses by name (``oracle``, ``sim:*``, ``ground-truth``). Everything that grades a plan or labels
data comes from here, and every relation is decided by :mod:`vlmplan.relations` (paper IV-A):

* :mod:`.truth`: visibility, relation and apparent size of an annotated object from a viewpoint;
* :mod:`.protocol`: the Table I protocol, balanced labelled (viewpoint, object, relation) samplings;
* :mod:`.judges`: a judge's answers on the protocol and its win rates (Table I);
* the paper's tables as resumable sweeps (imported on use, not here): :mod:`.sweep` (runs,
  local / Ray executors, resume), :mod:`.winrate` (Table I), :mod:`.ablate` (Table II),
  :mod:`.baselines` (Table III), :mod:`.tables` (aggregation, CSV / markdown / figures),
  :mod:`.requests` (generated requests), :mod:`.extraction` (the POI-extraction check),
  :mod:`.commands` (the CLI subcommands).
"""

from __future__ import annotations

from ..truth import (
    annotated_box,
    apparent_size_deg,
    relation_truth_at,
    require_annotated,
    visible_pixels,
)
from .judges import average_win_rates, judge_protocol, judge_protocol_many, seconds_per_call, win_rates
from .protocol import ProtocolConfig, ProtocolItem, sample_protocol

__all__ = ["annotated_box", "apparent_size_deg", "relation_truth_at", "require_annotated", "visible_pixels",
           "ProtocolConfig", "ProtocolItem", "sample_protocol",
           "judge_protocol", "judge_protocol_many", "win_rates", "average_win_rates", "seconds_per_call"]
