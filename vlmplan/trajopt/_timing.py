"""Time allocation (step 4, ``time_optimal=True``): iterative per-piece rescaling of the optimised curve."""

from __future__ import annotations

import numpy as np

from ..vehicles import limit_ratios, time_scale_for_limits
from ._certificate import certify
from ._initial import _Initial, _pieces
from ._problem import _assemble
from ._problem_types import TrajoptProblem


def _retimed(prob: TrajoptProblem, z: np.ndarray, factors: np.ndarray) -> TrajoptProblem | None:
    """A problem on durations T * factors whose z = 0 curve keeps z's joint states (derivative k / s^k)."""
    S, I = prob.unpack(z)
    T = prob.durations * factors
    c = prob.config.continuity
    sig = np.concatenate([[factors[0]], np.sqrt(factors[1:] * factors[:-1]), [factors[-1]]])
    S = S / sig[:, None, None] ** np.arange(c + 1)[None, :, None]
    cert = certify(prob.collider, _pieces(S, I, T, prob.config.degree, c), prob.margin, prob.config.max_depth)
    if not cert.ok:
        return None
    init = _Initial(T, S, I, prob.init.line, prob.init.wp_piece, prob.init.wp_u, prob.init.wp_knot, cert)
    r = float(prob.durations.sum() / T.sum())
    refs = (prob.snap_ref[0] * r ** 7, prob.snap_ref[1] * r ** 5)
    return _assemble(prob.collider, prob.config, prob.vehicle, prob.margin, prob.waypoints, prob.is_poi,
                     prob.owner, init, refs, P0=prob.data["P0"][:prob.n_pieces])


def _time_optimal(best, best_total, total_time, log, stats):
    """Iterative per-piece rescaling of the optimised curve (see the module docstring)."""
    cfg, vehicle = best[0].config, best[0].vehicle
    for rnd in range(cfg.time_optimal_rounds):
        prob, z = best
        traj = prob.curve(z)
        s = time_scale_for_limits(traj, vehicle, cfg.limit_fraction)
        r = limit_ratios(traj.time_scaled(s), vehicle)
        cols = [r[:, 0], np.sqrt(r[:, 1])] + ([np.cbrt(r[:, 2])] if vehicle.j_max is not None else [])
        need = np.max(np.stack(cols, 1), axis=1) / cfg.limit_fraction
        logf = 0.7 * np.log(np.clip(need, 0.25, 1.0))
        if len(logf) > 2:  # smooth across neighbours: a jumpy speed profile costs jerk
            logf = np.convolve(np.pad(logf, 1, mode="edge"), [0.25, 0.5, 0.25], mode="valid")
        factors = s * np.exp(logf)
        new = None
        for _ in range(4):
            new = _retimed(prob, z, factors)
            if new is not None:
                break
            factors = np.sqrt(factors * s)  # halve the change (geometrically) and retry
        if new is None:
            stats["notes"].append(f"time-optimal round {rnd}: the retimed curve did not certify; stopped")
            break
        total = total_time(new, new.z0)
        if log:
            log(f"trajopt: time-optimal round {rnd}: {total:.3f} s (was {best_total:.3f} s)")
        if total >= best_total * (1.0 - 1e-3):
            break
        best, best_total = (new, new.z0), total
    return best, best_total
