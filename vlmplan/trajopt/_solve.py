"""The solve loop: :func:`optimize_trajectory` (Stage III end to end) and its chunked, certified,
preconditioned L-BFGS-B over the geometry (step 3); a single waypoint becomes a hover."""

from __future__ import annotations

import time

import numpy as np
from scipy.linalg import solve_triangular
from scipy.optimize import minimize

from ..errors import TrajectoryError
from ..vehicles import time_scale_for_limits
from ._blas import _single_thread_blas
from ._certificate import certify, final_check
from ._initial import _closest_times
from ._kernel import _compiled, _kernels
from ._problem import build_problem, checked_waypoints
from ._problem_types import TrajoptProblem, _device
from ._timing import _time_optimal
from ._types import TrajoptConfig, TrajoptResult


def _optimize_geometry(prob: TrajoptProblem, log, stats: dict) -> np.ndarray:
    """Chunked, preconditioned L-BFGS-B from z = 0 (certified); returns the last certified iterate."""
    cfg = prob.config
    K = _kernels()
    fn, cs = _compiled(prob.data)
    stats["compile_s"] += cs
    dev = _device(prob)
    active, L = prob.preconditioner()
    n_var = prob.n_var

    def z_of(y):
        z = np.zeros(n_var)
        z[active] = solve_triangular(L, y, lower=True, trans="T")
        return z

    w_col = cfg.w_collision
    y_cert = np.zeros(len(active))
    used = 0
    with K.jax.enable_x64(True), _single_thread_blas():
        while used < cfg.max_iterations:
            W = prob.weights(w_col)

            def fun(y):
                stats["evaluations"] += 1
                (v, _), g = fn(z_of(y), dev, W)
                return float(v), solve_triangular(L, np.asarray(g, np.float64)[active], lower=True)

            def record(intermediate_result):  # scipy passes an OptimizeResult to a parameter of this name
                stats["history"].append(float(intermediate_result.fun))

            n_it = min(cfg.check_every, cfg.max_iterations - used)
            res = minimize(fun, y_cert, jac=True, method="L-BFGS-B", callback=record,
                           options={"maxiter": n_it, "ftol": cfg.tolerance, "gtol": 1e-12, "maxcor": 20})
            used += max(int(res.nit), 1)
            step = res.x - y_cert
            accepted, b = False, 0
            for b in range(cfg.max_backtracks + 1):
                y_try = y_cert + step * 0.5 ** b
                if prob.certified(z_of(y_try)):
                    accepted = True
                    break
                stats["backtracks"] += 1
            if log:
                log(f"trajopt: {used} iterations, cost {res.fun:.6g}, {'accepted' if accepted else 'rejected'}"
                    f"{f' after {b} halvings' if b else ''}, w_collision {w_col:g}")
            if accepted:
                y_cert = y_try
            if not accepted or b > 0:
                w_col *= 10.0
                if w_col > cfg.w_collision * 1e4:
                    stats["notes"].append("stopped early: iterates kept leaving the certified region")
                    break
                continue
            if res.nit < n_it:  # converged inside the chunk
                break
    stats["iterations"] += used
    return z_of(y_cert)


def _hover(collider, point: np.ndarray, n_waypoints: int, is_poi: np.ndarray, config: TrajoptConfig, vehicle,
           margin: float, t_start: float) -> TrajoptResult:
    """One distinct waypoint: the vehicle holds ``point`` (3,) m for ``config.hover_s`` seconds.

    The trajectory is one degree-d piece with every control point at ``point`` (at rest, so speed,
    acceleration, jerk and distance are 0), certified like any other; every waypoint time is the
    hover's midpoint. No optimisation runs (no iterations, no cost terms)."""
    cert = certify(collider, np.repeat(np.asarray(point, float)[None, None], config.degree + 1, axis=1), margin,
                   config.max_depth)
    if not cert.ok:  # checked_waypoints found the point free with the margin
        raise TrajectoryError("internal error: the hover point failed its certificate")
    traj = cert.trajectory(np.array([config.hover_s]))
    ok, dmin = final_check(collider, traj, margin)
    if not ok:
        raise TrajectoryError(f"the hover point failed the dense clearance check (min {dmin:.3f} m, margin "
                              f"{margin:g} m) despite its hull certificate")
    wt = np.full(n_waypoints, 0.5 * traj.duration)
    return TrajoptResult(
        trajectory=traj, certified=True, min_clearance=dmin, margin=margin, iterations=0, compile_s=0.0,
        solve_s=time.perf_counter() - t_start, cost_history=np.zeros(0), n_pieces=traj.n_pieces,
        poi_times=wt[np.asarray(is_poi, bool).reshape(-1)], waypoint_times=wt,
        initial=traj, initial_kind=config.initial, vehicle=vehicle,
        max_speed=0.0, max_acceleration=0.0, backtracks=0, evaluations=0, cost_terms={"initial": {}, "final": {}},
        notes=(f"hover: a single viewpoint, held for {config.hover_s:g} s",))


