"""Stage II-a MIPs (MTZ, DFJ on HiGHS): the brute-force optimum on non-metric matrices, honest
time limits, and the benchmark against dp."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from route_instances import close, hyp_instance, solve  # noqa: E402

from vlmplan.errors import InfeasibleRoute
from vlmplan.experiments.bench_route import bench_instance, bench_route, format_table
from vlmplan.route import solve_gtsp


def test_mips_on_non_metric_matrices_with_unreachable_pairs():
    for seed in range(25):
        inst = hyp_instance(4, [2, 3, 1, 2], seed, 0.3)
        try:
            ref = solve(inst, "brute").cost
        except InfeasibleRoute:
            for method in ("mtz", "dfj"):
                with pytest.raises(InfeasibleRoute, match="unreachable"):
                    solve(inst, method)
            continue
        for method in ("mtz", "dfj"):
            assert close(solve(inst, method).cost, ref), (seed, method)


def test_mip_time_limit_is_not_reported_optimal():
    dist, clusters, order, start = bench_instance(6, 10)
    best = solve_gtsp(dist, clusters, order=order, start=start, method="dp").cost
    for method in ("mtz", "dfj"):
        sol = solve_gtsp(dist, clusters, order=order, start=start, method=method, time_limit_s=1e-3)
        assert not sol.optimal and sol.gap > 0 and sol.cost >= best * (1 - 1e-9)


def test_bench_route_small():
    rows = bench_route(sizes=((3, 3), (4, 3)), time_limit_s=30.0, progress=False)
    assert all(r["agree"] and r["dp_status"] == "optimal" for r in rows)
    assert all(abs(r["lns_cost"] - r["dp_cost"]) <= 1e-6 * r["dp_cost"] for r in rows)
    table = format_table(rows)
    assert "mtz/dp" in table and "dfj/dp" in table and "lns/dp" in table and len(table.splitlines()) == 6


def test_bench_route_skips_the_mips_and_the_dp_where_they_cannot_finish(monkeypatch):
    from vlmplan.experiments import bench_route as bench
    from vlmplan.route import search

    monkeypatch.setattr(bench, "MIP_MAX_VISITS", 10)
    monkeypatch.setattr(search, "DP_MAX_TABLE", 100)
    rows = bench_route(sizes=((3, 3), (4, 3)), progress=False)
    small, big = rows
    assert small["mtz_status"] == "optimal" and small["dp_status"] == "optimal"
    assert big["mtz_status"].startswith("skipped") and big["dfj_status"].startswith("skipped")
    assert big["dp_status"] == "skipped: table does not fit" and big["lns_cost"] > 0
    line = format_table(rows).splitlines()[3]
    assert line.split()[5] == "-" and line.endswith(" - / -")  # dp seconds, and the MIP status
