"""Stage II-a front end: exact methods agree with brute force, auto (dp, else lns with its gap and
the one-line warning), route structure (direction, start/end, shared nodes, trivial cases),
verification."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from route_instances import EXACT, close, random_instance, solve  # noqa: E402

from vlmplan.errors import SolverError
from vlmplan.experiments.bench_route import bench_instance
from vlmplan.route import METHODS, route_warning, solve_gtsp, verify_solution


# ---------------------------------------------------------------------------------------------
# Exactness


@pytest.mark.parametrize("seed", range(200))
def test_exact_methods_reach_brute_force_optimum(seed):
    inst = random_instance(seed)
    ref = solve(inst, "brute")
    for method in EXACT:
        sol = solve(inst, method)
        assert sol.optimal and sol.gap <= 1e-6 and sol.method == method
        assert close(sol.cost, ref.cost), (method, sol, ref)
        dist, clusters, order, start, end = inst
        verify_solution(sol, dist, clusters, order, start, end)


def test_auto_uses_dp_for_few_clusters_and_lns_for_many():
    inst = random_instance(3)
    assert solve(inst, "auto").method == "dp"
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 100, (15, 2))
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    clusters = [[i] for i in range(15)]
    big = solve_gtsp(dist, clusters, order=(3, 1, 4))
    assert big.method == "lns" and big.optimal and big.gap <= 1e-6  # its bound closed the gap here
    assert close(big.cost, solve_gtsp(dist, clusters, order=(3, 1, 4), method="dp").cost)
    assert route_warning(big) is None


def test_auto_beyond_the_dp_says_how_close_the_route_is_proven(monkeypatch):
    """30 POIs x 3 candidates is past DP_MAX_CLUSTERS: auto runs lns, whose gap comes from its bound
    and whose optimal flag follows that gap; a route not proven optimal says so in one line."""
    dist, clusters, order, start = bench_instance(30, 3)
    sol = solve_gtsp(dist, clusters, order=order, start=start, time_limit_s=20.0)
    assert sol.method == "lns" and 0.0 <= sol.gap < 0.05
    assert sol.optimal == (sol.gap <= 1e-6)
    note = route_warning(sol)
    assert (note is None) == sol.optimal
    if note is not None:
        assert "\n" not in note and "lns" in note and "Lagrangian" in note and f"{100 * sol.gap:.2f}%" in note
    fake = dataclasses.replace(sol, optimal=False, gap=0.0123)
    assert route_warning(fake) == "route within 1.23% of optimal (lns, bound from the Lagrangian path relaxation)"
    assert route_warning(dataclasses.replace(fake, method="dfj", gap=np.inf)) == (
        "route not proven optimal (dfj, no lower bound)")
    assert route_warning(dataclasses.replace(fake, method="greedy")) is None  # a baseline, on purpose


def test_auto_reads_dp_max_clusters_at_call_time(monkeypatch):
    from vlmplan.route import solve as front

    dist, clusters, order, start = bench_instance(3, 4)
    assert solve_gtsp(dist, clusters, order=order, start=start).method == "dp"
    best = solve_gtsp(dist, clusters, order=order, start=start).cost
    monkeypatch.setattr(front, "DP_MAX_CLUSTERS", 2)
    sol = solve_gtsp(dist, clusters, order=order, start=start)
    assert sol.method == "lns" and close(sol.cost, best)


# ---------------------------------------------------------------------------------------------
# Structure: direction, start/end, shared nodes, trivial cases


@pytest.mark.parametrize("method", EXACT + ("brute",))
def test_asymmetric_distances_direction_matters(method):
    dist = np.array([[0.0, 1.0, 5.0], [10.0, 0.0, 1.0], [3.0, 10.0, 0.0]])
    clusters = [[0], [1], [2]]  # singletons: the paper's y bound would make MTZ infeasible here
    free = solve_gtsp(dist, clusters, method=method)
    assert free.sequence == (0, 1, 2) and close(free.cost, 2.0)
    back = solve_gtsp(dist, clusters, order=(2, 1, 0), method=method)
    assert back.sequence == (2, 1, 0) and close(back.cost, 20.0)
    ended = solve_gtsp(dist, clusters[:2], start=2, end=2, method=method)
    assert ended.sequence == (2, 0, 1, 2) and close(ended.cost, 5.0)


@pytest.mark.parametrize("method", EXACT + ("brute", "greedy", "random"))
def test_node_shared_by_two_clusters_is_two_zero_length_visits(method):
    dist = np.array([[0.0, 4.0, 9.0], [4.0, 0.0, 3.0], [9.0, 3.0, 0.0]])
    sol = solve_gtsp(dist, [[1], [1, 2], [0]], start=0, method=method)
    assert sol.chosen[0] == 1 and sol.sequence[0] == 0
    if method in EXACT:
        assert sol.sequence == (0, 0, 1, 1) and close(sol.cost, 4.0)


def test_no_clusters_is_start_to_end():
    dist = np.array([[0.0, 2.0], [3.0, 0.0]])
    sol = solve_gtsp(dist, [], start=1, end=0)
    assert sol.sequence == (1, 0) and sol.cost == 3.0 and sol.optimal


def test_start_end_respected_on_random_instances():
    for seed in range(10):
        dist, clusters, order, _, _ = random_instance(seed)
        n = len(dist)
        for method in EXACT + ("greedy", "random"):
            sol = solve_gtsp(dist, clusters, order=order, start=n - 1, end=n - 1, method=method)
            assert sol.sequence[0] == n - 1 and sol.sequence[-1] == n - 1


# ---------------------------------------------------------------------------------------------
# Verification


def test_verify_solution_catches_tampering():
    dist, clusters, _, _ = bench_instance(4, 3)
    sol = solve((dist, clusters, (0, 1, 2), 0, None), "dp")
    verify_solution(sol, dist, clusters, (0, 1, 2), 0, None)
    seq, co = list(sol.sequence), list(sol.cluster_order)
    i, j = co.index(0), co.index(1)
    co[i], co[j] = co[j], co[i]
    seq[1 + i], seq[1 + j] = seq[1 + j], seq[1 + i]
    swapped = dataclasses.replace(sol, sequence=tuple(seq), cluster_order=tuple(co))
    missing = dataclasses.replace(sol, sequence=sol.sequence[:-1], cluster_order=sol.cluster_order[:-1])
    foreign = dataclasses.replace(sol, chosen=(int(clusters[1][0]),) + sol.chosen[1:])
    cases = [
        (swapped, "breaking order"),
        (missing, "exactly once"),
        (dataclasses.replace(sol, cost=sol.cost * 1.01), "recomputed from dist"),
        (dataclasses.replace(sol, sequence=(1,) + sol.sequence[1:]), "start node 0"),
        (foreign, "not one of its candidates"),
    ]
    for bad, match in cases:
        with pytest.raises(SolverError, match=match):
            verify_solution(bad, dist, clusters, (0, 1, 2), 0, None)


def test_methods_constant_lists_every_method():
    assert set(METHODS) == {"auto", "mtz", "dfj", "dp", "lns", "brute", "random", "greedy"}
