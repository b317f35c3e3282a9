"""Random routing instances and small helpers shared by the tests of vlmplan.route."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vlmplan.route import RouteSolution, solve_gtsp

EXACT = ("mtz", "dfj", "dp")
MAX_VISITS = 12  # keeps each MTZ/DFJ solve well under a second


def random_instance(seed: int):
    """Up to 6 clusters of up to 4 candidates (at most MAX_VISITS in all), random Euclidean
    points, mostly with an asymmetric perturbation, an order of length 0..k, optional start/end."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 7))
    sizes = rng.integers(1, 5, size=k)
    while sizes.sum() > MAX_VISITS:
        sizes[int(np.argmax(sizes))] -= 1
    n = int(sizes.sum()) + 2 + int(rng.integers(0, 3))  # some nodes are in no cluster
    pts = rng.uniform(0.0, 100.0, (n, 2))
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    if rng.random() < 0.7:
        dist *= 1.0 + 0.3 * rng.uniform(size=(n, n))
        np.fill_diagonal(dist, 0.0)
    nodes = rng.permutation(n)
    offsets = np.r_[0, np.cumsum(sizes)]
    clusters = [nodes[offsets[i] : offsets[i + 1]].tolist() for i in range(k)]
    order = tuple(int(c) for c in rng.permutation(k)[: int(rng.integers(0, k + 1))])
    start = int(nodes[-1]) if rng.random() < 0.5 else None
    end = int(nodes[-2]) if rng.random() < 0.5 else None
    return dist, clusters, order, start, end


def hyp_instance(draw_k, draw_sizes, seed, inf_frac):
    rng = np.random.default_rng(seed)
    n = sum(draw_sizes) + 2
    dist = rng.uniform(0.0, 50.0, (n, n))  # not metric, not symmetric
    dist[rng.random((n, n)) < inf_frac] = np.inf
    np.fill_diagonal(dist, 0.0)
    offsets = np.r_[0, np.cumsum(draw_sizes)]
    clusters = [list(range(offsets[i], offsets[i + 1])) for i in range(draw_k)]
    order = tuple(int(c) for c in rng.permutation(draw_k)[: int(rng.integers(0, draw_k + 1))])
    start = n - 1 if rng.random() < 0.5 else None
    end = n - 2 if rng.random() < 0.5 else None
    return dist, clusters, order, start, end


def small_matrices(max_examples: int, inf_fracs=(0.0, 0.3, 0.6), min_clusters: int = 1):
    """Hypothesis decorator drawing hyp_instance's (sizes, seed, inf_frac): up to 6 clusters of up to
    4 candidates."""
    def wrap(test):
        drawn = given(sizes=st.lists(st.integers(1, 4), min_size=min_clusters, max_size=6),
                      seed=st.integers(0, 2**31), inf_frac=st.sampled_from(list(inf_fracs)))(test)
        return settings(max_examples=max_examples, deadline=None, suppress_health_check=[HealthCheck.too_slow])(drawn)
    return wrap


def solve(inst, method, **kw) -> RouteSolution:
    dist, clusters, order, start, end = inst
    return solve_gtsp(dist, clusters, order=order, start=start, end=end, method=method, **kw)


def close(a: float, b: float, rtol: float = 1e-6) -> bool:
    return abs(a - b) <= rtol * max(abs(b), 1.0)


def positions(sol: RouteSolution) -> dict[int, int]:
    return {c: i for i, c in enumerate(sol.cluster_order)}
