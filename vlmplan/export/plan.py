"""Plan validation: the version-1 ``plan.json`` dict every exporter reads, and its samples as arrays.

Also :func:`_choice`, the check of a closed-set option that the exporters share.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ExportError

REQUIRED_KEYS: tuple[str, ...] = ("version", "waypoints", "visits", "trajectory")
TRAJECTORY_KEYS: tuple[str, ...] = ("t", "position", "direction")


@dataclass(frozen=True)
class _Samples:
    """The dense trajectory of a plan as arrays."""

    t: np.ndarray
    """(n,) float, seconds, non-decreasing."""
    position: np.ndarray
    """(n, 3) float, metres, local frame."""
    direction: np.ndarray
    """(n, 3) float, unit camera viewing directions, local frame."""


def validate_plan(plan: Mapping[str, Any]) -> None:
    """Raise :class:`ExportError` naming what is missing or wrong in a version-1 plan dict.

    Checks the keys the exporters need (``version``, ``waypoints``, ``visits``, ``trajectory`` with
    ``t``, ``position``, ``direction``), ``version == 1``, a z-up metre frame when ``scene`` says
    so, array shapes, finiteness, non-decreasing times and non-zero directions.
    """
    if not isinstance(plan, Mapping):
        raise ExportError(f"a plan must be a dict in the plan.json format, got {type(plan).__name__}")
    missing = [k for k in REQUIRED_KEYS if k not in plan]
    if missing:
        raise ExportError(f"plan is missing required keys: {', '.join(missing)} "
                          f"(a version-1 plan needs {', '.join(REQUIRED_KEYS)})")
    version = plan["version"]
    if version != 1 or isinstance(version, bool):
        newer = isinstance(version, int) and not isinstance(version, bool) and version > 1
        raise ExportError(f"unsupported plan version {version!r}"
                          f"{' (written by a newer vlmplan: upgrade vlmplan)' if newer else ''}; "
                          "this exporter reads version 1")
    scene = plan.get("scene") or {}
    if scene.get("up", "z") != "z" or scene.get("units", "m") != "m":
        raise ExportError(f"plan frame must be z-up metres (scene says up={scene.get('up')!r}, "
                          f"units={scene.get('units')!r})")
    traj = plan["trajectory"]
    if not isinstance(traj, Mapping):
        raise ExportError("plan['trajectory'] must be a dict with keys t, position, direction")
    missing = [k for k in TRAJECTORY_KEYS if k not in traj]
    if missing:
        raise ExportError(f"plan['trajectory'] is missing keys: {', '.join(missing)}")
    _samples(plan)
    for i, v in enumerate(plan["visits"]):
        if not isinstance(v, Mapping) or any(k not in v for k in ("poi", "t", "position")):
            raise ExportError(f"plan['visits'][{i}] needs keys poi, t, position")
    for i, w in enumerate(plan["waypoints"]):
        if not isinstance(w, Mapping) or "position" not in w:
            raise ExportError(f"plan['waypoints'][{i}] needs a position")
        for key in ("position", "look_at"):
            if w.get(key) is not None and np.shape(w[key]) != (3,):
                raise ExportError(f"plan['waypoints'][{i}]['{key}'] must be [x, y, z] or null, got {w[key]!r}")


def _samples(plan: Mapping[str, Any]) -> _Samples:
    traj = plan["trajectory"]
    try:
        t = np.asarray(traj["t"], float)
        p = np.asarray(traj["position"], float)
        d = np.asarray(traj["direction"], float)
    except (TypeError, ValueError) as err:
        raise ExportError(f"plan['trajectory'] arrays are not numeric: {err}") from None
    n = t.shape[0] if t.ndim == 1 else -1
    if n < 2 or p.shape != (n, 3) or d.shape != (n, 3):
        raise ExportError(f"plan['trajectory'] needs t (n,), position (n, 3), direction (n, 3) with "
                          f"n >= 2; got shapes {t.shape}, {p.shape}, {d.shape}")
    if not (np.isfinite(t).all() and np.isfinite(p).all() and np.isfinite(d).all()):
        raise ExportError("plan['trajectory'] contains NaN or infinite values")
    if np.any(np.diff(t) < 0):
        raise ExportError("plan['trajectory']['t'] must be non-decreasing")
    norms = np.linalg.norm(d, axis=1)
    if np.any(norms < 1e-9):
        raise ExportError("plan['trajectory']['direction'] contains zero vectors")
    return _Samples(t, p, d / norms[:, None])


def _choice(name: str, value: str, valid: Sequence[str]) -> str:
    if value not in valid:
        raise ExportError(f"unknown {name} {value!r}; valid: {', '.join(valid)}")
    return value

