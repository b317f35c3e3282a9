"""Camera directions along a trajectory (paper III-C, last paragraph).

At each POI waypoint the camera looks at the POI's target point (the 3-D point of the
segmentation mask's centroid, given by the caller): :func:`poi_directions`. Between those key
directions, :func:`blend_directions` interpolates on the unit sphere with Bernstein weights, as
the paper's ``tau_o(t) = Slerp(b^1(t) theta^1, ..., b^{d+1}(t) theta^{d+1})``:

* **Weights.** Key i at time t_i gets the bump ``phi((t - t_i) / h)`` with
  ``phi(s) = sum_{k=0}^{3} B_k^7(|s|)`` for |s| <= 1 (else 0), B the degree-7 Bernstein basis.
  ``phi`` is 1 at s = 0, C3 everywhere, and ``phi(s) + phi(1 - s) = 1``: on a gap between two keys
  that is at most ``window`` seconds long (h = the gap) the two bumps are a partition of unity and
  the camera turns straight from one key to the next. Where a gap is longer, each bump lasts
  ``window`` seconds and the rest of the weight, ``1 - sum_i phi_i``, goes to the **direction of
  travel** (unit velocity; at rest, the first non-zero derivative), so the camera looks where the
  vehicle flies when no POI is near, and before the first / after the last key. A trajectory that
  does not move at all (a hover at one viewpoint) has no direction of travel: the keys share all
  the weight.
* **Spherical average.** The weighted directions are combined by the spherical weighted mean of
  Buss & Fillmore (2001): the point q minimising ``sum_i w_i angle(q, d_i)^2``, found by a few
  fixed-point iterations in the tangent plane (log map, weighted mean, exp map) started from the
  normalised weighted sum. With one weight 1 it returns that direction exactly (so the blend equals
  the key direction at the key times), it is smooth in the weights, and unlike the normalised sum
  it weights by angle. For two directions it is slerp. (The paper cites Langer et al.'s spherical
  barycentric coordinates; for the positive weights used here the spherical mean is the standard
  equivalent choice.)

Angles: :func:`yaw_pitch` is mathematical: yaw is ``atan2(y, x)`` in degrees, measured in the
world x-y plane from +x counter-clockwise, in (-180, 180]; pitch is the elevation in [-90, 90],
negative looking down. (:mod:`vlmplan.export` uses compass headings instead: 0 = north = +y,
clockwise; convert with ``compass = (90 - yaw) % 360``.)
"""

from __future__ import annotations

import numpy as np

from .errors import TrajectoryError
from .trajectory import Trajectory, bernstein

__all__ = ["poi_directions", "blend_directions", "travel_directions", "spherical_mean", "bump",
           "yaw_pitch", "yaw_rate"]


