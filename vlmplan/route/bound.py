"""Stage II-a lower bound: a Lagrangian path relaxation, so a heuristic route's gap is proven.

The relaxation. Call a *walk* any sequence of k visits v_1..v_k, from the start to the end, in
which (a) no cluster appears twice among three consecutive visits (so two consecutive visits
are of different clusters, and no c -> c' -> c) and (b) the visits of ordered clusters are, in
the walk's order, exactly one visit of each of o_0, o_1, ..., o_{r-1} (the order ``p.order``).
The walk may visit a free cluster twice and skip another. For penalties lam_c on the free
clusters F,

    Phi(lam) = min over walks W of [ len(W) - sum_{t: v_t free} lam_{cluster(v_t)} ] + sum_{c in F} lam_c.

Claim: Phi(lam) <= the optimum, for every lam. Proof: every route (one visit per cluster,
order kept) is a walk, since it repeats no cluster at all, and in it each free cluster appears
exactly once, so its two penalty sums cancel and its bracket plus sum lam equals its length; the
minimum over all walks is at most that of the optimal route. (A distance of inf only removes
walks and routes alike; no walk at all means no route.)

Phi(lam) is a dynamic program over (visits so far t, ordered clusters so far j, last visit):
layer t + 1 appends a free visit (j stays) or a visit of o_j (j + 1). Rule (a) is the 2-cycle
elimination of state-space relaxations: each state keeps its cheapest value, the cluster of
that value's predecessor, and the cheapest value with a predecessor in another cluster, which
a successor in that same cluster uses. Every cluster is padded to M candidate slots
(:class:`Slots`) so that a layer is one vectorised min-plus product, O(k r K |V_F|) in all for r
ordered clusters, K visits and |V_F| free visits. The order is enforced exactly; the free
clusters' "once each" is only priced, by lam. The bound is max Phi(lam) over subgradient steps
lam += step (1 - count_c) with the Polyak step step = alpha (upper - Phi) / ||g||^2 towards a
known route length ``upper`` (alpha from 1, halved after 4 steps without progress, stopping
below 1e-3); every
Phi(lam) evaluated is itself a valid bound, so stopping early (``time_limit_s``,
``iterations``) only weakens it. A walk with every free cluster counted once is a route: then
the bound is its length and that route is optimal (``method="exact"``).

How strong. On ``bench_instance(30, 20)`` it proves the lns route within 0.15% after 40 steps
(about 4 s here); the relaxation's own limit is instance-dependent, e.g. 2.9% on
``bench_instance(30, 20, seed=2)`` and 2.5% on ``bench_instance(30, 10)``, where the walks
still bounce between free clusters near the ordered chain (c -> a -> b -> c); eliminating longer
cycles (ng-routes) would close more at a larger state.

Why not the LP relaxation of the DFJ model of :mod:`vlmplan.route.mip`: on these instances it
is weak, because the fractional solution splits a cluster's unit between candidates and routes
each share along different neighbours (measured on ``bench_instance(12, 20)``, optimum 216.7:
the LP with the cluster cuts of ``mip._lp_cuts`` gives 128.6 in 0.5 s; with visit-level subtour
cuts x(out of S) >= z(S n V_i) added as well, 191.1 after 68 rounds and 40 s; this relaxation
proves the optimum, 216.7, in 0.1 s).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .problem import GtspProblem

BOUND_ITERATIONS = 200
"""Most subgradient steps of :func:`lower_bound`."""

# ---------------------------------------------------------------------------------------------
# The relaxed walk problem


@dataclass(frozen=True)
class Bound:
    """A lower bound on the optimal route length, and how it was found."""

    value: float
    """Lower bound on the optimum (same units as ``dist``); -inf when none was computed."""
    method: str
    """How: ``"lagrangian path relaxation"`` (this module), or ``"exact"`` when a walk of the
    relaxation was itself a route (then ``value`` is the optimum)."""
    iterations: int
    """Subgradient steps taken."""
    seconds: float
    visits: tuple[int, ...] | None = None
    """With ``method="exact"``: the route (visit indices) whose length is ``value``."""


@dataclass(frozen=True)
class Slots:
    """The walk DP's layout of ``p``: every cluster padded to M candidate slots, the free
    clusters first (positions 0..n_free-1), then the ordered ones in order (o_j at n_free + j).
    A padding slot is a visit no walk can use (inf lengths)."""

    M: int
    n_free: int
    clusters: np.ndarray
    """(k,) the cluster at each position."""
    visit: np.ndarray
    """(k M,) visit index of each slot, -1 for padding."""
    X: np.ndarray
    """(k M, k M) slot-to-slot lengths: inf for padding and between two slots of one cluster."""
    first: np.ndarray
    """(k M,) start -> slot lengths (inf for padding)."""
    last: np.ndarray
    """(k M,) slot -> end lengths (inf for padding)."""
    X_from_ordered: np.ndarray
    """(r + 1, M, n_free M): [j] holds the lengths from the slots of o_{j-1} to the free slots,
    [0] is all inf (a prefix without ordered visits has no such slots)."""


def slots(p: GtspProblem) -> Slots:
    """The :class:`Slots` of ``p``."""
    ordered = set(p.order)
    clusters = np.array([c for c in range(p.k) if c not in ordered] + list(p.order), np.int64)
    M = max(len(m) for m in p.members)
    visit = np.full((p.k, M), -1, np.int64)
    for i, c in enumerate(clusters):
        visit[i, : len(p.members[c])] = p.members[c]
    visit = visit.ravel()
    real = visit >= 0
    v = np.where(real, visit, 0)
    pos = np.repeat(np.arange(p.k), M)
    X = np.where(real[:, None] & real[None, :] & (pos[:, None] != pos[None, :]), p.D[np.ix_(v, v)], np.inf)
    first = np.where(real, p.d_start[v], np.inf)
    last = np.where(real, p.d_end[v], np.inf)
    FM = (p.k - len(p.order)) * M
    X_from_ordered = np.concatenate([np.full((1, M, FM), np.inf), X[FM:, :FM].reshape(len(p.order), M, FM)])
    return Slots(M, p.k - len(p.order), clusters, visit, X, first, last, X_from_ordered)


def _best_two(cm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Over axis 1 of ``cm`` (n, c, w): the least value, its index, the least at another index."""
    a = cm.argmin(axis=1)
    v1 = np.take_along_axis(cm, a[:, None], axis=1)[:, 0]
    rest = cm.copy()
    np.put_along_axis(rest, a[:, None], np.inf, axis=1)
    return v1, a, rest.min(axis=1)


