"""Stage III as data (step 3): :func:`build_problem` validates the input, builds the certified initial curve
and the padded kernel arrays of a :class:`~._problem_types.TrajoptProblem` (decision vector, cost,
preconditioner)."""

from __future__ import annotations

import numpy as np

from ..errors import TrajectoryError
from ..trajectory import bernstein, hermite_matrix, snap_matrix
from ..vehicles import get_vehicle
from ._initial import _Initial, _initial_control, _initial_interpolating, min_snap_through, segment_durations
from ._problem_types import TrajoptProblem
from ._types import TrajoptConfig


def _bucket(n: int) -> int:
    """Padded size: 8, 12, 16, 24, 32, 48, 64, 96, ... (few distinct compiled shapes)."""
    b = 8
    while b < n:
        b = b * 3 // 2 if (b & (b - 1)) == 0 else (b // 3) * 4
    return b


def _dedupe(waypoints: np.ndarray, is_poi: np.ndarray):
    span = float(np.linalg.norm(waypoints.max(0) - waypoints.min(0)))
    tol = 1e-9 * max(span, 1.0)
    keep, owner = [0], np.zeros(len(waypoints), int)
    for i in range(1, len(waypoints)):
        if np.linalg.norm(waypoints[i] - waypoints[keep[-1]]) > tol:
            keep.append(i)
        owner[i] = len(keep) - 1
    poi = np.zeros(len(keep), bool)
    np.logical_or.at(poi, owner, is_poi)
    return waypoints[keep], poi, owner


def checked_waypoints(collider, waypoints: np.ndarray, is_poi: np.ndarray, config: TrajoptConfig):
    """(vehicle, margin, waypoints (k, 3), is_poi (k,), owner (n,)) of a Stage III input: validated,
    deduplicated (``owner``: index into the k distinct waypoints of every input one), each waypoint
    free with the margin. Raises TrajectoryError for input no certified trajectory can pass."""
    cfg = config
    vehicle = get_vehicle(cfg.vehicle if cfg.vehicle is not None else "quadrotor")
    margin = float(vehicle.margin if cfg.margin is None else cfg.margin)
    wp_in = np.asarray(waypoints, float)
    poi_in = np.asarray(is_poi, bool).reshape(-1)
    if wp_in.ndim != 2 or wp_in.shape[1] != 3 or len(wp_in) < 1:
        raise TrajectoryError(f"waypoints must have shape (n, 3) with n >= 1; got {wp_in.shape}")
    if poi_in.shape != (len(wp_in),):
        raise TrajectoryError(f"is_poi must have shape ({len(wp_in)},); got {poi_in.shape}")
    if not np.all(np.isfinite(wp_in)):
        raise TrajectoryError("waypoints contain NaN or infinite values")
    wp, poi, owner = _dedupe(wp_in, poi_in)
    lb = collider.field.lower_bound(wp)
    bad = ~np.isfinite(lb) | ((lb < margin) & ~collider.points_free(wp, margin))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        where = "outside the distance field's region" if not np.isfinite(lb[k]) else \
            f"inside an obstacle or closer than the margin {margin:g} m to it"
        raise TrajectoryError(f"waypoint {k} at {np.round(wp[k], 3).tolist()} is {where}: no certified "
                              "trajectory can pass it")
    return vehicle, margin, wp, poi, owner


def build_problem(collider, waypoints: np.ndarray, is_poi: np.ndarray,
                  config: TrajoptConfig = TrajoptConfig()) -> TrajoptProblem:
    """Validate the input, build the certified initial curve and the padded kernel data (two or
    more distinct waypoints; :func:`~vlmplan.trajopt.optimize_trajectory` hovers at a single one)."""
    cfg = config
    vehicle, margin, wp, poi, owner = checked_waypoints(collider, waypoints, is_poi, cfg)
    if len(wp) < 2:
        raise TrajectoryError("the waypoints are a single point: there is no path to optimise "
                              "(optimize_trajectory hovers there)")
    seg = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    T_seg = segment_durations(seg, vehicle)
    if cfg.initial == "interpolating":
        init = _initial_interpolating(collider, wp, T_seg, cfg, margin)
    else:
        init = _initial_control(collider, wp, T_seg, cfg, margin)
    snap_ref, ref = min_snap_through(wp, T_seg * float(init.T.sum() / T_seg.sum()), cfg.degree, cfg.continuity)
    Qj = snap_matrix(cfg.degree, 3)
    jerk_ref = float(np.einsum("mid,ij,mjd->m", ref.control_points, Qj, ref.control_points) @ ref.durations ** -5.0)
    return _assemble(collider, cfg, vehicle, margin, wp, poi, owner, init, (snap_ref / len(seg), jerk_ref / len(seg)))


