"""Stage II-a large neighbourhood search (``method="lns"``): good routes where the dp does not fit.

The search state is a cluster order that keeps ``p.order``; the candidates are never part of the
state, because for a fixed cluster order the best candidate of every cluster is a shortest path
through a layered graph (layer i = the candidates of the i-th cluster), solved exactly and
vectorised by :func:`best_candidates`. One iteration:

1. destroy: remove q clusters from the current order (q random in 1..``max_remove``), chosen by
   one of three moves: q random clusters, q consecutive clusters, or a random cluster and its
   q - 1 nearest clusters (nearest by the shortest distance between their candidates);
2. repair: reinsert them one by one (in random order) at their cheapest admissible position with
   their cheapest candidate, the neighbours' candidates held fixed (:func:`cheapest_insertion`);
   in half of the iterations each added length is scaled by 1 + 0.2 U(0, 1), to leave near ties;
3. re-select every candidate for the new order exactly (:func:`best_candidates`), so the new
   route is never worse than the repaired one;
4. accept the new order when it beats the current one or costs less than the best one times
   (1 + T), the threshold T falling linearly from ``accept`` to 0 over the iterations
   (record-to-record travel), and keep the best route seen.

It starts from the better of the greedy baseline (:func:`vlmplan.route.search.solve_greedy`) and a
cheapest-insertion construction, both with their candidates re-selected. Unreachable (inf) pairs
are searched with a large finite length so that a route with fewer of them always wins; a final
route that still crosses one raises. Every random choice comes from ``numpy.random.default_rng(seed)``
and the schedule counts iterations, not seconds, so a run is deterministic given ``seed`` unless
``time_limit_s`` cuts it short. It stops after ``iterations``, at ``time_limit_s``, or as soon as
the lower bound of :mod:`vlmplan.route.bound` proves the route within ``gap_tol`` of optimal
(:func:`solve_lns`, which reports that gap).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import SolverError
from .bound import lower_bound
from .problem import GtspProblem, Tour, no_route_error
from .search import solve_greedy

LNS_TIME_LIMIT_S = 5.0
"""Default wall-clock limit of :func:`solve_lns` (seconds), the bound included."""

# ---------------------------------------------------------------------------------------------
# Lengths with a terminal: one matrix for start -> visit, visit -> visit and visit -> end


@dataclass(frozen=True)
class Lengths:
    """Visit-to-visit lengths extended by a terminal index K (start as a tail, end as a head)."""

    X: np.ndarray
    """(K + 1, K + 1) float: X[u, v] for visits u, v; X[K, v] = d_start[v]; X[u, K] = d_end[u];
    X[K, K] = 0. Unreachable pairs hold ``big`` instead of inf."""
    big: float
    """Length that stands for an unreachable pair: longer than any route without one."""
    near: np.ndarray
    """(k, k) int: near[c] lists the clusters by their shortest candidate-to-candidate distance
    from cluster c (c itself first)."""


def lengths(p: GtspProblem) -> Lengths:
    """The :class:`Lengths` of ``p``."""
    K = len(p.nodes)
    X = np.zeros((K + 1, K + 1))
    X[:K, :K] = p.D
    X[K, :K] = p.d_start
    X[:K, K] = p.d_end
    finite = np.isfinite(X)
    top = float(X[finite].max()) if finite.any() else 0.0
    big = (top + 1.0) * (p.k + 2)
    X = np.where(finite, X, big)
    gap = np.full((p.k, p.k), np.inf)
    for c, mem in enumerate(p.members):
        sym = np.minimum(X[mem][:, :K], X[:K, mem].T)  # (m_c, K) either direction
        gap[c] = np.minimum.reduceat(sym.min(axis=0), [int(m[0]) for m in p.members])
        gap[c, c] = -1.0
    return Lengths(X, big, np.argsort(gap, axis=1, kind="stable"))


# ---------------------------------------------------------------------------------------------
# Candidates for a fixed order, insertion, admissible positions


def best_candidates(p: GtspProblem, L: Lengths, seq: np.ndarray) -> tuple[np.ndarray, float]:
    """Exact candidate choice for the cluster order ``seq`` (k,): (visits (k,), cost).

    A shortest path through the layered graph start -> candidates of seq[0] -> ... -> end:
    ``f`` holds the cheapest partial route ending at each candidate of the current layer.
    """
    X, K = L.X, len(p.nodes)
    mem = [p.members[int(c)] for c in seq]
    f = X[K, mem[0]]
    back = []
    for a, b in zip(mem, mem[1:]):
        tot = f[:, None] + X[np.ix_(a, b)]  # (m_a, m_b)
        arg = tot.argmin(axis=0)
        back.append(arg)
        f = tot[arg, np.arange(len(b))]
    f = f + X[mem[-1], K]
    j = int(f.argmin())
    cost = float(f[j])
    visits = [int(mem[-1][j])]
    for i in range(len(back) - 1, -1, -1):
        j = int(back[i][j])
        visits.append(int(mem[i][j]))
    return np.array(visits[::-1], np.int64), cost


def route_length(L: Lengths, visits: np.ndarray) -> float:
    """Length of the route start -> visits -> end under ``L`` (big for unreachable pairs)."""
    K = len(L.X) - 1
    ext = np.r_[K, visits, K]
    return float(L.X[ext[:-1], ext[1:]].sum())


def _rank(p: GtspProblem) -> np.ndarray:
    """(k,) position of each cluster in ``p.order``, -1 for the free ones."""
    rank = np.full(p.k, -1, np.int64)
    rank[list(p.order)] = np.arange(len(p.order))
    return rank


def admissible_positions(rank: np.ndarray, seq: np.ndarray, c: int) -> np.ndarray:
    """(len(seq) + 1,) bool: where cluster c may be inserted into ``seq`` (before seq[i], or last)
    so that the ordered clusters stay in order."""
    r = rank[c]
    if r < 0 or not len(seq):
        return np.ones(len(seq) + 1, bool)
    ranks = rank[seq]
    before = np.r_[-1, np.maximum.accumulate(ranks)]  # highest rank among seq[:i]
    hi = np.where(ranks < 0, len(rank), ranks)
    after = np.r_[np.minimum.accumulate(hi[::-1])[::-1], len(rank)]  # lowest rank among seq[i:]
    return (before < r) & (r < after)


def cheapest_insertion(
    p: GtspProblem, L: Lengths, rank: np.ndarray, seq: np.ndarray, visits: np.ndarray, c: int,
    noise: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Insert cluster c at its cheapest admissible position with its cheapest candidate, the
    other visits held fixed: the new (seq, visits). ``noise`` (len(seq) + 1, m_c) >= 0, when
    given, scales each added length by (1 + noise) to randomise near ties."""
    K = len(p.nodes)
    prev = np.r_[K, visits]  # (n + 1,) tail of each gap
    nxt = np.r_[visits, K]  # (n + 1,) head of each gap
    mem = p.members[c]
    delta = L.X[prev][:, mem] + L.X[mem][:, nxt].T - L.X[prev, nxt][:, None]  # (n + 1, m_c)
    if noise is not None:
        delta = delta + np.abs(delta) * noise
    delta[~admissible_positions(rank, seq, c)] = np.inf
    i, j = np.unravel_index(int(delta.argmin()), delta.shape)
    return np.insert(seq, i, c), np.insert(visits, i, mem[j])


