"""Stage II-a large neighbourhood search (route/lns.py) and its lower bound (route/bound.py): the
bound never exceeds the optimum, lns never beats it and reaches it on small instances, order and
start/end kept, seeded, time limit, unreachable pairs."""

from __future__ import annotations

import itertools
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from route_instances import close, hyp_instance, positions, random_instance, small_matrices, solve  # noqa: E402

from vlmplan.errors import InfeasibleRoute, SolverError
from vlmplan.experiments.bench_route import bench_instance
from vlmplan.route import gtsp_problem, lower_bound, solve_dp, solve_gtsp, solve_lns, verify_solution
from vlmplan.route.lns import _rank, admissible_positions, best_candidates, lengths

# ---------------------------------------------------------------------------------------------
# The bound


@small_matrices(max_examples=120, inf_fracs=(0.0, 0.2, 0.5))
def test_bound_never_exceeds_the_optimum(sizes, seed, inf_frac):
    """Non-metric, asymmetric, partly unreachable: bound <= dp optimum, equal when it says exact."""
    dist, clusters, order, start, end = hyp_instance(len(sizes), sizes, seed, inf_frac)
    p = gtsp_problem(dist, clusters, order, start, end)
    try:
        opt = solve_dp(p).objective
    except InfeasibleRoute:
        return
    for upper in (opt, 1.5 * opt + 1.0):  # the target of the steps moves them, never the validity
        b = lower_bound(p, upper, iterations=30)
        assert b.value <= opt * (1 + 1e-9) + 1e-9, (b, opt)
        if b.method == "exact":
            assert close(b.value, opt) and close(p.d_start[b.visits[0]] + p.D[b.visits[:-1], b.visits[1:]].sum()
                                                 + p.d_end[b.visits[-1]], opt)


def test_bound_is_within_two_percent_on_the_12_by_20_bench_instance():
    dist, clusters, order, start = bench_instance(12, 20)
    p = gtsp_problem(dist, clusters, order, start)
    opt = solve_dp(p).objective
    b = lower_bound(p, opt, iterations=10)
    assert opt * 0.98 <= b.value <= opt * (1 + 1e-9)


def test_bound_is_exact_when_every_cluster_is_ordered():
    """No free cluster: the walks are the routes, so the bound is the optimum and names its route."""
    dist, clusters, _, start = bench_instance(6, 4)
    p = gtsp_problem(dist, clusters, (2, 0, 5, 1, 4, 3), start)
    b = lower_bound(p, 1e9)
    assert b.method == "exact" and b.iterations == 1 and close(b.value, solve_dp(p).objective)
    assert list(p.cluster_of[list(b.visits)]) == [2, 0, 5, 1, 4, 3]


# ---------------------------------------------------------------------------------------------
# The search


@pytest.mark.parametrize("seed", range(0, 200, 4))
def test_lns_reaches_the_optimum_on_small_instances(seed):
    """k <= 6 (random_instance): equal to dp on every one of seeds 0..199 with seed=0 (checked;
    50 of them run here), and optimal=True only when the bound closed the gap."""
    inst = random_instance(seed)
    best = solve(inst, "dp").cost
    sol = solve(inst, "lns")
    assert sol.method == "lns" and close(sol.cost, best), (sol, best)
    assert sol.optimal == (sol.gap <= 1e-6)


@small_matrices(max_examples=60, min_clusters=2)
def test_lns_never_beats_the_optimum_and_never_invents_a_route(sizes, seed, inf_frac):
    inst = hyp_instance(len(sizes), sizes, seed, inf_frac)
    try:
        best = solve(inst, "dp").cost
    except InfeasibleRoute:
        with pytest.raises((InfeasibleRoute, SolverError)):
            solve(inst, "lns")
        return
    try:
        sol = solve(inst, "lns")  # verified by solve_gtsp: clusters, order, start/end, cost
    except SolverError as err:
        assert "unreachable" in str(err)
        return
    assert sol.cost >= best * (1 - 1e-9)
    assert not sol.optimal or close(sol.cost, best)


def test_lns_keeps_order_start_and_end_beyond_the_dp():
    dist, clusters, order, start = bench_instance(20, 4)
    end = int(clusters[7][0])
    sol = solve_gtsp(dist, clusters, order=order, start=start, end=end, method="lns", seed=3)
    verify_solution(sol, dist, clusters, order, start, end)
    assert sol.sequence[0] == start and sol.sequence[-1] == end and len(sol.sequence) == 22
    pos = positions(sol)
    assert len(order) == 10 and all(pos[a] < pos[b] for a, b in zip(order, order[1:]))
    greedy = solve_gtsp(dist, clusters, order=order, start=start, end=end, method="greedy")
    assert sol.cost <= greedy.cost * (1 + 1e-9)  # warm-started by greedy
    assert sol.cost >= solve_gtsp(dist, clusters, order=order, start=start, end=end, method="dp").cost * (1 - 1e-9)


def test_lns_is_deterministic_given_its_seed():
    dist, clusters, order, start = bench_instance(18, 5)
    p = gtsp_problem(dist, clusters, order, start)
    runs = [solve_lns(p, seed=7, iterations=600, time_limit_s=60.0, bound=False) for _ in range(2)]
    assert runs[0] == runs[1]
    assert np.isinf(runs[0].gap) and not runs[0].optimal  # no bound asked for: nothing proven


def test_lns_stops_near_its_time_limit():
    dist, clusters, order, start = bench_instance(30, 10)
    p = gtsp_problem(dist, clusters, order, start)
    t0 = time.perf_counter()
    tour = solve_lns(p, time_limit_s=0.3, iterations=10**7)
    assert time.perf_counter() - t0 < 5.0  # loose: one bound step and one search step may overrun
    assert len(tour.visits) == 30 and tour.gap > 0 and not tour.optimal


def test_lns_proves_a_route_infeasible_through_its_bound():
    inf = np.inf
    dist = np.array([[0.0, inf, inf], [inf, 0.0, inf], [1.0, 1.0, 0.0]])  # 2 first, then 0 and 1 adjacent
    with pytest.raises(InfeasibleRoute, match="no route visits every cluster"):
        solve_gtsp(dist, [[0], [1], [2]], method="lns")


# ---------------------------------------------------------------------------------------------
# Moves


def test_best_candidates_is_exact_for_a_fixed_cluster_order():
    dist, clusters, order, start, end = random_instance(11)
    p = gtsp_problem(dist, clusters, order, start, end)
    L = lengths(p)
    rng = np.random.default_rng(0)
    for _ in range(5):
        seq = rng.permutation(p.k)
        visits, cost = best_candidates(p, L, seq)
        assert list(p.cluster_of[visits]) == list(seq)
        every = [p.d_start[v[0]] + sum(p.D[a, b] for a, b in zip(v, v[1:])) + p.d_end[v[-1]]
                 for v in itertools.product(*(p.members[c] for c in seq))]
        assert close(cost, min(every))


def test_admissible_positions_keep_the_order():
    rank = np.array([0, -1, 1, -1, 2])  # clusters 0, 2, 4 ordered in that order; 1, 3 free
    seq = np.array([1, 0, 3, 4])
    assert admissible_positions(rank, seq, 2).tolist() == [False, False, True, True, False]
    assert admissible_positions(rank, seq, 3).all()
    p = gtsp_problem(np.zeros((5, 5)), [[i] for i in range(5)], order=(0, 2, 4))
    assert _rank(p).tolist() == rank.tolist()