@dataclass
class Layer:
    """Walk prefixes of one length, per (ordered clusters so far j, last slot): the cheapest
    value ``b1``, the position of its predecessor's cluster ``p1`` (-1: the start) and the
    cheapest value whose predecessor is in another cluster ``b2`` (what a successor in
    cluster p1 must use: no cluster twice within three consecutive visits)."""

    b1: np.ndarray
    """(r + 1, k M)"""
    b2: np.ndarray
    p1: np.ndarray


def _empty(r: int, n: int) -> Layer:
    return Layer(np.full((r + 1, n), np.inf), np.full((r + 1, n), np.inf), np.full((r + 1, n), -1, np.int64))


def best_walk(p: GtspProblem, S: Slots, lam_pos: np.ndarray) -> tuple[float, np.ndarray]:
    """min over walks of len(W) - sum over its free visits of ``lam_pos`` (by cluster position)
    (n_free,): (value, the walk's slots (k,)). Walks also never visit one cluster twice within
    three consecutive visits (the 2-cycle elimination of state-space relaxations), which no route
    does either, so the bound of the module docstring still holds.
    """
    k, M, nF, r = p.k, S.M, S.n_free, len(p.order)
    FM = nF * M
    lam_slot = np.r_[np.repeat(lam_pos, M), np.zeros(r * M)]  # (k M,)
    lay = _empty(r, k * M)
    lay.b1[0, :FM] = S.first[:FM] - lam_slot[:FM]
    if r:
        lay.b1[1, FM : FM + M] = S.first[FM : FM + M]
    layers = [lay]
    for t in range(1, k):
        prev, nxt = layers[-1], _empty(r, k * M)
        rows = np.arange(max(0, t - nF), min(t, r) + 1)
        if nF:
            _to_free(S, prev, nxt, rows, lam_slot)
        _to_ordered(S, prev, nxt, rows[rows < r])
        layers.append(nxt)
    end = layers[-1].b1[r] + S.last
    v = int(end.argmin())
    if not np.isfinite(end[v]):
        return float(end[v]), np.zeros(0, np.int64)
    return float(end[v]), _walk_back(S, layers, lam_slot, v, r)