# ---------------------------------------------------------------------------------------------
# Construction, destroy, search


def insertion_route(p: GtspProblem, L: Lengths, rank: np.ndarray, clusters) -> tuple[np.ndarray, np.ndarray]:
    """Cheapest insertion of ``clusters`` (in that order) into the empty route: (seq, visits)."""
    seq, visits = np.zeros(0, np.int64), np.zeros(0, np.int64)
    for c in clusters:
        seq, visits = cheapest_insertion(p, L, rank, seq, visits, int(c))
    return seq, visits


def _destroy(rng: np.random.Generator, L: Lengths, seq: np.ndarray, q: int) -> np.ndarray:
    """q distinct clusters of ``seq`` to remove, by a random one of the three moves."""
    k = len(seq)
    move = rng.integers(3)
    if move == 0:
        return rng.choice(seq, size=q, replace=False)
    if move == 1:
        i = int(rng.integers(k - q + 1))
        return seq[i : i + q].copy()
    return L.near[int(rng.choice(seq))][:q].copy()


@dataclass
class Search:
    """State of one search: the current and the best route (cluster order, visits, length)."""

    seq: np.ndarray
    visits: np.ndarray
    cost: float
    best_seq: np.ndarray
    best_visits: np.ndarray
    best_cost: float
    iterations: int = 0


def start_search(p: GtspProblem, L: Lengths, rank: np.ndarray) -> Search:
    """The better of the greedy baseline and cheapest insertion, candidates re-selected."""
    starts = []
    try:
        g = solve_greedy(p)
        starts.append(p.cluster_of[np.asarray(g.visits, np.int64)])
    except SolverError:
        pass
    first = [int(c) for c in p.order] + [c for c in range(p.k) if rank[c] < 0]
    starts.append(insertion_route(p, L, rank, first)[0])
    best = min((best_candidates(p, L, s) + (s,) for s in starts), key=lambda t: t[1])
    visits, cost, seq = best
    return Search(seq, visits, cost, seq.copy(), visits.copy(), cost)