def _normalise(v: np.ndarray, what: str = "direction") -> np.ndarray:
    v = np.asarray(v, float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise TrajectoryError(f"zero-length {what}: a camera direction needs distinct points")
    return v / n


def poi_directions(positions_at_poi: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(k, 3) unit vectors from each POI position (k, 3) m toward its target point (k, 3) m."""
    p = np.atleast_2d(np.asarray(positions_at_poi, float))
    q = np.atleast_2d(np.asarray(targets, float))
    if p.shape != q.shape or p.shape[-1] != 3:
        raise TrajectoryError(f"positions and targets must both be (k, 3); got {p.shape} and {q.shape}")
    return _normalise(q - p, "direction (a POI target coincides with its waypoint)")


def bump(s: np.ndarray) -> np.ndarray:
    """phi(s) = sum_{k<=3} B_k^7(|s|) on |s| <= 1, 0 outside: 1 at 0, C3, phi(s) + phi(1-s) = 1."""
    a = np.clip(np.abs(np.asarray(s, float)).reshape(-1), 0.0, 1.0)
    return bernstein(7, a)[:, :4].sum(axis=1).reshape(np.shape(s))


def spherical_mean(dirs: np.ndarray, weights: np.ndarray, iterations: int = 8) -> np.ndarray:
    """(m, 3) Buss-Fillmore weighted spherical means of directions (m, k, 3) with weights (m, k) >= 0."""
    d = np.asarray(dirs, float)
    w = np.asarray(weights, float)
    w = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
    q = np.einsum("mk,mkd->md", w, d)
    n = np.linalg.norm(q, axis=1, keepdims=True)
    # (near-)cancelling directions: start from the heaviest one instead
    heavy = d[np.arange(len(d)), np.argmax(w, axis=1)]
    q = np.where(n > 1e-6, q / np.maximum(n, 1e-300), heavy)
    for _ in range(iterations):
        c = np.clip(np.einsum("md,mkd->mk", q, d), -1.0, 1.0)
        ang = np.arccos(c)
        perp = d - c[..., None] * q[:, None, :]
        pn = np.linalg.norm(perp, axis=2)
        with np.errstate(invalid="ignore", divide="ignore"):
            logs = np.where(pn[..., None] > 1e-12, perp * (ang / pn)[..., None], 0.0)  # log map at q
        u = np.einsum("mk,mkd->md", w, logs)
        un = np.linalg.norm(u, axis=1, keepdims=True)
        if float(un.max(initial=0.0)) < 1e-13:
            break
        with np.errstate(invalid="ignore", divide="ignore"):
            q = np.where(un > 1e-15, np.cos(un) * q + np.sin(un) * u / un, q)  # exp map
        q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q


def travel_directions(trajectory: Trajectory, t: np.ndarray) -> np.ndarray:
    """(m, 3) unit direction of travel at times t (m,): the velocity's; at rest, the limit direction
    from the first non-zero derivative (departing, or arriving at the very end)."""
    t = np.asarray(t, float).reshape(-1)
    scale = max(trajectory.arc_length(), 1e-12)
    T = max(trajectory.duration, 1e-12)
    out = np.zeros((len(t), 3))
    todo = np.ones(len(t), bool)
    # near a rest point p(t0 + h) ~ p(t0) + D_k h^k / k!: departing along D_k, arriving (at the end,
    # h < 0) along (-1)^(k-1) D_k
    at_end = t >= trajectory.duration * (1.0 - 1e-12)
    for k in range(1, trajectory.degree + 1):
        if not todo.any():
            break
        v = trajectory.derivative(t[todo], k)
        n = np.linalg.norm(v, axis=1)
        ok = n > 1e-9 * scale / T ** k
        idx = np.flatnonzero(todo)
        sign = np.where(at_end[idx[ok]] & (k % 2 == 0), -1.0, 1.0)
        out[idx[ok]] = sign[:, None] * v[ok] / n[ok, None]
        todo[idx[ok]] = False
    if todo.any():  # a trajectory that does not move: look along +x
        out[todo] = (1.0, 0.0, 0.0)
    return out


def blend_directions(trajectory: Trajectory, key_times: np.ndarray, key_dirs: np.ndarray, t: np.ndarray,
                     window: float = 5.0) -> np.ndarray:
    """(m, 3) unit camera directions at times t (m,) s, from key directions (k, 3) at key_times (k,) s.

    See the module docstring: Bernstein bumps around the keys (a partition of unity across gaps up
    to ``window`` seconds), the direction of travel for the remaining weight, combined by the
    spherical weighted mean. Keys at the same time are merged (their spherical mean).
    """
    t = np.asarray(t, float).reshape(-1)
    kt = np.asarray(key_times, float).reshape(-1)
    kd = np.asarray(key_dirs, float).reshape(-1, 3) if len(kt) else np.zeros((0, 3))
    if len(kd) != len(kt):
        raise TrajectoryError(f"key_times ({len(kt)},) and key_dirs ({len(kd)}, 3) disagree")
    if not window > 0:
        raise TrajectoryError(f"window must be > 0 s; got {window}")
    travel = travel_directions(trajectory, t)
    if len(kt) == 0:
        return travel
    kd = _normalise(kd, "key direction")
    order = np.argsort(kt, kind="stable")
    kt, kd = kt[order], kd[order]
    eps = 1e-9 * max(trajectory.duration, 1.0)
    groups = np.concatenate([[0], np.cumsum(np.diff(kt) > eps)])
    if groups[-1] + 1 < len(kt):
        ut = np.array([kt[groups == g][0] for g in range(groups[-1] + 1)])
        ud = np.stack([spherical_mean(kd[groups == g][None], np.ones((1, int((groups == g).sum()))))[0]
                       for g in range(groups[-1] + 1)])
        kt, kd = ut, ud
    k = len(kt)
    gaps = np.diff(kt)
    h_left = np.concatenate([[window], np.minimum(gaps, window)])
    h_right = np.concatenate([np.minimum(gaps, window), [window]])
    dt = t[:, None] - kt[None, :]
    h = np.where(dt < 0, h_left[None, :], h_right[None, :])
    w = bump(dt / h)                                              # (m, k)
    w_travel = np.clip(1.0 - w.sum(axis=1), 0.0, 1.0)
    if not np.ptp(trajectory.control_points, axis=(0, 1)).any():  # a hover: no direction of travel
        w_travel[:] = 0.0
    dirs = np.concatenate([kd[None].repeat(len(t), 0), travel[:, None]], axis=1)   # (m, k+1, 3)
    weights = np.concatenate([w, w_travel[:, None]], axis=1)
    out = spherical_mean(dirs, weights)
    # exactly the key direction at the key times (the mean converges to it; remove round-off)
    hit = np.isclose(weights[:, :k], 1.0, rtol=0, atol=1e-15)
    rows, cols = np.nonzero(hit)
    out[rows] = kd[cols]
    return out


def yaw_pitch(dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(yaw_deg (n,), pitch_deg (n,)) of directions (n, 3).

    yaw: ``atan2(y, x)``, degrees, world x-y plane, from +x counter-clockwise, in (-180, 180]
    (0 for vertical directions); pitch: elevation ``atan2(z, hypot(x, y))``, negative looking down.
    """
    d = np.atleast_2d(np.asarray(dirs, float))
    yaw = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    yaw = np.where(yaw <= -180.0, 180.0, yaw)
    pitch = np.degrees(np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])))
    return yaw, pitch


def yaw_rate(dirs: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(n-1,) degrees/s: yaw change between consecutive samples (unwrapped) over their time step."""
    yaw, _ = yaw_pitch(dirs)
    return np.diff(np.degrees(np.unwrap(np.radians(yaw)))) / np.diff(np.asarray(t, float))


def max_yaw_rate(dirs: np.ndarray, t: np.ndarray, min_horizontal: float = 0.25) -> float:
    """Peak |yaw rate| (deg/s) over samples where yaw is defined: the direction's horizontal
    component exceeds ``min_horizontal`` (about 15 degrees away from straight up or down)."""
    horizontal = np.linalg.norm(np.asarray(dirs)[:, :2], axis=1) > min_horizontal
    rate = np.abs(yaw_rate(dirs, t))[horizontal[:-1] & horizontal[1:]]
    return float(rate.max()) if rate.size else 0.0
