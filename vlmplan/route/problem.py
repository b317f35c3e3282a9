"""The Stage II-a routing problem in visit form, shared by every solver.

:func:`gtsp_problem` checks the inputs of :func:`vlmplan.route.solve_gtsp` and builds a
:class:`GtspProblem` (every (cluster, candidate) pair is its own visit); :class:`Tour` is what a
solver returns and :func:`no_route_error` the error for a problem with no finite route. The problem
itself is stated in :mod:`vlmplan.route`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InfeasibleRoute

# ---------------------------------------------------------------------------------------------
# Problem type


@dataclass(frozen=True)
class GtspProblem:
    """A validated routing problem in visit form (K visits = all (cluster, candidate) pairs)."""

    dist: np.ndarray
    """(n, n) float, node-to-node distances as given."""
    nodes: np.ndarray
    """(K,) int, the roadmap node of each visit; visits are grouped by cluster."""
    cluster_of: np.ndarray
    """(K,) int, the cluster of each visit."""
    members: tuple[np.ndarray, ...]
    """``members[i]``: (m_i,) int, the visit indices of cluster i."""
    D: np.ndarray
    """(K, K) float, visit-to-visit distance (0 between two visits of the same node)."""
    d_start: np.ndarray
    """(K,) float, distance from the start node to each visit (zeros when the start is free)."""
    d_end: np.ndarray
    """(K,) float, distance from each visit to the end node (zeros when the end is free)."""
    order: tuple[int, ...]
    """Cluster indices that must be visited in this order."""
    prereq: tuple[int, ...]
    """``prereq[i]``: bitmask of the clusters that must be visited before cluster i."""
    start: int | None
    end: int | None
    names: tuple[str, ...] | None

    @property
    def k(self) -> int:
        """Number of clusters."""
        return len(self.members)


@dataclass(frozen=True)
class Tour:
    """What a solver returns: visit indices in order, its own objective and its proof status."""

    visits: tuple[int, ...]
    objective: float
    optimal: bool
    gap: float


def _label(i: int, names: Sequence[str] | None) -> str:
    return f"cluster {i} ({names[i]!r})" if names is not None else f"cluster {i}"



# ---------------------------------------------------------------------------------------------
# Validation


def _node(value: object, n: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InfeasibleRoute(f"{what} must be a node index, got {value!r}")
    if not 0 <= int(value) < n:
        raise InfeasibleRoute(f"{what} is node {int(value)}, but dist has only {n} nodes (0..{n - 1})")
    return int(value)


def _check_dist(dist: object) -> np.ndarray:
    try:
        d = np.asarray(dist, dtype=float)
    except (TypeError, ValueError) as err:
        raise InfeasibleRoute(f"dist must be a numeric (n, n) matrix: {err}") from None
    if d.ndim != 2 or d.shape[0] != d.shape[1]:
        raise InfeasibleRoute(f"dist must be a square (n, n) matrix, got shape {d.shape}")
    return d


def _check_clusters(clusters: Sequence[Sequence[int]], n: int, names) -> list[np.ndarray]:
    out = []
    for i, c in enumerate(clusters):
        arr = np.asarray(c)
        if arr.size == 0:
            raise InfeasibleRoute(f"{_label(i, names)} has no candidate nodes; no route can serve it")
        if arr.ndim != 1 or arr.dtype.kind not in "iu":
            raise InfeasibleRoute(f"{_label(i, names)} must be a list of node indices, got {c!r}")
        bad = arr[(arr < 0) | (arr >= n)]
        if bad.size:
            raise InfeasibleRoute(f"{_label(i, names)} names node {int(bad[0])}, but dist has only {n} nodes")
        _, first = np.unique(arr, return_index=True)
        out.append(arr[np.sort(first)].astype(np.int64))
    return out


def _check_order(order: Sequence[int], k: int) -> tuple[int, ...]:
    out = []
    for c in order:
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)):
            raise InfeasibleRoute(f"order must list cluster indices, got {c!r}")
        if not 0 <= int(c) < k:
            raise InfeasibleRoute(f"order names cluster {int(c)}, but there are only {k} clusters (0..{k - 1})")
        if int(c) in out:
            raise InfeasibleRoute(f"order lists cluster {int(c)} twice: {tuple(int(x) for x in order)}")
        out.append(int(c))
    return tuple(out)


def _check_values(d: np.ndarray, used: np.ndarray) -> None:
    sub = d[np.ix_(used, used)]
    bad = np.argwhere(np.isnan(sub) | (sub < 0))
    if bad.size:
        i, j = used[bad[0, 0]], used[bad[0, 1]]
        raise InfeasibleRoute(
            f"dist[{i}, {j}] = {d[i, j]} is not a distance (need >= 0, or inf for an unreachable pair)"
        )


def gtsp_problem(
    dist: np.ndarray,
    clusters: Sequence[Sequence[int]],
    order: Sequence[int] = (),
    start: int | None = None,
    end: int | None = None,
    names: Sequence[str] | None = None,
) -> GtspProblem:
    """Validate the inputs of :func:`solve_gtsp` and put them in visit form.

    Raises :class:`InfeasibleRoute` with a one-line message for input no route can satisfy.
    """
    d = _check_dist(dist)
    n = d.shape[0]
    if names is not None:
        names = tuple(str(s) for s in names)
        if len(names) != len(clusters):
            raise InfeasibleRoute(f"got {len(names)} names for {len(clusters)} clusters")
    members_nodes = _check_clusters(clusters, n, names)
    order_t = _check_order(order, len(members_nodes))
    start = None if start is None else _node(start, n, "start")
    end = None if end is None else _node(end, n, "end")
    nodes = np.concatenate(members_nodes) if members_nodes else np.zeros(0, np.int64)
    fixed = [x for x in (start, end) if x is not None]
    _check_values(d, np.unique(np.r_[nodes, fixed]).astype(np.int64))
    sizes = [len(c) for c in members_nodes]
    cluster_of = np.repeat(np.arange(len(sizes)), sizes)
    offsets = np.r_[0, np.cumsum(sizes)].astype(np.int64)
    members = tuple(np.arange(offsets[i], offsets[i + 1]) for i in range(len(sizes)))
    D = np.where(nodes[:, None] == nodes[None, :], 0.0, d[np.ix_(nodes, nodes)])
    d_start = np.zeros(len(nodes)) if start is None else np.where(nodes == start, 0.0, d[start, nodes])
    d_end = np.zeros(len(nodes)) if end is None else np.where(nodes == end, 0.0, d[nodes, end])
    prereq = [0] * len(sizes)
    for r, c in enumerate(order_t):
        prereq[c] = sum(1 << o for o in order_t[:r])
    for a in (cluster_of, D, d_start, d_end, *members):
        a.setflags(write=False)
    return GtspProblem(d, nodes, cluster_of, members, D, d_start, d_end, order_t, tuple(prereq), start, end, names)


def no_route_error(p: GtspProblem, method: str) -> InfeasibleRoute:
    """The error for a problem whose every route crosses an unreachable (inf) pair."""
    finite = np.isfinite(p.D) & (p.cluster_of[:, None] != p.cluster_of[None, :])
    isolated = [
        _label(i, p.names)
        for i, mem in enumerate(p.members)
        if p.k > 1 and not (finite[mem].any() or finite[:, mem].any())
    ]
    hint = f"; {', '.join(isolated)} reach(es) no other cluster" if isolated else ""
    return InfeasibleRoute(
        f"{method}: no route visits every cluster{' in the given order' if p.order else ''} "
        f"without crossing an unreachable (inf) pair{hint}"
    )
