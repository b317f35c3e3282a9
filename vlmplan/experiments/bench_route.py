"""Benchmark of the Stage II-a solvers: MTZ (paper) and DFJ on HiGHS and lns against the subset DP.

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
from ..route import gtsp_problem, solve_gtsp
from ..route.search import dp_fits

EXACT = ("mtz", "dfj", "dp")
METHODS = ("dp", "lns", "dfj", "mtz")
SIZES = ((3, 5), (5, 8), (6, 10), (8, 15), (12, 20), (20, 20), (30, 20))
MIP_MAX_VISITS = 120
"""The MIPs run up to this many visits (8 POIs x 15 candidates, where MTZ already needs more than a
minute); beyond, their columns read "-"."""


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


def _skip(method: str, inst) -> str | None:
    """Why ``method`` does not run on ``inst`` (None: it runs)."""
    dist, clusters, order, start = inst
    visits = sum(len(c) for c in clusters)
    if method in ("mtz", "dfj") and visits > MIP_MAX_VISITS:
        return f"skipped: {visits} visits > {MIP_MAX_VISITS}"
    if method == "dp" and not dp_fits(gtsp_problem(dist, clusters, order, start)):
        return "skipped: table does not fit"
    return None


def _run(method: str, inst, time_limit_s: float, seed: int) -> dict:
    dist, clusters, order, start = inst
    skip = _skip(method, inst)
    if skip is not None:
        return dict(seconds=float("nan"), cost=float("nan"), optimal=False, gap=float("inf"), status=skip)
    limit = None if method == "lns" else time_limit_s  # lns: its own default (LNS_TIME_LIMIT_S)
    try:
        sol = solve_gtsp(dist, clusters, order=order, start=start, method=method, time_limit_s=limit, seed=seed)
    except SolverError as err:
        return dict(seconds=float("nan"), cost=float("nan"), optimal=False, gap=float("inf"), status=f"failed: {err}")
    status = "optimal" if sol.optimal else f"gap {100 * sol.gap:.2f}%"
    return dict(seconds=sol.seconds, cost=sol.cost, optimal=sol.optimal, gap=sol.gap, status=status)


def _agree(row: dict) -> bool:
    """Every proven optimum equals the dp optimum (1e-6 relative) and no other route beats it."""
    best = row["dp_cost"]
    if not best == best:  # dp did not run: nothing to compare with
        return True
    ok = []
    for mt in METHODS:
        cost = row[f"{mt}_cost"]
        if cost != cost:
            continue
        ok.append(abs(cost - best) <= 1e-6 * best if row[f"{mt}_status"] == "optimal" else not cost < best * (1 - 1e-6))
    return all(ok)


def bench_route(
    sizes: Sequence[tuple[int, int]] = SIZES,
    seed: int = 0,
    time_limit_s: float = 20.0,
    progress: bool = True,
) -> list[dict]:
    """Time dp, lns, dfj and mtz on one instance per (k POIs, m candidates) size.

    Returns one dict per size: ``k, m, visits, ordered``, then per method ``<method>_s``
    (seconds), ``<method>_cost`` (metres), ``<method>_gap`` (proven relative gap) and
    ``<method>_status`` ("optimal", "gap ..%", "skipped: .." or "failed: .."), and ``agree``
    (:func:`_agree`). ``time_limit_s`` applies to each MIP solve; lns keeps its own default.
    """
    rows = []
    for k, m in sizes:
        inst = bench_instance(k, m, seed)
        row: dict = dict(k=k, m=m, visits=k * m, ordered=len(inst[2]))
        for method in METHODS:
            r = _run(method, inst, time_limit_s, seed)
            row.update({f"{method}_s": r["seconds"], f"{method}_cost": r["cost"], f"{method}_gap": r["gap"],
                        f"{method}_status": r["status"]})
            if progress:
                print(f"  {k} x {m}: {method:3s} {r['seconds']:8.3f} s  cost {r['cost']:.3f}  {r['status']}",
                      file=sys.stderr, flush=True)
        row["agree"] = _agree(row)
        rows.append(row)
    return rows


def _times(seconds: float, dp_seconds: float) -> str:
    if seconds != seconds:
        return "-"
    if not dp_seconds > 0:
        return "-" if dp_seconds != dp_seconds else "inf"
    ratio = seconds / dp_seconds
    return format(ratio, ",.0f") if ratio >= 10 else format(ratio, ".2f")


def format_table(rows: Sequence[dict]) -> str:
    """A plain-text table: seconds per method, the ratios mtz/dp and dfj/dp, lns's cost, its proven
    gap and its cost over the dp optimum, and the MIP status."""
    head = (f"{'k x m':>7} {'visits':>6} {'ord':>3} {'dp s':>8} {'lns s':>7} {'dfj s':>8} {'mtz s':>8} "
            f"{'mtz/dp':>7} {'dfj/dp':>7} {'lns cost':>9} {'lns gap':>8} {'lns/dp':>8}  agree  mtz / dfj status")
    lines = [head, "-" * len(head)]
    for r in rows:
        mark = lambda mt: "" if r[f"{mt}_status"] in ("optimal",) or mt == "lns" else ">"  # noqa: E731

        def secs(mt: str) -> str:
            return "-" if r[f"{mt}_s"] != r[f"{mt}_s"] else mark(mt) + format(r[f"{mt}_s"], ".3g")

        def ratio(mt: str) -> str:
            text = _times(r[f"{mt}_s"], r["dp_s"])
            return text if text == "-" else mark(mt) + text

        cost_ratio = "-" if r["dp_cost"] != r["dp_cost"] or r["lns_cost"] != r["lns_cost"] else format(
            r["lns_cost"] / r["dp_cost"], ".4f")
        gap = "-" if not np.isfinite(r["lns_gap"]) else f"{100 * r['lns_gap']:.2f}%"
        lns_cost = "-" if r["lns_cost"] != r["lns_cost"] else format(r["lns_cost"], ".1f")
        status = lambda mt: "-" if r[f"{mt}_status"].startswith("skipped") else r[f"{mt}_status"]  # noqa: E731
        lines.append(
            f"{r['k']:>3} x {r['m']:<3} {r['visits']:>6} {r['ordered']:>3} {secs('dp'):>8} {secs('lns'):>7} "
            f"{secs('dfj'):>8} {secs('mtz'):>8} {ratio('mtz'):>7} {ratio('dfj'):>7} {lns_cost:>9} {gap:>8} "
            f"{cost_ratio:>8}  {'yes' if r['agree'] else 'NO':>5}  {status('mtz')} / {status('dfj')}"
        )
    lines.append("'>' = stopped at the time limit (a lower bound on the time to prove optimality); '-' = not run: "
                 f"the MIPs beyond {MIP_MAX_VISITS} visits, dp where its table does not fit "
                 "(vlmplan.route.search.DP_MAX_TABLE).")
    lines.append("lns gap = (cost - lower bound) / cost, the bound from the Lagrangian path relaxation "
                 "(vlmplan.route.bound); lns/dp = lns cost over the dp optimum.")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    """Print the benchmark table; ``--sizes 3x5,5x8 --time-limit 20 --seed 0``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default=",".join(f"{k}x{m}" for k, m in SIZES),
                    help="comma-separated KxM (POIs x candidates)")
    ap.add_argument("--time-limit", type=float, default=20.0, help="seconds per MIP solve")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    print(format_table(bench_route(sizes, seed=args.seed, time_limit_s=args.time_limit)))


if __name__ == "__main__":
    main()