def optimize_trajectory(collider, waypoints: np.ndarray, is_poi: np.ndarray,
                        config: TrajoptConfig = TrajoptConfig(), progress: bool = False) -> TrajoptResult:
    """Stage III: a certified, smooth, timed trajectory through waypoints (n, 3) m with POI flags (n,) bool.

    The waypoints must form a polyline that is collision-free with the margin (each segment passes
    ``collider.segments_free(a, b, margin)``). A single waypoint (or waypoints that all coincide)
    becomes a hover there for ``config.hover_s`` seconds. Raises TrajectoryError when no certified
    curve exists.
    """
    log = (lambda s: print(s, flush=True)) if progress else None
    t_start = time.perf_counter()
    vehicle, margin, wp, _, _ = checked_waypoints(collider, waypoints, is_poi, config)
    if len(wp) == 1:
        return _hover(collider, wp[0], len(np.asarray(waypoints)), is_poi, config, vehicle, margin, t_start)
    prob0 = build_problem(collider, waypoints, is_poi, config)
    cfg, vehicle = prob0.config, prob0.vehicle
    stats = {"compile_s": 0.0, "iterations": 0, "evaluations": 0, "backtracks": 0, "history": [], "notes": []}
    z = _optimize_geometry(prob0, log, stats)

    def total_time(p, zz):
        cv = p.curve(zz)
        return cv.duration * time_scale_for_limits(cv, vehicle, cfg.limit_fraction)

    best, best_total = (prob0, z), total_time(prob0, z)
    if cfg.time_optimal:
        best, best_total = _time_optimal(best, best_total, total_time, log, stats)
    prob, z = best
    cert = prob.certify(z)
    if not cert.ok:  # every accepted iterate passed the same test
        raise TrajectoryError("internal error: the accepted trajectory failed its certificate")
    s = time_scale_for_limits(prob.curve(z), vehicle, cfg.limit_fraction)
    traj = cert.trajectory(prob.durations * s)
    ok, dmin = final_check(collider, traj, prob.margin)
    if not ok:
        raise TrajectoryError(f"the trajectory failed the dense clearance check (min {dmin:.3f} m, margin "
                              f"{prob.margin:g} m) despite its hull certificate")
    s0 = time_scale_for_limits(prob0.curve(prob0.z0), vehicle, cfg.limit_fraction)
    initial = prob0.init.cert.trajectory(prob0.durations * s0)
    hint = s * prob.knot_time(prob.init.wp_piece, prob.init.wp_u)
    wt = _closest_times(traj, prob.waypoints, hint)[prob.owner]
    poi_in = np.asarray(is_poi, bool).reshape(-1)
    ts, _ = traj.piece_samples(32)
    terms = {"initial": prob0.cost_terms(prob0.z0), "final": prob.cost_terms(z)}
    return TrajoptResult(
        trajectory=traj, certified=True, min_clearance=dmin, margin=prob.margin, iterations=stats["iterations"],
        compile_s=stats["compile_s"], solve_s=time.perf_counter() - t_start - stats["compile_s"],
        cost_history=np.array(stats["history"]), n_pieces=traj.n_pieces, poi_times=wt[poi_in], waypoint_times=wt,
        initial=initial, initial_kind=cfg.initial, vehicle=vehicle,
        max_speed=float(np.linalg.norm(traj.velocity(ts), axis=1).max()),
        max_acceleration=float(np.linalg.norm(traj.acceleration(ts), axis=1).max()),
        backtracks=stats["backtracks"], evaluations=stats["evaluations"], cost_terms=terms,
        notes=tuple(stats["notes"]))
