"""Benchmark of the exact Stage II-a solvers: MTZ (paper) and DFJ on HiGHS against the subset DP.

Instances mimic inspection routing: k POIs with centres uniform in a 100 m cube, m candidate
viewpoints per POI scattered around each centre (10 m standard deviation), a take-off node at the
origin, distances perturbed asymmetrically by up to 10 % (say, wind) and then closed under
shortest paths (so they stay metric), and the first half of the POIs, in random order, ordered.

Run ``python -m vlmplan.experiments.bench_route`` to print the table.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from ..errors import SolverError
from ..route import solve_gtsp

EXACT = ("mtz", "dfj", "dp")


def bench_instance(k: int, m: int, seed: int = 0) -> tuple[np.ndarray, list[list[int]], tuple[int, ...], int]:
    """A random routing instance: (dist (n, n) metres, clusters, order, start node)."""
    rng = np.random.default_rng([seed, k, m])
    centres = rng.uniform(0.0, 100.0, (k, 3))
    points = np.concatenate([np.zeros((1, 3)), np.repeat(centres, m, axis=0) + rng.normal(0.0, 10.0, (k * m, 3))])
    n = len(points)
    dist = np.linalg.norm(points[:, None] - points[None], axis=-1) * (1.0 + 0.1 * rng.uniform(size=(n, n)))
    np.fill_diagonal(dist, 0.0)
    for w in range(n):  # Floyd-Warshall: metric closure
        dist = np.minimum(dist, dist[:, w : w + 1] + dist[w : w + 1, :])
    clusters = [list(range(1 + i * m, 1 + (i + 1) * m)) for i in range(k)]
    order = tuple(int(c) for c in rng.permutation(k)[: k // 2])
    return dist, clusters, order, 0


def _run(method: str, inst, time_limit_s: float, seed: int) -> dict:
    dist, clusters, order, start = inst
    try:
        sol = solve_gtsp(dist, clusters, order=order, start=start, method=method, time_limit_s=time_limit_s, seed=seed)
    except SolverError as err:
        return dict(seconds=float("nan"), cost=float("nan"), optimal=False, gap=float("inf"), status=f"failed: {err}")
    status = "optimal" if sol.optimal else f"time limit (gap {100 * sol.gap:.1f}%)"
    return dict(seconds=sol.seconds, cost=sol.cost, optimal=sol.optimal, gap=sol.gap, status=status)


def bench_route(
    sizes: Sequence[tuple[int, int]] = ((3, 5), (5, 8), (6, 10), (8, 15)),
    seed: int = 0,
    time_limit_s: float = 60.0,
    progress: bool = True,
) -> list[dict]:
    """Time mtz, dfj and dp on one instance per (k POIs, m candidates) size.

    Returns one dict per size: ``k, m, visits, ordered``, then per method ``<method>_s``
    (seconds), ``<method>_cost`` (metres), ``<method>_status`` ("optimal", "time limit (gap ..)"
    or "failed: .."), and ``agree``: whether every proven optimum equals the dp optimum within 1e-6
    relative and no time-limited route beats it.
    """
    rows = []
    for k, m in sizes:
        inst = bench_instance(k, m, seed)
        row: dict = dict(k=k, m=m, visits=k * m, ordered=len(inst[2]))
        for method in ("dp", "dfj", "mtz"):
            r = _run(method, inst, time_limit_s, seed)
            row.update({f"{method}_s": r["seconds"], f"{method}_cost": r["cost"], f"{method}_status": r["status"]})
            if progress:
                print(f"  {k} x {m}: {method:3s} {r['seconds']:8.3f} s  cost {r['cost']:.3f}  {r['status']}",
                      file=sys.stderr, flush=True)
        best = row["dp_cost"]
        row["agree"] = all(
            abs(row[f"{mt}_cost"] - best) <= 1e-6 * best if row[f"{mt}_status"] == "optimal"
            else not row[f"{mt}_cost"] < best * (1 - 1e-6)
            for mt in EXACT
        )
        rows.append(row)
    return rows


def _times(seconds: float, dp_seconds: float) -> str:
    if not dp_seconds > 0:
        return "inf"
    ratio = seconds / dp_seconds
    return format(ratio, ",.0f") if ratio >= 10 else format(ratio, ".2f")


def format_table(rows: Sequence[dict]) -> str:
    """A plain-text table: seconds per method, the ratios mtz/dp and dfj/dp, and MIP status."""
    head = (f"{'k x m':>7} {'visits':>6} {'ord':>3} {'dp s':>9} {'dfj s':>9} {'mtz s':>9} "
            f"{'mtz/dp':>9} {'dfj/dp':>9}  agree  mtz / dfj status")
    lines = [head, "-" * len(head)]
    for r in rows:
        mark = lambda mt: "" if r[f"{mt}_status"] == "optimal" else ">"  # noqa: E731
        secs = lambda mt: mark(mt) + format(r[f"{mt}_s"], ".3g")  # noqa: E731
        ratio = lambda mt: mark(mt) + _times(r[f"{mt}_s"], r["dp_s"])  # noqa: E731
        lines.append(
            f"{r['k']:>3} x {r['m']:<3} {r['visits']:>6} {r['ordered']:>3} {secs('dp'):>9} {secs('dfj'):>9} "
            f"{secs('mtz'):>9} {ratio('mtz'):>9} {ratio('dfj'):>9}  {'yes' if r['agree'] else 'NO':>5}  "
            f"{r['mtz_status']} / {r['dfj_status']}"
        )
    lines.append("'>' = stopped at the time limit (a lower bound on the time to prove optimality).")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Print the benchmark table; ``--sizes 3x5,5x8 --time-limit 60 --seed 0``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="3x5,5x8,6x10,8x15", help="comma-separated KxM (POIs x candidates)")
    ap.add_argument("--time-limit", type=float, default=60.0, help="seconds per MIP solve")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    print(format_table(bench_route(sizes, seed=args.seed, time_limit_s=args.time_limit)))


if __name__ == "__main__":
    main()
