"""The Stage II-a front end: :func:`solve_gtsp`, :class:`RouteSolution`, :func:`verify_solution`
and :func:`route_cost`, and the choice of a solver for ``method="auto"``.

The problem and the methods are stated in :mod:`vlmplan.route`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Literal, get_args

import numpy as np

from ..errors import InfeasibleRoute, SolverError
from .lns import solve_lns
from .mip import solve_dfj, solve_mtz
from .problem import GtspProblem, Tour, gtsp_problem
from .search import dp_fits, solve_brute, solve_dp, solve_greedy, solve_random

Method = Literal["auto", "mtz", "dfj", "dp", "lns", "brute", "random", "greedy"]
METHODS: tuple[str, ...] = get_args(Method)
DP_MAX_CLUSTERS = 14
"""``"auto"`` uses dp up to this many clusters (and while its table fits
:data:`vlmplan.route.search.DP_MAX_TABLE`), lns with its lower bound beyond."""
BOUND_SOURCES = {"lns": "Lagrangian path relaxation", "mtz": "HiGHS dual bound", "dfj": "HiGHS dual bound"}
"""Where the lower bound behind a method's ``gap`` comes from (methods without one: no bound)."""

# ---------------------------------------------------------------------------------------------
# Solution type


@dataclass(frozen=True)
class RouteSolution:
    """A route through one candidate of every cluster."""

    sequence: tuple[int, ...]
    """Node indices into ``dist`` in visiting order: start (if fixed), one candidate per cluster, end."""
    chosen: tuple[int, ...]
    """``chosen[i]`` is the node that serves cluster i."""
    cluster_order: tuple[int, ...]
    """The order in which the clusters are visited (a permutation of range(k))."""
    cost: float
    """Sum of ``dist`` along ``sequence`` (same units as ``dist``), recomputed from ``dist``."""
    optimal: bool
    """True when the solver proved the route optimal."""
    gap: float
    """Relative gap (cost - lower bound) / cost; 0 for a proven optimum, inf when no bound is known."""
    seconds: float
    """Wall-clock solve time in seconds (validation excluded)."""
    method: str
    """The method that produced the route (``"auto"`` is resolved to the one it used)."""



def route_cost(sequence: Sequence[int], dist: np.ndarray) -> float:
    """Sum of ``dist[a, b]`` over consecutive nodes of ``sequence``; a repeated node costs 0."""
    seq = np.asarray(sequence, dtype=np.int64)
    if len(seq) < 2:
        return 0.0
    a, b = seq[:-1], seq[1:]
    return float(np.where(a == b, 0.0, np.asarray(dist, float)[a, b]).sum())



# ---------------------------------------------------------------------------------------------
# Front end

_SOLVERS: dict[str, Callable[..., Tour]] = {
    "mtz": solve_mtz, "dfj": solve_dfj, "dp": solve_dp, "lns": solve_lns, "brute": solve_brute,
    "random": solve_random, "greedy": solve_greedy,
}


def _resolve(method: str, p: GtspProblem) -> str:
    if method not in METHODS:
        raise InfeasibleRoute(f"unknown routing method {method!r}; valid: {', '.join(METHODS)}")
    if method != "auto":
        return method
    return "dp" if p.k <= DP_MAX_CLUSTERS and dp_fits(p) else "lns"


def _to_solution(p: GtspProblem, tour: Tour, seconds: float, method: str) -> RouteSolution:
    visits = np.asarray(tour.visits, np.int64)
    chosen = np.full(p.k, -1, np.int64)
    chosen[p.cluster_of[visits]] = p.nodes[visits]
    seq = [p.start] if p.start is not None else []
    seq += [int(x) for x in p.nodes[visits]] + ([p.end] if p.end is not None else [])
    return RouteSolution(
        tuple(seq), tuple(int(c) for c in chosen), tuple(int(c) for c in p.cluster_of[visits]),
        float(tour.objective), tour.optimal, float(tour.gap), seconds, method,
    )


