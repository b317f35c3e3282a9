"""Flights that stop: :func:`optimize_with_dwells` hovers at chosen waypoints for given times.

A waypoint that serves several POIs is a place to stop and turn: the vehicle arrives at rest,
hovers while the camera turns from one POI to the next, and leaves from rest. The waypoint list
is cut at every such waypoint into legs; each leg is optimised on its own (rest to rest, as
:func:`~vlmplan.trajopt.optimize_trajectory` always plans) and the legs are joined by constant
pieces (every control point at the waypoint) lasting the dwell. At a joint every derivative is
zero on both sides, so the joined curve keeps the legs' continuity; each leg and each hover
point is certified, so the whole flight is. A single waypoint is a pure hover.
"""

from __future__ import annotations

import numpy as np

from ..errors import TrajectoryError
from ..trajectory import Trajectory
from ..vehicles import get_vehicle
from ._solve import optimize_trajectory
from ._types import TrajoptConfig, TrajoptResult


def hover_piece(position: np.ndarray, duration_s: float, degree: int) -> Trajectory:
    """A constant Bezier piece at ``position`` (3,) m lasting ``duration_s`` seconds."""
    cp = np.repeat(np.asarray(position, float).reshape(1, 1, 3), degree + 1, axis=1)
    return Trajectory(cp, np.array([float(duration_s)]))


def concatenate(parts: list[Trajectory]) -> Trajectory:
    """One trajectory from pieces of equal degree flown one after another."""
    return Trajectory(np.concatenate([p.control_points for p in parts]), np.concatenate([p.durations for p in parts]))


def optimize_with_dwells(collider, waypoints: np.ndarray, is_poi: np.ndarray, dwell_s: np.ndarray,
                         config: TrajoptConfig = TrajoptConfig()) -> TrajoptResult:
    """Stage III with stops: like ``optimize_trajectory`` for waypoints (n, 3) m and POI flags
    (n,), hovering ``dwell_s[w]`` seconds (n,) at each waypoint with a positive dwell.

    ``waypoint_times`` / ``poi_times`` give the *arrival* time at each waypoint (the start of
    its hover). Raises TrajectoryError when a leg cannot be certified or a hover point is not
    free with the margin.
    """
    wps = np.atleast_2d(np.asarray(waypoints, float))
    is_poi = np.asarray(is_poi, bool).reshape(-1)
    dwell = np.asarray(dwell_s, float).reshape(-1)
    n = len(wps)
    if len(is_poi) != n or len(dwell) != n:
        raise TrajectoryError(f"waypoints ({n}), is_poi ({len(is_poi)}) and dwell_s ({len(dwell)}) disagree")
    if np.any(dwell < 0) or not np.all(np.isfinite(dwell)):
        raise TrajectoryError("dwell times must be finite and >= 0 s")
    if not np.any(dwell > 0):
        return optimize_trajectory(collider, wps, is_poi, config)
    vehicle = get_vehicle(config.vehicle if config.vehicle is not None else "quadrotor")
    margin = config.margin if config.margin is not None else 0.0
    breaks = sorted({0, n - 1} | {int(w) for w in np.flatnonzero(dwell > 0)})
    parts: list[Trajectory] = []
    initial: list[Trajectory] = []
    legs: list[TrajoptResult] = []
    times = np.zeros(n)
    clock = 0.0

    def hover(w: int) -> None:
        nonlocal clock
        if dwell[w] <= 0:
            return
        if not collider.points_free(wps[w][None], margin)[0]:
            raise TrajectoryError(f"hover waypoint {w} at {wps[w].round(2).tolist()} is not free (margin {margin:g} m)")
        piece = hover_piece(wps[w], dwell[w], config.degree)
        parts.append(piece)
        initial.append(piece)
        clock += dwell[w]

    times[0] = 0.0
    hover(0)
    for a, b in zip(breaks, breaks[1:]):
        res = optimize_trajectory(collider, wps[a:b + 1], is_poi[a:b + 1], config)
        legs.append(res)
        times[a + 1:b + 1] = clock + np.asarray(res.waypoint_times)[1:]
        parts.append(res.trajectory)
        initial.append(res.initial)
        clock += res.trajectory.duration
        hover(b)
    traj = concatenate(parts)
    clear = [r.min_clearance for r in legs] + [float(collider.clearance(wps[w][None])[0]) for w in breaks if dwell[w] > 0]
    return TrajoptResult(
        trajectory=traj, certified=all(r.certified for r in legs), min_clearance=float(min(clear)), margin=margin,
        iterations=sum(r.iterations for r in legs), compile_s=sum(r.compile_s for r in legs),
        solve_s=sum(r.solve_s for r in legs),
        cost_history=np.concatenate([r.cost_history for r in legs]) if legs else np.zeros(0),
        n_pieces=traj.n_pieces, poi_times=times[is_poi], waypoint_times=times, initial=concatenate(initial),
        initial_kind=config.initial, vehicle=legs[0].vehicle if legs else vehicle,
        max_speed=max([r.max_speed for r in legs], default=0.0),
        max_acceleration=max([r.max_acceleration for r in legs], default=0.0),
        backtracks=sum(r.backtracks for r in legs), evaluations=sum(r.evaluations for r in legs),
        cost_terms={f"leg{i}": r.cost_terms for i, r in enumerate(legs)},
        notes=tuple(x for r in legs for x in r.notes) + (f"hovers at {int(np.sum(dwell > 0))} waypoint(s)",),
        dwell_s=dwell,
    )
