"""Plain-text exports: the trajectory samples as CSV, the validated plan as JSON."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ExportError
from .angles import heading_pitch
from .plan import _samples, validate_plan


def to_csv(plan: Mapping[str, Any]) -> str:
    """One row per trajectory sample: ``t,x,y,z,yaw_deg,pitch_deg``.

    t in seconds, x/y/z in metres (local frame: east, north, up), yaw/pitch of the camera
    direction as in :func:`heading_pitch`. Six decimals for t and positions, four for angles.
    """
    validate_plan(plan)
    s = _samples(plan)
    yaw, pitch = heading_pitch(s.direction)
    lines = ["t,x,y,z,yaw_deg,pitch_deg"]
    for t, (x, y, z), a, b in zip(s.t, s.position, yaw, pitch):
        lines.append(f"{t:.6f},{x:.6f},{y:.6f},{z:.6f},{a:.4f},{b:.4f}")
    return "\n".join(lines) + "\n"


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def to_json(plan: Mapping[str, Any]) -> str:
    """The validated plan as indented JSON text (numpy arrays become lists; NaN is refused)."""
    validate_plan(plan)
    try:
        return json.dumps(plan, indent=2, default=_jsonable, allow_nan=False) + "\n"
    except ValueError as err:
        raise ExportError(f"plan is not valid JSON: {err}") from None