def lns_steps(
    p: GtspProblem, L: Lengths, rank: np.ndarray, s: Search, n: int, total: int, rng: np.random.Generator,
    max_remove: int, accept: float, deadline: float | None, noise_level: float = 0.2,
) -> Search:
    """Run ``n`` more iterations of the search (of ``total`` in the schedule); updates ``s``."""
    k = p.k
    if k < 2:  # one cluster: the candidate choice is already exact
        s.iterations += n
        return s
    for _ in range(n):
        if deadline is not None and time.perf_counter() > deadline:
            break
        q = int(rng.integers(1, min(max_remove, k) + 1))
        gone = _destroy(rng, L, s.seq, q)
        keep = ~np.isin(s.seq, gone)
        seq, visits = s.seq[keep], s.visits[keep]
        noisy = rng.random() < 0.5
        for c in rng.permutation(gone):
            m = len(p.members[int(c)])
            noise = noise_level * rng.random((len(seq) + 1, m)) if noisy else None
            seq, visits = cheapest_insertion(p, L, rank, seq, visits, int(c), noise)
        visits, cost = best_candidates(p, L, seq)
        threshold = accept * max(0.0, 1.0 - s.iterations / max(total, 1))
        s.iterations += 1
        if cost < s.best_cost * (1.0 + threshold) or cost < s.cost:
            s.seq, s.visits, s.cost = seq, visits, cost
        if cost < s.best_cost - 1e-12 * max(1.0, abs(s.best_cost)):
            s.best_seq, s.best_visits, s.best_cost = seq, visits, cost
    return s


def _gap(cost: float, bound: float) -> float:
    if not np.isfinite(bound):
        return np.inf
    return max(0.0, (cost - bound) / cost) if cost > 0 else 0.0


def solve_lns(
    p: GtspProblem, time_limit_s: float | None = None, seed: int = 0, iterations: int | None = None,
    max_remove: int | None = None, accept: float = 0.02, gap_tol: float = 1e-6, bound: bool = True,
) -> Tour:
    """Large neighbourhood search (module docstring) with the lower bound of :mod:`vlmplan.route.bound`.

    Schedule: a quarter of the ``iterations`` (default 100 k; stopped at a quarter of the time
    limit), then the bound towards the best route so far (given 2/3 of the time left), then the
    other iterations while the gap is above ``gap_tol``. ``max_remove`` defaults to max(min(k, 6), k // 4) clusters; ``time_limit_s`` to
    ``LNS_TIME_LIMIT_S`` (the bound included). The Tour's gap is (cost - bound) / cost, and the
    route is optimal only when that gap is at most ``gap_tol``; without ``bound`` the gap is inf.

    Raises :class:`InfeasibleRoute` when the bound proves that no route exists, and
    :class:`SolverError` when the search found none that avoids the unreachable pairs.
    """
    t0 = time.perf_counter()
    limit = LNS_TIME_LIMIT_S if time_limit_s is None else float(time_limit_s)
    deadline = t0 + limit
    L, rank, rng = lengths(p), _rank(p), np.random.default_rng(seed)
    total = 100 * p.k if iterations is None else int(iterations)
    max_remove = max(min(p.k, 6), p.k // 4) if max_remove is None else int(max_remove)
    s = start_search(p, L, rank)
    step = lambda n, until: lns_steps(p, L, rank, s, n, total, rng, max_remove, accept, until)  # noqa: E731
    s = step(total // 4, t0 + limit / 4) if bound else step(total, deadline)
    lb = -np.inf
    if bound:
        found = s.best_cost < L.big
        b = lower_bound(p, s.best_cost if found else 0.0, iterations=None if found else 1,
                        time_limit_s=max(2 / 3 * (deadline - time.perf_counter()), 0.0))
        if b.value == np.inf:
            raise no_route_error(p, "lns")
        lb = b.value
        if b.visits is not None and route_length(L, np.array(b.visits)) < s.best_cost:
            s.best_visits = np.array(b.visits, np.int64)
            s.best_seq, s.best_cost = p.cluster_of[s.best_visits], route_length(L, s.best_visits)
        while s.iterations < total and _gap(s.best_cost, lb) > gap_tol and time.perf_counter() < deadline:
            s = step(min(100, total - s.iterations), deadline)
    if s.best_cost >= L.big:
        raise SolverError("lns: found no route that avoids the unreachable (inf) pairs; "
                          "method='dp' or 'dfj' decides whether one exists")
    gap = _gap(s.best_cost, lb)
    return Tour(tuple(int(v) for v in s.best_visits), s.best_cost, gap <= gap_tol, gap)
