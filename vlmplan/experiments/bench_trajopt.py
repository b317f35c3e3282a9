"""Benchmark of Stage III: compile time, cost+gradient time and full optimisation time vs waypoints.

Waypoints come from a seeded collision-free random walk in the scene's flight region (every
segment passes ``collider.segments_free`` with the vehicle margin); every fifth waypoint is a POI.
Times are wall-clock seconds on this machine; "optimise" is a whole ``optimize_trajectory`` call
after the kernel for that size was compiled (initial curve, L-BFGS, certificates, timing, final
dense clearance check), median of ``repeats`` runs.

    python -m vlmplan.experiments.bench_trajopt [scene] [sizes...]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ..geometry import collider as get_collider
from ..trajopt import TrajoptConfig, build_problem, optimize_trajectory

__all__ = ["random_walk", "bench_trajopt", "format_table", "main"]


def random_walk(col, n: int, margin: float, seed: int = 0, step: float | None = None,
                max_tries: int = 200) -> np.ndarray:
    """(n, 3) waypoints of a collision-free random walk (each segment free with ``margin``)."""
    rng = np.random.default_rng(seed)
    f = col.field
    lo = np.asarray(col.scene.flight_bounds[0] if col.scene.flight_bounds is not None else f.origin, float)
    hi = np.asarray(col.scene.flight_bounds[1] if col.scene.flight_bounds is not None else f.upper, float)
    step = float(step if step is not None else 0.08 * np.linalg.norm(hi - lo))
    start = None
    for _ in range(10_000):
        p = rng.uniform(lo, hi)
        if f.lower_bound(p[None])[0] >= margin + step * 0.1:
            start = p
            break
    if start is None:
        raise RuntimeError("random_walk: found no free start point")
    pts = [start]
    heading = rng.normal(size=3)
    heading[2] *= 0.3
    while len(pts) < n:
        for _ in range(max_tries):
            d = heading / np.linalg.norm(heading) + 0.9 * rng.normal(size=3) * np.array([1.0, 1.0, 0.4])
            d /= np.linalg.norm(d)
            q = pts[-1] + d * step * rng.uniform(0.5, 1.2)
            if np.any(q < lo) or np.any(q > hi):
                continue
            if col.segments_free(pts[-1][None], q[None], margin)[0]:
                pts.append(q)
                heading = d
                break
        else:  # stuck: turn around
            heading = -heading
            if len(pts) > 1:
                pts.pop()
    return np.array(pts)


def _scene(scene_name: str):
    from ..scenes import load_scene

    return load_scene(scene_name)


def bench_trajopt(scene_name: str = "harbor", sizes=(10, 30, 100), seed: int = 0, repeats: int = 3,
                  config: TrajoptConfig = TrajoptConfig(), grad_calls: int = 50) -> list[dict]:
    """One row per size: compile s, ms per cost+gradient, optimise s, iterations, pieces, clearance."""
    scene = _scene(scene_name)
    col = get_collider(scene)
    _ = col.field  # build the distance field outside the timings
    rows = []
    for n in sizes:
        prob_cfg = config
        vehicle_margin = build_margin(prob_cfg)
        wp = random_walk(col, n, vehicle_margin, seed=seed + n)
        is_poi = np.zeros(n, bool)
        is_poi[::5] = True
        first = optimize_trajectory(col, wp, is_poi, prob_cfg)  # compiles (if needed) and warms up
        prob = build_problem(col, wp, is_poi, prob_cfg)
        z = prob.z0 + 1e-3
        prob.cost_and_grad(z)
        t = time.perf_counter()
        for _ in range(grad_calls):
            prob.cost_and_grad(z)
        per_grad = (time.perf_counter() - t) / grad_calls
        times, res = [], first
        for _ in range(repeats):
            t = time.perf_counter()
            res = optimize_trajectory(col, wp, is_poi, prob_cfg)
            times.append(time.perf_counter() - t)
        rows.append({
            "scene": scene.name, "waypoints": n, "variables": prob.n_var, "pieces_opt": prob.n_pieces,
            "compile_s": first.compile_s, "grad_ms": per_grad * 1e3, "optimize_s": float(np.median(times)),
            "iterations": res.iterations, "evaluations": res.evaluations, "pieces": res.n_pieces,
            "min_clearance_m": res.min_clearance, "margin_m": res.margin, "duration_s": res.trajectory.duration,
            "length_m": res.trajectory.arc_length(), "certified": res.certified, "backtracks": res.backtracks,
        })
    return rows


def build_margin(config: TrajoptConfig) -> float:
    from ..vehicles import get_vehicle

    v = get_vehicle(config.vehicle if config.vehicle is not None else "quadrotor")
    return float(v.margin if config.margin is None else config.margin)


def format_table(rows: list[dict]) -> str:
    """A plain-text table of :func:`bench_trajopt` rows."""
    head = ("scene", "wps", "vars", "compile s", "cost+grad ms", "optimise s", "iters", "evals", "pieces",
            "min clr m", "margin m", "T s", "length m", "certified")
    lines = ["  ".join(f"{h:>12}" for h in head)]
    for r in rows:
        vals = (r["scene"], r["waypoints"], r["variables"], f"{r['compile_s']:.2f}", f"{r['grad_ms']:.2f}",
                f"{r['optimize_s']:.3f}", r["iterations"], r["evaluations"], r["pieces"],
                f"{r['min_clearance_m']:.2f}", f"{r['margin_m']:.2f}", f"{r['duration_s']:.1f}",
                f"{r['length_m']:.1f}", r["certified"])
        lines.append("  ".join(f"{str(v):>12}" for v in vals))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    scene = argv[0] if argv else "harbor"
    sizes = tuple(int(a) for a in argv[1:]) or (10, 30, 100)
    print(format_table(bench_trajopt(scene, sizes)))


if __name__ == "__main__":
    main()
