"""Camera angles: compass yaw and pitch of viewing directions in the local x-east, y-north, z-up frame."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ExportError


def heading_pitch(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Compass yaw and pitch (degrees) of viewing directions in the local x-east, y-north, z-up frame.

    Args:
        direction: (n, 3) (or (..., 3)) float, any non-zero length.
    Returns:
        yaw_deg: (n,) heading, 0 = north (+y), 90 = east (+x), clockwise from above, in [0, 360);
            0 for vertical directions, which have no heading.
        pitch_deg: (n,) angle above the horizon, 0 level, negative looking down, in [-90, 90].
    """
    d = np.asarray(direction, float)
    if d.shape[-1:] != (3,):
        raise ExportError(f"direction must have shape (n, 3), got {d.shape}")
    if np.any(np.linalg.norm(d, axis=-1) < 1e-12):
        raise ExportError("direction contains zero vectors")
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    yaw = np.degrees(np.arctan2(x, y)) % 360.0
    yaw = np.where(yaw >= 360.0, 0.0, yaw)  # -tiny % 360 rounds to 360.0
    pitch = np.degrees(np.arctan2(z, np.hypot(x, y)))
    return yaw, pitch


def direction_from_heading_pitch(yaw_deg: np.ndarray, pitch_deg: np.ndarray) -> np.ndarray:
    """Unit viewing directions (..., 3), local frame, from compass yaw and pitch in degrees.

    The inverse of :func:`heading_pitch`: ``(cos p sin y, cos p cos y, sin p)``.
    """
    yaw, pitch = np.radians(np.asarray(yaw_deg, float)), np.radians(np.asarray(pitch_deg, float))
    return np.stack([np.cos(pitch) * np.sin(yaw), np.cos(pitch) * np.cos(yaw), np.sin(pitch)], axis=-1)


def _wrap180(angle_deg: Any) -> Any:
    """Angle(s) in degrees wrapped to [-180, 180); float or array."""
    return (angle_deg + 180.0) % 360.0 - 180.0