def _sources(S: Slots, lay: Layer, rows: np.ndarray, which: str) -> np.ndarray:
    """(n, n_free M + M) values of the slots a walk with j = rows ordered clusters can end at:
    the free slots, then the slots of o_{j-1} (inf for j = 0)."""
    FM, M = S.n_free * S.M, S.M
    a = getattr(lay, which)
    own = np.full((len(rows), M), np.inf if which != "p1" else -1, a.dtype)
    has = rows > 0
    if has.any():
        base = FM + (rows[has] - 1) * M
        own[has] = a[rows[has][:, None], base[:, None] + np.arange(M)]
    return np.concatenate([a[rows, :FM], own], axis=1)


def _to_free(S: Slots, prev: Layer, nxt: Layer, rows: np.ndarray, lam_slot: np.ndarray) -> None:
    """Append a free visit to every prefix in ``rows`` (j unchanged).

    Axes: n rows, g source groups (the free cluster positions, then o_{j-1}), M source slots,
    nF target clusters, M target slots. A source's value depends on the target cluster only
    through the 2-cycle rule: b2 where its best prefix came from that cluster, else b1.
    """
    nF, M = S.n_free, S.M
    FM = nF * M
    b1, b2, p1 = (_sources(S, prev, rows, w).reshape(len(rows), nF + 1, M) for w in ("b1", "b2", "p1"))
    n = len(rows)
    clash = p1[..., None] == np.arange(nF)  # (n, g, M, nF)
    src = np.where(clash, b2[..., None], b1[..., None])  # (n, g, M, nF)
    tot = np.empty((n, nF + 1, M, nF, M))
    np.add(src[:, :nF, :, :, None], S.X[:FM, :FM].reshape(1, nF, M, nF, M), out=tot[:, :nF])
    np.add(src[:, nF:, :, :, None], S.X_from_ordered[rows].reshape(n, 1, M, nF, M), out=tot[:, nF:])
    cm = tot.min(axis=2).reshape(n, nF + 1, FM)  # (n, g, target slot): best per source group
    v1, a, v2 = _best_two(cm)
    pred = np.where(a < nF, a, nF + rows[:, None] - 1)  # position of the predecessor's cluster
    nxt.b1[rows, :FM] = v1 - lam_slot[:FM]
    nxt.b2[rows, :FM] = v2 - lam_slot[:FM]
    nxt.p1[rows, :FM] = np.where(np.isfinite(v1), pred, -1)


