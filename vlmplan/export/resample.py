"""Resampling: the waypoints both mission formats (QGroundControl, Tello) fly through."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ExportError
from .plan import _samples


@dataclass(frozen=True)
class FlightPoint:
    """One waypoint of an exported mission, in the local frame."""

    position: np.ndarray
    """(3,) float, metres, local frame."""
    direction: np.ndarray
    """(3,) float, unit camera viewing direction, local frame."""
    poi: str | None = None
    """The POI visited here, or None for a point along the way."""
    look_at: np.ndarray | None = None
    """(3,) float, metres: what the camera should point at (the POI waypoint's look_at), or None."""


def _arc_length(positions: np.ndarray) -> np.ndarray:
    """(n,) cumulative path length in metres along (n, 3) positions."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(positions, axis=0), axis=1))])


def _interp_rows(x_query: float, x: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """Linear interpolation of (n, k) rows at x_query along non-decreasing x (repeats keep the first)."""
    keep = np.concatenate([[True], np.diff(x) > 0])
    return np.array([np.interp(x_query, x[keep], rows[keep, j]) for j in range(rows.shape[1])])


def _unit_or(v: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-9 else fallback


def _look_at(plan: Mapping[str, Any], poi: str, position: np.ndarray) -> np.ndarray | None:
    """The camera target of ``poi`` at the plan waypoint serving it nearest to ``position``, or None.
    A waypoint serving several POIs lists one target per POI (``look_at_per_poi``, same order as
    ``pois``); older plans carry only the first POI's ``look_at``."""
    best, best_d = None, math.inf
    for w in plan["waypoints"]:
        serves = w.get("pois") or ([w["poi"]] if w.get("poi") is not None else [])
        if poi not in serves:
            continue
        k = serves.index(poi)
        per = w.get("look_at_per_poi")
        target = per[k] if per is not None and k < len(per) else (w.get("look_at") if k == 0 else None)
        if target is None:
            continue
        d = float(np.linalg.norm(np.asarray(w["position"], float) - position))
        if d < best_d:
            best, best_d = np.asarray(target, float), d
    return best


def flight_points(plan: Mapping[str, Any], spacing_m: float) -> list[FlightPoint]:
    """Resample the trajectory to waypoints at most ``spacing_m`` apart along the path, plus the visits.

    Anchors are the first sample, each visit (at its time, with its recorded position and the
    camera direction at that time) and the last sample; each stretch between consecutive anchors
    is cut into equal arc-length pieces no longer than ``spacing_m`` (so longer than
    ``spacing_m / 2`` unless the anchors themselves are closer). Between points the vehicle flies
    straight chords, which deviate from the path by about ``spacing_m**2 / (8 R)`` on a bend of
    radius R. Positions and directions are interpolated linearly in arc length (directions then
    renormalised).
    """
    if not (isinstance(spacing_m, (int, float)) and math.isfinite(spacing_m) and spacing_m > 0):
        raise ExportError(f"waypoint_spacing_m must be a positive number of metres, got {spacing_m!r}")
    tr = _samples(plan)
    s = _arc_length(tr.position)
    t0, t1 = float(tr.t[0]), float(tr.t[-1])

    def regular(sq: float) -> FlightPoint:
        k = int(np.clip(np.searchsorted(s, sq), 0, len(s) - 1))
        return FlightPoint(_interp_rows(sq, s, tr.position), _unit_or(_interp_rows(sq, s, tr.direction), tr.direction[k]))

    anchors: list[tuple[float, FlightPoint]] = [(0.0, regular(0.0))]
    for v in sorted(plan["visits"], key=lambda v: float(v["t"])):
        tv = float(v["t"])
        if not (t0 - 1e-6 <= tv <= t1 + 1e-6):
            raise ExportError(f"visit of {v['poi']!r} at t={tv} s lies outside the trajectory [{t0}, {t1}] s")
        tv = min(max(tv, t0), t1)
        k = int(np.clip(np.searchsorted(tr.t, tv), 0, len(tr.t) - 1))
        direction = _unit_or(_interp_rows(tv, tr.t, tr.direction), tr.direction[k])
        pos = np.asarray(v["position"], float)
        if pos.shape != (3,) or not np.isfinite(pos).all():
            raise ExportError(f"visit of {v['poi']!r} has a bad position {v['position']!r}")
        poi = str(v["poi"])
        anchors.append((float(np.interp(tv, tr.t, s)), FlightPoint(pos, direction, poi, _look_at(plan, poi, pos))))
    anchors.append((float(s[-1]), regular(float(s[-1]))))

    points = [anchors[0][1]]
    for (sa, _), (sb, fb) in zip(anchors[:-1], anchors[1:]):
        n = max(1, math.ceil((sb - sa) / spacing_m - 1e-9))
        points += [regular(sa + (sb - sa) * j / n) for j in range(1, n)]
        points.append(fb)
    return points
