"""Stage II-a combinatorial solvers: subset dynamic programming, brute force and the baselines.

Exact (they agree on the optimum with the MIPs of :mod:`vlmplan.route.mip`):

``"dp"``    dynamic programming over (set of visited clusters, last visit), vectorised over
            candidates, over the (r + 1) 2^(k - r) cluster sets an order-keeping route can visit
            first: O((r + 1) 2^(k - r) k K m) for k clusters, r of them ordered, K visits, m
            candidates per cluster.
``"brute"`` enumeration of every admissible cluster permutation and candidate choice (tests).

Baselines: ``"random"`` (paper's PRM+VLM baseline: a random admissible cluster order and a random
candidate for each, seeded) and ``"greedy"`` (LM-Nav-like nearest next POI).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from ..errors import SolverError
from .problem import GtspProblem, Tour, no_route_error

DP_MAX_TABLE = 50_000_000
"""Largest dp table (:func:`dp_masks` x K entries, float64 cost plus int32 parent: 12 bytes each). Read at call
time by :func:`dp_fits`, which both :func:`solve_dp` and ``method="auto"`` ask, so setting it here
moves both."""
BRUTE_MAX_CLUSTERS = 8
"""Most clusters :func:`solve_brute` enumerates."""

# ---------------------------------------------------------------------------------------------
# Dynamic programming and enumeration


def dp_masks(p: GtspProblem) -> int:
    """Number of cluster sets the dp tabulates: those whose ordered clusters are a prefix of
    ``p.order`` (no order-keeping partial route visits any other set), (r + 1) 2^(k - r) for r
    ordered clusters, against 2^k without the order."""
    r = len(p.order)
    return (r + 1) << (p.k - r)


def dp_fits(p: GtspProblem, max_table: int | None = None) -> bool:
    """Whether the dp table of ``p`` (:func:`dp_masks` x K entries) fits ``max_table`` (default
    ``DP_MAX_TABLE``)."""
    return dp_masks(p) * len(p.nodes) <= (DP_MAX_TABLE if max_table is None else max_table)


def _admissible_masks(p: GtspProblem) -> np.ndarray:
    """(dp_masks(p),) int64, sorted: every free-cluster subset joined with every prefix of the order."""
    ordered = set(p.order)
    subsets = np.zeros(1, np.int64)
    for c in (c for c in range(p.k) if c not in ordered):
        subsets = np.concatenate([subsets, subsets | (1 << c)])
    prefixes = np.cumsum([0] + [1 << c for c in p.order], dtype=np.int64)  # (r + 1,)
    return np.sort((prefixes[:, None] | subsets[None, :]).ravel())


def _popcount(masks: np.ndarray) -> np.ndarray:
    """(n,) int, set bits of each int64 mask (np.bitwise_count needs numpy >= 2)."""
    return np.unpackbits(masks.astype(np.int64).view(np.uint8)).reshape(len(masks), 64).sum(axis=1)


def solve_dp(
    p: GtspProblem, time_limit_s: float | None = None, seed: int = 0, chunk: int = 1 << 22,
    max_table: int | None = None,
) -> Tour:
    """Exact DP over (visited-cluster mask, last visit); ``chunk`` bounds the temporary array size.

    cost[mask, v] is the shortest admissible partial route that visits exactly the clusters in
    ``mask`` and ends at visit v (v's cluster in ``mask``). Cluster c may be appended when all
    clusters ordered before it are in ``mask``, so only the masks whose ordered clusters form a
    prefix of the order are ever reached; the table holds those alone (rows in sorted mask
    order, found by binary search). Masks are processed by popcount layers; within a layer,
    appending cluster c is one vectorised min over (masks, last visit, candidate of c).
    ``max_table`` (default ``DP_MAX_TABLE``) is the largest table it builds.
    """
    k, K = p.k, len(p.nodes)
    if not dp_fits(p, max_table):
        raise SolverError(f"dp: {k} clusters ({len(p.order)} ordered) x {K} visits needs a "
                          f"{dp_masks(p)} x {K} table; use method='lns' or 'dfj'")
    masks = _admissible_masks(p)
    full = (1 << k) - 1
    cost = np.full((len(masks), K), np.inf)
    parent = np.full((len(masks), K), -1, dtype=np.int32)
    for c in range(k):
        if p.prereq[c] == 0:
            cost[np.searchsorted(masks, 1 << c), p.members[c]] = p.d_start[p.members[c]]
    popcount = _popcount(masks)
    for layer in range(1, k):
        rows = np.nonzero(popcount == layer)[0]
        layer_masks = masks[rows]
        for c in range(k):
            pre, bit = p.prereq[c], 1 << c
            sel = ((layer_masks & bit) == 0) & ((layer_masks & pre) == pre)
            src, dst = rows[sel], np.searchsorted(masks, layer_masks[sel] | bit)
            mem = p.members[c]
            step = max(1, chunk // max(1, K * len(mem)))
            for i in range(0, len(src), step):
                tot = cost[src[i : i + step]][:, :, None] + p.D[:, mem][None]  # (masks, K, m_c)
                best = tot.argmin(axis=1)
                cost[np.ix_(dst[i : i + step], mem)] = np.take_along_axis(tot, best[:, None, :], axis=1)[:, 0]
                parent[np.ix_(dst[i : i + step], mem)] = best
    last = cost[-1] + p.d_end  # the full mask sorts last
    v = int(last.argmin())
    if not np.isfinite(last[v]):
        raise no_route_error(p, "dp")
    visits, mask = [v], full
    while (u := parent[np.searchsorted(masks, mask), v]) >= 0:
        mask, v = mask ^ (1 << int(p.cluster_of[v])), int(u)
        visits.append(v)
    return Tour(tuple(reversed(visits)), float(last.min()), True, 0.0)


def _admissible(perm: tuple[int, ...], order: tuple[int, ...]) -> bool:
    pos = {c: i for i, c in enumerate(perm)}
    return all(pos[a] < pos[b] for a, b in zip(order, order[1:]))


def solve_brute(p: GtspProblem, time_limit_s: float | None = None, seed: int = 0) -> Tour:
    """Enumerate every admissible cluster permutation and every candidate choice (small k only)."""
    k = p.k
    if k > BRUTE_MAX_CLUSTERS:
        raise SolverError(f"brute: {k} clusters is too many for enumeration (at most {BRUTE_MAX_CLUSTERS})")
    choices = np.array(list(itertools.product(*p.members)), dtype=np.int64).reshape(-1, k)  # (P, k)
    best, best_seq = np.inf, ()
    for perm in itertools.permutations(range(k)):
        if not _admissible(perm, p.order):
            continue
        seq = choices[:, perm]
        c = p.d_start[seq[:, 0]] + p.D[seq[:, :-1], seq[:, 1:]].sum(axis=1) + p.d_end[seq[:, -1]]
        i = int(c.argmin())
        if c[i] < best:
            best, best_seq = float(c[i]), tuple(int(v) for v in seq[i])
    if not np.isfinite(best):
        raise no_route_error(p, "brute")
    return Tour(best_seq, best, True, 0.0)


# ---------------------------------------------------------------------------------------------
# Baselines


def _allowed(p: GtspProblem, mask: int) -> list[int]:
    """Clusters that may come next after visiting the clusters in ``mask``."""
    return [c for c in range(p.k) if not mask >> c & 1 and p.prereq[c] & mask == p.prereq[c]]


def _tour_cost(p: GtspProblem, visits: Sequence[int]) -> float:
    v = np.asarray(visits, np.int64)
    return float(p.d_start[v[0]] + p.D[v[:-1], v[1:]].sum() + p.d_end[v[-1]])


def _greedy_from(p: GtspProblem, first: int | None) -> list[int] | None:
    """Nearest next admissible candidate from ``first`` (or from the start); None when stuck."""
    visits = [] if first is None else [first]
    mask = 0 if first is None else 1 << int(p.cluster_of[first])
    while len(visits) < p.k:
        cand = np.concatenate([p.members[c] for c in _allowed(p, mask)])
        d = p.D[visits[-1], cand] if visits else p.d_start[cand]
        if not np.isfinite(d).any():
            return None
        v = int(cand[np.argmin(d)])
        visits.append(v)
        mask |= 1 << int(p.cluster_of[v])
    return visits if np.isfinite(_tour_cost(p, visits)) else None


def solve_greedy(p: GtspProblem, time_limit_s: float | None = None, seed: int = 0) -> Tour:
    """Nearest-next-POI baseline (LM-Nav-like). Without a fixed start every admissible first
    candidate is tried and the cheapest route kept."""
    firsts: list[int | None] = [None]
    if p.start is None:
        firsts = [int(v) for c in _allowed(p, 0) for v in p.members[c]]
    runs = [r for r in (_greedy_from(p, f) for f in firsts) if r is not None]
    if not runs:
        raise SolverError("greedy: every nearest-next route hits an unreachable (inf) pair; try an exact method")
    best = min(runs, key=lambda r: _tour_cost(p, r))
    return Tour(tuple(best), _tour_cost(p, best), False, np.inf)


def solve_random(p: GtspProblem, time_limit_s: float | None = None, seed: int = 0, tries: int = 200) -> Tour:
    """Random admissible cluster order with a random candidate each (paper's PRM+VLM baseline).

    Redrawn (up to ``tries`` times) only while the route crosses an unreachable pair."""
    rng = np.random.default_rng(seed)
    for _ in range(tries):
        visits, mask = [], 0
        while len(visits) < p.k:
            c = int(rng.choice(_allowed(p, mask)))
            visits.append(int(rng.choice(p.members[c])))
            mask |= 1 << c
        cost = _tour_cost(p, visits)
        if np.isfinite(cost):
            return Tour(tuple(visits), cost, False, np.inf)
    raise SolverError(f"random: {tries} random routes all hit an unreachable (inf) pair; try an exact method")