def _to_ordered(S: Slots, prev: Layer, nxt: Layer, rows: np.ndarray) -> None:
    """Append a visit of o_j to every prefix with j = rows ordered clusters (j becomes j + 1)."""
    if not len(rows):
        return
    nF, M = S.n_free, S.M
    FM = nF * M
    b1 = _sources(S, prev, rows, "b1")  # (n, FM + M); o_j is never a predecessor's cluster here
    own = np.maximum(rows - 1, 0)
    tgt = FM + rows[:, None] * M + np.arange(M)  # (n, M) slots of o_j
    src_own = FM + own[:, None] * M + np.arange(M)  # (n, M) slots of o_{j-1}
    X_free = S.X[:FM][:, tgt].transpose(1, 0, 2)  # (n, FM, M)
    X_own = S.X[src_own[:, :, None], tgt[:, None, :]]  # (n, M, M)
    tot = np.concatenate([b1[:, :FM, None] + X_free, b1[:, FM:, None] + X_own], axis=1)  # (n, FM + M, M)
    cm = tot.reshape(len(rows), nF + 1, M, M).min(axis=2)
    v1, a, v2 = _best_two(cm)
    pred = np.where(a < nF, a, nF + own[:, None])
    pred = np.where(np.isfinite(v1), pred, -1)
    nxt.b1[rows[:, None] + 1, tgt] = v1
    nxt.b2[rows[:, None] + 1, tgt] = v2
    nxt.p1[rows[:, None] + 1, tgt] = pred


def _walk_back(S: Slots, layers: list, lam_slot: np.ndarray, v: int, j: int) -> np.ndarray:
    """The walk (slots) whose last slot is v with j ordered clusters, read back from ``layers``."""
    M, nF = S.M, S.n_free
    pos = np.repeat(np.arange(len(S.clusters)), M)
    walk, forbid = [v], -2
    for t in range(len(layers) - 1, 0, -1):
        lay = layers[t - 1]
        j -= int(pos[v] >= nF)
        vals = np.where(lay.p1[j] == pos[v], lay.b2[j], lay.b1[j]) + S.X[:, v] - lam_slot[v]
        vals[pos == forbid] = np.inf
        forbid, v = pos[v], int(vals.argmin())
        walk.append(v)
    return np.array(walk[::-1], np.int64)


# ---------------------------------------------------------------------------------------------
# Subgradient ascent


def lower_bound(
    p: GtspProblem, upper: float, time_limit_s: float | None = None, iterations: int | None = None,
    tol: float = 1e-9,
) -> Bound:
    """max Phi(lam) (module docstring) by subgradient ascent towards the route length ``upper``.

    Stops after ``iterations`` (default ``BOUND_ITERATIONS``) steps, at ``time_limit_s``, once the
    bound is within ``tol`` (relative) of ``upper``, or when the step has shrunk to nothing.
    """
    t0 = time.perf_counter()
    method = "lagrangian path relaxation"
    if p.k == 0:
        return Bound(-np.inf, method, 0, 0.0)
    S = slots(p)
    lam = np.zeros(S.n_free)  # by free cluster position
    best, alpha, stall, it = -np.inf, 1.0, 0, 0
    n = BOUND_ITERATIONS if iterations is None else int(iterations)
    while it < n:
        value, walk = best_walk(p, S, lam)
        it += 1
        if not np.isfinite(value):  # no walk at all: no route either
            return Bound(np.inf, method, it, time.perf_counter() - t0)
        phi = value + float(lam.sum())
        sub = 1.0 - np.bincount(walk // S.M, minlength=p.k)[: S.n_free]
        if phi > best:
            best, stall = phi, 0
        else:
            stall += 1
            if stall >= 4:
                alpha, stall = alpha / 2, 0
        if not sub.any():  # the walk is a route: the relaxation is exact here
            return Bound(phi, "exact", it, time.perf_counter() - t0, tuple(int(v) for v in S.visit[walk]))
        if upper - best <= tol * max(abs(upper), 1.0) or alpha < 1e-3:
            break
        if time_limit_s is not None and time.perf_counter() - t0 >= time_limit_s:
            break
        lam += alpha * max(upper - phi, 1e-9 * max(abs(upper), 1.0)) / float(sub @ sub) * sub
    return Bound(best, method, it, time.perf_counter() - t0)