def solve_gtsp(
    dist: np.ndarray,
    clusters: Sequence[Sequence[int]],
    order: Sequence[int] = (),
    start: int | None = None,
    end: int | None = None,
    method: Method = "auto",
    time_limit_s: float | None = None,
    seed: int = 0,
    names: Sequence[str] | None = None,
) -> RouteSolution:
    """Shortest route through one candidate of each cluster, keeping ``order``.

    Args:
        dist: (n, n) float, node-to-node distances (metric closure; inf = unreachable), any units.
        clusters: k sequences of node indices, the candidates of each POI.
        order: cluster indices to visit in this order; the other clusters are free.
        start, end: fixed first / last node (take-off, landing); None leaves that end free.
        method: one of ``METHODS``; ``"auto"`` is dp up to ``DP_MAX_CLUSTERS`` clusters (while its
            table fits), else lns, whose ``optimal`` and ``gap`` then say how close it is proven.
        time_limit_s: wall-clock limit for the MIP methods and lns (ignored by the others; lns
            defaults to :data:`vlmplan.route.lns.LNS_TIME_LIMIT_S`). A MIP that stops at the limit
            returns its incumbent (or the greedy route) with optimal=False.
        seed: HiGHS random seed; the seed of lns and of the ``"random"`` baseline.
        names: optional POI names, used in error messages.

    Raises:
        InfeasibleRoute: invalid input, or no route avoids the unreachable pairs.
        SolverError: a solver failed, or its route failed :func:`verify_solution`.
    """
    if method not in METHODS:
        raise InfeasibleRoute(f"unknown routing method {method!r}; valid: {', '.join(METHODS)}")
    p = gtsp_problem(dist, clusters, order, start, end, names)
    used = _resolve(method, p)
    t0 = time.perf_counter()
    if p.k == 0:
        tour = Tour((), route_cost([x for x in (p.start, p.end) if x is not None], p.dist), True, 0.0)
        if not np.isfinite(tour.objective):
            raise InfeasibleRoute(f"end node {p.end} is unreachable from start node {p.start}")
    else:
        tour = _SOLVERS[used](p, time_limit_s=time_limit_s, seed=seed)
    sol = _to_solution(p, tour, time.perf_counter() - t0, used)
    verify_solution(sol, p.dist, clusters, p.order, p.start, p.end)
    return replace(sol, cost=route_cost(sol.sequence, p.dist))


BASELINES = ("greedy", "random")
"""Methods that make no attempt at the optimum (chosen on purpose, e.g. as evaluation baselines)."""


def route_warning(sol: RouteSolution) -> str | None:
    """One line for a route that a solver aiming at the optimum did not prove optimal, e.g. for
    plan.json's warnings; None for a proven route or a baseline (``BASELINES``)."""
    if sol.optimal or sol.method in BASELINES:
        return None
    source = BOUND_SOURCES.get(sol.method)
    if source is None or not np.isfinite(sol.gap):
        return f"route not proven optimal ({sol.method}, no lower bound)"
    return f"route within {100 * sol.gap:.2f}% of optimal ({sol.method}, bound from the {source})"


def verify_solution(
    sol: RouteSolution,
    dist: np.ndarray,
    clusters: Sequence[Sequence[int]],
    order: Sequence[int] = (),
    start: int | None = None,
    end: int | None = None,
    rtol: float = 1e-6,
) -> None:
    """Check ``sol`` independently of any solver; raise :class:`SolverError` naming the first fault.

    Checks: start/end in place, one visit per cluster by one of its candidates, consistent
    ``chosen`` / ``cluster_order`` / ``sequence``, ``order`` kept, and ``sol.cost`` equal to the
    cost recomputed from ``dist`` within ``rtol`` (relative; absolute near 0).
    """
    k = len(clusters)
    seq = list(sol.sequence)
    if start is not None and (not seq or seq[0] != start):
        raise SolverError(f"{sol.method}: route does not leave from start node {start}: {sol.sequence}")
    if end is not None and (not seq or seq[-1] != end):
        raise SolverError(f"{sol.method}: route does not arrive at end node {end}: {sol.sequence}")
    inner = seq[(start is not None) : len(seq) - (end is not None)]
    if sorted(sol.cluster_order) != list(range(k)) or len(sol.chosen) != k or len(inner) != k:
        raise SolverError(f"{sol.method}: route does not visit each of the {k} clusters exactly once: "
                          f"cluster_order={sol.cluster_order}, sequence={sol.sequence}")
    for c in range(k):
        if sol.chosen[c] not in set(int(v) for v in clusters[c]):
            raise SolverError(f"{sol.method}: node {sol.chosen[c]} chosen for cluster {c} is not one of its candidates")
    if [sol.chosen[c] for c in sol.cluster_order] != inner:
        raise SolverError(f"{sol.method}: sequence {sol.sequence} disagrees with chosen/cluster_order")
    pos = {c: i for i, c in enumerate(sol.cluster_order)}
    for a, b in zip(order, order[1:]):
        if pos[a] > pos[b]:
            raise SolverError(f"{sol.method}: cluster {b} is visited before cluster {a}, breaking order {tuple(order)}")
    cost = route_cost(seq, dist)
    if not np.isfinite(cost) or abs(cost - sol.cost) > rtol * max(abs(cost), 1.0):
        raise SolverError(f"{sol.method}: route costs {cost!r} recomputed from dist, solver reported {sol.cost!r}")