def _assemble(collider, cfg, vehicle, margin, wp, poi, owner, init: _Initial, refs: tuple[float, float],
              P0: np.ndarray | None = None) -> TrajoptProblem:
    d, c = cfg.degree, cfg.continuity
    T, S, I = init.T, init.S, init.I
    m = len(T)
    n_int = d + 1 - 2 * (c + 1)
    f = collider.field
    L_ref = float(np.median(np.linalg.norm(np.diff(wp, axis=0), axis=1)))
    snap_ref = max(refs[0], 1e-12 * L_ref ** 2 / float(np.median(T)) ** 7)
    jerk_ref = max(refs[1], 1e-12 * L_ref ** 2 / float(np.median(T)) ** 5)
    A = np.stack([hermite_matrix(d, c, Ti) for Ti in T])
    cp0 = np.einsum("mrk,mkd->mrd", A, np.concatenate([S[:-1], S[1:], I], axis=1))
    chord = np.linalg.norm(cp0[:, -1] - cp0[:, 0], axis=1)
    poly = np.linalg.norm(np.diff(cp0, axis=1), axis=2).sum(1)
    plen = np.maximum(np.maximum(chord, 0.5 * poly), 1e-3 * L_ref)
    M = _bucket(m)
    # variable scales: joint n, order k -> l_n / tau_n^k (l, tau: mean adjacent piece length, duration)
    tau = np.concatenate([[T[0]], 0.5 * (T[1:] + T[:-1]), [T[-1]]])
    ell = np.concatenate([[plen[0]], 0.5 * (plen[1:] + plen[:-1]), [plen[-1]]])
    scale_s = np.zeros((M + 1, c + 1))
    scale_s[:m + 1] = ell[:, None] / tau[:, None] ** np.arange(c + 1)[None, :]
    scale_s[[0, m]] = 0.0                                     # at rest on the first / last waypoint
    if cfg.pin_poi:
        for k in np.flatnonzero(poi):
            if init.wp_knot[k] >= 0:
                scale_s[init.wp_knot[k], 0] = 0.0
    proj = np.zeros((M + 1, 3, 3))
    proj[:m + 1] = np.eye(3)
    for n in np.flatnonzero(np.linalg.norm(init.line, axis=1) > 0):
        proj[n] = np.outer(init.line[n], init.line[n])
    scale_i = np.zeros((M, n_int))
    scale_i[:m] = plen[:, None]
    x0_s = np.zeros((M + 1, c + 1, 3))
    x0_s[:m + 1] = S
    x0_i = np.zeros((M, n_int, 3))
    x0_i[:m] = I
    A_p = np.zeros((M,) + A.shape[1:])
    A_p[:m] = A
    P0p = np.zeros((M, d + 1, 3))
    P0p[:m] = cp0 if P0 is None else P0
    w_snap = np.zeros(M)
    w_snap[:m] = 1.0 / (snap_ref * T ** 7)
    w_jerk = np.zeros(M)
    w_jerk[:m] = 1.0 / (jerk_ref * T ** 5)
    w_ctrl = np.zeros(M)
    w_ctrl[:m] = 1.0 / (L_ref ** 2 * (d + 1))
    # collision samples along every piece
    k_per = np.clip(np.ceil(plen / (cfg.sample_spacing_voxels * f.voxel)).astype(int), 4, 64)
    sp = np.repeat(np.arange(m), k_per)
    su = np.concatenate([(np.arange(k) + 0.5) / k for k in k_per])
    Sb = _bucket(len(sp))
    B_s = np.zeros((Sb, d + 1))
    B_s[:len(sp)] = bernstein(d, su)
    s_piece = np.zeros(Sb, np.int32)
    s_piece[:len(sp)] = sp
    s_w = np.zeros(Sb)
    s_w[:len(sp)] = np.repeat(plen / k_per / L_ref, k_per)
    # waypoint penalty (POIs tighter; the pinned ends carry none)
    K = len(wp)
    Kb = _bucket(K)
    tol = np.where(poi, cfg.poi_tolerance, cfg.waypoint_tolerance) * L_ref
    B_w = np.zeros((Kb, d + 1))
    B_w[:K] = bernstein(d, init.wp_u)
    w_piece = np.zeros(Kb, np.int32)
    w_piece[:K] = init.wp_piece
    w_target = np.zeros((Kb, 3))
    w_target[:K] = wp
    w_w = np.zeros(Kb)
    w_w[1:K - 1] = 1.0 / tol[1:K - 1] ** 2
    soft = margin + f.error_bound + cfg.soft_margin_voxels * f.voxel
    data = {
        "x0_s": x0_s, "scale_s": scale_s, "proj": proj, "x0_i": x0_i, "scale_i": scale_i, "A": A_p, "P0": P0p,
        "Q": snap_matrix(d), "w_snap": w_snap, "Qj": snap_matrix(d, 3), "w_jerk": w_jerk, "w_ctrl": w_ctrl,
        "B_s": B_s, "s_piece": s_piece, "s_w": s_w,
        "B_w": B_w, "w_piece": w_piece, "w_target": w_target, "w_w": w_w,
        "values": _field_values(f, soft), "origin": np.asarray(f.origin, float),
        "inv_voxel": np.array(1.0 / f.voxel), "soft": np.array(soft),
        "box_lo": np.asarray(f.origin, float) + f.voxel, "box_hi": np.asarray(f.upper, float) - f.voxel,
    }
    return TrajoptProblem(collider, cfg, vehicle, margin, wp, poi, owner, init, data, L_ref, (snap_ref, jerk_ref))


_FIELD_CACHE: dict = {}


def _field_values(f, soft: float) -> np.ndarray:
    """float64 grid values capped at soft + 3 voxels (exact wherever the penalty is non-zero:
    neighbouring voxel centres differ by at most sqrt(3) voxels)."""
    cap = soft + 3.0 * f.voxel
    key = (id(f), round(cap, 9))
    hit = _FIELD_CACHE.get(key)
    if hit is not None and hit[0] is f:
        return hit[1]
    vals = np.minimum(np.asarray(f.values, np.float64), cap)
    if len(_FIELD_CACHE) > 4:
        _FIELD_CACHE.clear()
    _FIELD_CACHE[key] = (f, vals)
    return vals
