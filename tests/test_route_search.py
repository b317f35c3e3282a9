"""Stage II-a search: dp agrees with brute force, its table limit, and the baselines."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from route_instances import close, hyp_instance, positions, random_instance, small_matrices, solve  # noqa: E402

from vlmplan.errors import InfeasibleRoute, SolverError
from vlmplan.experiments.bench_route import bench_instance
from vlmplan.route import gtsp_problem, route_cost, solve_dp, solve_gtsp


# ---------------------------------------------------------------------------------------------
# Dynamic programming


@small_matrices(max_examples=150)
def test_dp_matches_brute_force_on_arbitrary_matrices(sizes, seed, inf_frac):
    """Non-metric, asymmetric, partly unreachable: dp and brute agree, or both find no route."""
    inst = hyp_instance(len(sizes), sizes, seed, inf_frac)
    try:
        ref = solve(inst, "brute")
    except InfeasibleRoute:
        with pytest.raises(InfeasibleRoute, match="unreachable"):
            solve(inst, "dp")
        return
    assert close(solve(inst, "dp").cost, ref.cost)


def test_dp_refuses_a_table_too_large_and_auto_falls_back_to_lns(monkeypatch):
    from vlmplan.route import search

    dist, clusters, order, start = bench_instance(3, 4)
    monkeypatch.setattr(search, "DP_MAX_TABLE", 10)
    with pytest.raises(SolverError, match="use method='lns'"):
        solve_gtsp(dist, clusters, order=order, start=start, method="dp")
    sol = solve_gtsp(dist, clusters, order=order, start=start)
    assert sol.method == "lns" and close(sol.cost, solve_gtsp(dist, clusters, order=order, start=start,
                                                               method="brute").cost)


def test_one_dp_table_limit_moves_auto_and_solve_dp_together(monkeypatch):
    """DP_MAX_TABLE is bound in vlmplan.route.search only and read at call time: setting it there
    changes what "auto" chooses and what solve_dp accepts, at the same table size."""
    from vlmplan.route import search

    dist, clusters, order, start = bench_instance(3, 4)
    p = gtsp_problem(dist, clusters, order, start)
    table = search.dp_masks(p) * len(p.nodes)
    monkeypatch.setattr(search, "DP_MAX_TABLE", table)  # fits exactly
    assert solve_gtsp(dist, clusters, order=order, start=start).method == "dp"
    assert solve_dp(p).optimal
    monkeypatch.setattr(search, "DP_MAX_TABLE", table - 1)  # one entry short
    assert solve_gtsp(dist, clusters, order=order, start=start).method == "lns"
    with pytest.raises(SolverError, match="use method='lns'"):
        solve_dp(p)
    with pytest.raises(SolverError, match="use method='lns'"):
        solve_gtsp(dist, clusters, order=order, start=start, method="dp")


def test_dp_tabulates_only_the_cluster_sets_that_keep_the_order():
    """r ordered of k clusters: (r + 1) 2^(k - r) sets, so a long order fits where 2^k would not."""
    from vlmplan.route import search

    rng = np.random.default_rng(1)
    pts = rng.uniform(0, 100, (24, 2))
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    clusters = [[i] for i in range(22)]
    order = tuple(range(20))
    p = gtsp_problem(dist, clusters, order)
    assert search.dp_masks(p) == 21 * 4 and search._admissible_masks(p).size == 84
    sol = solve_gtsp(dist, clusters, order=order, method="dp")  # 2^22 x 22 entries would not fit
    assert sol.optimal and [c for c in sol.cluster_order if c < 20] == list(order)
    routes = []  # every order-keeping route: insert the free clusters 20 and 21 anywhere
    for i in range(21):
        for j in range(22):
            for a, b in ((20, 21), (21, 20)):
                seq = list(order)
                seq.insert(i, a)
                seq.insert(j, b)
                routes.append(seq)
    assert close(sol.cost, min(route_cost(r, dist) for r in routes))


def test_dp_solves_8_pois_by_15_candidates_fast():
    dist, clusters, order, start = bench_instance(8, 15)
    sol = solve_gtsp(dist, clusters, order=order, start=start, method="dp")
    assert sol.optimal and sol.seconds < 0.5


# ---------------------------------------------------------------------------------------------
# Baselines


@pytest.mark.parametrize("seed", range(40))
def test_baselines_keep_order_visit_every_cluster_and_cost_at_least_the_optimum(seed):
    inst = random_instance(seed)
    dist, clusters, order, start, end = inst
    best = solve(inst, "dp").cost
    for method in ("greedy", "random"):
        sol = solve(inst, method, seed=seed)
        assert not sol.optimal and sol.method == method
        assert sorted(sol.cluster_order) == list(range(len(clusters)))
        assert all(sol.chosen[i] in clusters[i] for i in range(len(clusters)))
        pos = positions(sol)
        assert all(pos[a] < pos[b] for a, b in zip(order, order[1:]))
        assert sol.cost >= best * (1 - 1e-9)


def test_random_baseline_is_seeded():
    dist, clusters, order, start = bench_instance(5, 3)
    inst = (dist, clusters, order, start, None)
    assert solve(inst, "random", seed=4).sequence == solve(inst, "random", seed=4).sequence
    assert len({solve(inst, "random", seed=s).sequence for s in range(20)}) > 1


def test_greedy_takes_nearest_next_from_start():
    pts = np.array([[0.0], [1.0], [3.0], [-2.5]])
    dist = np.abs(pts - pts.T)
    sol = solve_gtsp(dist, [[1], [2], [3]], start=0, method="greedy")
    assert sol.sequence == (0, 1, 2, 3)
