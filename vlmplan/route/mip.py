"""Stage II-a mixed-integer solvers on HiGHS: the paper's MTZ model and a DFJ cut loop (paper III-B).

Both solve the problem stated in :mod:`vlmplan.route` (visits, clusters, order, optional fixed
start/end), in the visit form of :class:`vlmplan.route.problem.GtspProblem`:

``"mtz"``   the paper's mixed-integer program on HiGHS. Model nodes are the visits, the fixed
            start/end nodes and one dummy node; binary x[v->v'] per arc, binary z[v] per visit,
            continuous y[v] per non-dummy node, and rows
            (1) sum_{v in V(n_i)} z_v = 1,  (2)/(3) out-degree = in-degree = z_v,
            (4) y_v' - y_v <= -1 for v in V(o_r), v' in V(o_{r+1}),
            (5) y_v' - y_v + N x[v->v'] <= N - 1 on every arc between non-dummy nodes.
            The dummy closes the path into a cycle: without ``start`` it has a zero-cost arc to
            every visit (the path's first node is free), with ``start`` its only out-arc goes to
            the start node; likewise for ``end``. y decreases by >= 1 along the path.
``"dfj"``   the same assignment rows (1)-(3) without y, on arcs pruned of those no order-keeping
            route uses, with every 2-cluster subtour cut. Cluster-level subtour and precedence
            cuts (``_cut``) are separated first on the LP relaxation by max-flow, then on each
            integer solution, re-solving until none is violated. Each cut removes the current
            point and no feasible route, so the loop ends at a proven optimum. (HiGHS has no
            lazy-constraint callback, hence the re-solve loop.)

Deviations from the MIP as printed in the paper, all needed for a correct or an equivalent model:

* (1) is ``= 1`` rather than ``>= 1``. With a metric ``dist`` the two have the same optimum, but on
  a non-metric matrix ``>= 1`` may pay for extra candidate visits, which the returned route (one
  visit per cluster) cannot express, and (4) would then constrain all selected candidates.
* The dummy node has no y and no row (5): a cycle through it could never satisfy (5).
* y lies in [1, N] and the big-M in (5) is N, where N is the number of non-dummy nodes on the path
  (k visits plus the fixed start/end). The paper's y in [1, |V|-1] with M = |V| (V = valid
  nodes) leaves only |V|-1 levels for a path that must hold up to |V| nodes, so it is infeasible,
  e.g. whenever every cluster has a single candidate. Since (1) selects exactly k visits, N is
  also the tight big-M.
* (4) is kept over all candidates, selected or not, as printed; it stays satisfiable because an
  unselected candidate can take the y of its cluster's selected one. It is written for
  consecutive ordered clusters only; the pairs i < j follow by chaining (clusters are non-empty).
* No arcs between two candidates of one cluster (both cannot be selected) or of infinite length.

The HiGHS calls themselves (rows, run, read-back) are in :mod:`vlmplan.route.highs`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import sparse

from ..errors import SolverError
from .highs import Rows, add_rows, solve_highs
from .problem import GtspProblem, Tour, no_route_error
from .search import solve_greedy

# ---------------------------------------------------------------------------------------------
# MIP models (HiGHS)


@dataclass(frozen=True)
class RouteMip:
    """A route MIP in column/row form. Columns: x (one per arc), z (one per visit), then y (mtz)."""

    tails: np.ndarray
    """(a,) int, model node at each arc's tail. Model nodes: visits 0..K-1, start, end, dummy."""
    heads: np.ndarray
    """(a,) int, model node at each arc's head."""
    n_visits: int
    source: int
    """Model node the path leaves from: the start node if fixed, else the dummy."""
    sink: int
    """Model node the path arrives at: the end node if fixed, else the dummy."""
    dummy: int
    cost: np.ndarray
    """(ncol,) float, objective coefficients (arc lengths for x, 0 otherwise)."""
    lower: np.ndarray
    upper: np.ndarray
    integer: np.ndarray
    """(ncol,) bool, integrality of each column."""
    A: sparse.csr_matrix
    """(nrow, ncol) constraint matrix."""
    row_lower: np.ndarray
    row_upper: np.ndarray


def _model_arcs(p: GtspProblem, prune: bool = False):
    """Arcs of the model graph: (tails, heads, lengths, source, sink, dummy).

    With ``prune``, also drop the arcs no order-keeping route uses: from an ordered cluster to
    an earlier ordered one, into the route's first node from an ordered cluster other than the
    first, and out of an ordered cluster other than the last into the route's last node.
    """
    K = len(p.nodes)
    s = K if p.start is not None else None
    e = K + (p.start is not None) if p.end is not None else None
    dummy = K + (s is not None) + (e is not None)
    rank = np.full(p.k, -1)
    rank[list(p.order)] = np.arange(len(p.order))
    r = rank[p.cluster_of]  # (K,) rank of each visit's cluster, -1 when free
    ok = np.isfinite(p.D) & (p.cluster_of[:, None] != p.cluster_of[None, :])
    first = np.isfinite(p.d_start)
    last = np.isfinite(p.d_end)
    if prune:
        ok &= ~((r[:, None] > r[None, :]) & (r[None, :] >= 0))
        first &= r <= 0
        last &= (r < 0) | (r == len(p.order) - 1)
    t, h = np.nonzero(ok)
    vis = np.arange(K)
    src, dst = (s if s is not None else dummy), (e if e is not None else dummy)
    tails = [t, np.full(first.sum(), src), vis[last]]
    heads = [h, vis[first], np.full(last.sum(), dst)]
    lens = [p.D[t, h], p.d_start[first], p.d_end[last]]
    if s is not None:  # the dummy's only out-arc goes to the fixed start
        tails.append([dummy])
        heads.append([s])
        lens.append([0.0])
    if e is not None:  # the dummy's only in-arc comes from the fixed end
        tails.append([e])
        heads.append([dummy])
        lens.append([0.0])
    cat = lambda xs, dt: np.concatenate([np.asarray(x, dt) for x in xs])  # noqa: E731
    return cat(tails, np.int64), cat(heads, np.int64), cat(lens, float), src, dst, dummy


def _assignment(p: GtspProblem, prune: bool) -> tuple[Rows, dict]:
    """Rows (1)-(3) and the degree rows of start/end/dummy, over columns x (arcs) then z (visits)."""
    tails, heads, lens, source, sink, dummy = _model_arcs(p, prune)
    K, a = len(p.nodes), len(tails)
    rows = Rows()
    for mem in p.members:  # (1) one candidate per cluster (paper: >= 1)
        rows.add(a + mem, 1.0, 1.0, 1.0)
    arc, vis = np.arange(a), np.arange(K)
    for end_of in (tails, heads):  # (2) out-degree = z_v, (3) in-degree = z_v
        at_visit = end_of < K
        rows.add_many(np.r_[end_of[at_visit], vis], np.r_[arc[at_visit], a + vis],
                      np.r_[np.ones(at_visit.sum()), -np.ones(K)], 0.0, 0.0, K)
        for node in range(K, dummy + 1):  # fixed nodes and the dummy: degree exactly 1
            rows.add(arc[end_of == node], 1.0, 1.0, 1.0)
    cols = dict(
        tails=tails, heads=heads, n_visits=K, source=source, sink=sink, dummy=dummy, ncol=a + K,
        cost=np.r_[lens, np.zeros(K)], lower=np.zeros(a + K), integer=np.ones(a + K, bool),
    )
    return rows, cols


def _finish(rows: Rows, cols: dict, upper: np.ndarray) -> RouteMip:
    A, lo, hi = rows.matrix(cols.pop("ncol"))
    return RouteMip(**cols, upper=upper, A=A, row_lower=lo, row_upper=hi)


def build_mtz_model(p: GtspProblem) -> RouteMip:
    """The paper's MTZ MIP (with the fixes listed in the module docstring)."""
    rows, cols = _assignment(p, prune=False)
    tails, heads, dummy = cols["tails"], cols["heads"], cols["dummy"]
    K, a = cols["n_visits"], len(tails)
    n_y = dummy  # one y per non-dummy model node
    N = float(p.k + (p.start is not None) + (p.end is not None))  # nodes on the path
    y = a + K + np.arange(n_y)
    for prev, nxt in zip(p.order, p.order[1:]):  # (4) y_v' - y_v <= -1, v in o_r, v' in o_{r+1}
        v, w = np.meshgrid(p.members[prev], p.members[nxt], indexing="ij")
        m = v.size
        r = np.repeat(np.arange(m), 2)
        rows.add_many(r, np.c_[y[w.ravel()], y[v.ravel()]].ravel(), np.tile([1.0, -1.0], m), -np.inf, -1.0, m)
    inner = np.nonzero((tails != dummy) & (heads != dummy))[0]  # (5) MTZ on non-dummy arcs
    m = len(inner)
    r = np.repeat(np.arange(m), 3)
    c = np.c_[y[heads[inner]], y[tails[inner]], inner].ravel()
    rows.add_many(r, c, np.tile([1.0, -1.0, N], m), -np.inf, N - 1.0, m)
    cols = dict(cols, ncol=a + K + n_y, cost=np.r_[cols["cost"], np.zeros(n_y)],
                lower=np.r_[cols["lower"], np.ones(n_y)], integer=np.r_[cols["integer"], np.zeros(n_y, bool)])
    return _finish(rows, cols, upper=np.r_[np.ones(a + K), np.full(n_y, N)])


def build_dfj_model(p: GtspProblem) -> RouteMip:
    """The assignment MIP (rows (1)-(3)) on the pruned arcs, with every 2-cluster subtour cut
    x(a->b) + x(b->a) <= 1; larger subtour and precedence cuts are added lazily."""
    rows, cols = _assignment(p, prune=True)
    tails, heads = cols["tails"], cols["heads"]
    K = cols["n_visits"]
    cl = np.r_[p.cluster_of, -np.ones(cols["dummy"] + 1 - K, np.int64)]
    ct, ch = cl[tails], cl[heads]
    inner = np.nonzero((ct >= 0) & (ch >= 0))[0]
    pair = np.minimum(ct[inner], ch[inner]) * p.k + np.maximum(ct[inner], ch[inner])
    ids, row = np.unique(pair, return_inverse=True)
    rows.add_many(row, inner, np.ones(len(inner)), -np.inf, 1.0, len(ids))
    return _finish(rows, cols, upper=np.ones(len(cols["cost"])))


def _make_highs(model: RouteMip, seed: int):
    """Load ``model`` into a silent HiGHS instance."""
    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("random_seed", int(seed))
    h.setOptionValue("threads", 1)
    h.setOptionValue("mip_rel_gap", 1e-9)
    h.setOptionValue("mip_abs_gap", 1e-9)
    n = len(model.cost)
    idx = np.arange(n, dtype=np.int32)
    h.addVars(n, model.lower.astype(float), model.upper.astype(float))
    h.changeColsCost(n, idx, model.cost.astype(float))
    h.changeColsIntegrality(n, idx, model.integer.astype(np.uint8))
    add_rows(h, model.A, model.row_lower, model.row_upper)
    return h


def _successors(model: RouteMip, x: np.ndarray) -> np.ndarray:
    """(n_model,) successor of each model node under the chosen arcs (-1 when none)."""
    chosen = np.nonzero(x > 0.5)[0]
    succ = np.full(model.dummy + 1, -1)
    t = model.tails[chosen]
    if len(np.unique(t)) != len(t):
        raise SolverError("HiGHS returned a solution that leaves a node twice")
    succ[t] = model.heads[chosen]
    return succ


def _cycles(succ: np.ndarray, dummy: int) -> tuple[list[int], list[list[int]]]:
    """Split the chosen arcs into the cycle through the dummy and the other cycles (subtours)."""
    seen = np.zeros(len(succ), bool)
    cycles = []
    for s in [dummy, *np.nonzero(succ >= 0)[0]]:
        cyc, c = [], int(s)
        while c >= 0 and not seen[c]:
            seen[c] = True
            cyc.append(c)
            c = int(succ[c])
        if cyc and c != cyc[0]:
            raise SolverError("HiGHS returned arcs that do not form cycles")
        if cyc:
            cycles.append(cyc)
    return cycles[0], cycles[1:]


def _path_visits(main: list[int], n_visits: int) -> tuple[int, ...]:
    return tuple(v for v in main if v < n_visits)


def _fallback(p: GtspProblem, bound: float, method: str) -> Tour:
    """After a time-out without a usable incumbent: the greedy route, with its proven gap."""
    try:
        tour = solve_greedy(p)
    except SolverError:
        raise SolverError(f"{method}: time limit reached before any feasible route was found") from None
    gap = (tour.objective - bound) / tour.objective if tour.objective > 0 and np.isfinite(bound) else np.inf
    return replace(tour, gap=max(float(gap), 0.0))


def solve_mtz(p: GtspProblem, time_limit_s: float | None = None, seed: int = 0) -> Tour:
    """Solve the MTZ MIP with HiGHS."""
    model = build_mtz_model(p)
    res = solve_highs(_make_highs(model, seed), len(model.tails), time_limit_s)
    if res.status == "infeasible":
        raise no_route_error(p, "mtz")
    if res.status not in ("optimal", "time_limit"):
        raise SolverError(f"mtz: HiGHS stopped with status {res.status!r}")
    if not len(res.x):
        return _fallback(p, res.bound, "mtz")
    main, subtours = _cycles(_successors(model, res.x), model.dummy)
    if subtours:
        raise SolverError(f"mtz: HiGHS returned a route with {len(subtours)} subtour(s) (status {res.status})")
    optimal = res.status == "optimal"
    return Tour(_path_visits(main, model.n_visits), res.objective, optimal, 0.0 if optimal else res.gap)


def _cut(p: GtspProblem, model: RouteMip, kind: str, clusters: frozenset[int]) -> tuple[np.ndarray, int]:
    """Arc mask and right-hand side of one cut ``sum(x[mask]) <= |clusters| - 1``.

    ``"subtour"``: arcs between visits of the clusters (a route visits each cluster once, so its
    visits of a cluster set C form paths: at most |C|-1 arcs). ``"prefix"``: those plus the arcs
    from the source; with |S| of them every visit of S has its predecessor in S or at the source,
    so S would be the route's first |S| clusters. ``"suffix"``: arcs between visits of T plus
    those into the sink; |T| of them would make T the route's last |T| clusters.
    """
    mark = np.zeros(model.dummy + 1, bool)
    mark[: model.n_visits] = np.isin(p.cluster_of, list(clusters))
    tails, heads = mark[model.tails], mark[model.heads]
    if kind == "prefix":
        tails = tails | (model.tails == model.source)
    if kind == "suffix":
        heads = heads | (model.heads == model.sink)
    return tails & heads, len(clusters) - 1


def _dfj_cuts(p: GtspProblem, model: RouteMip, main: list[int], subtours: list[list[int]]) -> set:
    """Cuts (kind, clusters) violated by the current integer point.

    A subtour cut for the clusters of each cycle that avoids the dummy. For ordered clusters a
    before b that the route visits as b ... a: a prefix cut for every prefix of the route that
    holds b but not a, and a suffix cut for every suffix that holds a but not b (no route that
    keeps the order starts, or ends, with such a set).
    """
    K, cl = model.n_visits, p.cluster_of
    cuts = {("subtour", frozenset(int(cl[v]) for v in cyc if v < K)) for cyc in subtours}
    route = [int(cl[v]) for v in _path_visits(main, K)]
    pos = {c: i for i, c in enumerate(route)}
    for a, b in zip(p.order, p.order[1:]):
        if a in pos and b in pos and pos[b] < pos[a]:
            for t in range(pos[b], pos[a]):
                cuts.add(("prefix", frozenset(route[: t + 1])))
                cuts.add(("suffix", frozenset(route[t + 1 :])))
    return cuts


def _cluster_flow(p: GtspProblem, model: RouteMip, x: np.ndarray) -> np.ndarray:
    """(k+2, k+2) arc values summed per cluster pair; node k is the source, k+1 the sink."""
    k = p.k
    node = np.full(model.dummy + 1, -1)
    node[: model.n_visits] = p.cluster_of
    t = np.where(model.tails == model.source, k, node[model.tails])
    h = np.where(model.heads == model.sink, k + 1, node[model.heads])
    keep = (t >= 0) & (h >= 0)
    W = np.zeros((k + 2, k + 2))
    np.add.at(W, (t[keep], h[keep]), np.clip(x[keep], 0.0, None))
    return W


def _source_side(W: np.ndarray, sources: Sequence[int], sinks: Sequence[int]) -> tuple[float, np.ndarray]:
    """Max flow from ``sources`` to ``sinks`` under capacities W, and a min cut's source side."""
    from scipy.sparse.csgraph import breadth_first_order, maximum_flow

    n = len(W)
    scale = 1e9 / (W.sum() + 2)  # scipy's max flow wants int32 capacities
    big = int(scale * (W.sum() + 2))
    cap = np.zeros((n + 2, n + 2), np.int32)
    cap[:n, :n] = np.rint(W * scale)
    cap[n, list(sources)] = big
    cap[list(sinks), n + 1] = big
    res = maximum_flow(sparse.csr_matrix(cap), n, n + 1)
    residual = cap - res.flow.toarray()
    side = np.zeros(n + 2, bool)
    side[breadth_first_order(sparse.csr_matrix(residual > 0), n, return_predecessors=False)] = True
    return res.flow_value / scale, side[:n]


def _lp_cuts(p: GtspProblem, model: RouteMip, x: np.ndarray, tol: float = 1e-6) -> set:
    """Cuts violated by a fractional point, found by max-flow on the cluster graph.

    Subtour: flow < 1 from the source to a cluster c; the side of c is a cluster set entered by
    less than one unit. Precedence, for consecutive ordered a, b: flow < 2 from {source, b} to
    {a, sink}; the source side S (holding b, not a) is left by less than the two units that a
    route keeping the order needs, i.e. a violated prefix cut for S.
    """
    k = p.k
    W = _cluster_flow(p, model, x)
    found = set()
    for c in range(k):
        value, side = _source_side(W, [k], [c])
        if value < 1 - tol:
            found.add(("subtour", frozenset(int(i) for i in np.nonzero(~side[:k])[0])))
    for a, b in zip(p.order, p.order[1:]):
        value, side = _source_side(W, [k, b], [a, k + 1])
        if value < 2 - tol:
            found.add(("prefix", frozenset(int(i) for i in np.nonzero(side[:k])[0])))
    violated = lambda cut: x[cut[0]].sum() > cut[1] + tol  # noqa: E731  (checked in row form)
    return {c for c in found if violated(_cut(p, model, *c))}


def _add_cuts(h, p: GtspProblem, model: RouteMip, cuts: set) -> None:
    rows = Rows()
    for kind, clusters in sorted(cuts, key=lambda c: (c[0], sorted(c[1]))):
        mask, rhs = _cut(p, model, kind, clusters)
        rows.add(np.nonzero(mask)[0], 1.0, -np.inf, float(rhs))
    add_rows(h, *rows.matrix(len(model.cost)))


def _lp_phase(h, p: GtspProblem, model: RouteMip, deadline: float | None, max_rounds: int = 100) -> None:
    """Root cutting-plane loop: relax integrality, add max-flow cuts until none is violated."""
    n = len(model.cost)
    idx = np.arange(n, dtype=np.int32)
    h.changeColsIntegrality(n, idx, np.zeros(n, np.uint8))
    for _ in range(max_rounds):
        left = None if deadline is None else deadline - time.perf_counter()
        if left is not None and left <= 0:
            break
        res = solve_highs(h, len(model.tails), left)
        cuts = _lp_cuts(p, model, res.x) if res.status == "optimal" else set()
        if not cuts:
            break
        _add_cuts(h, p, model, cuts)
    h.changeColsIntegrality(n, idx, model.integer.astype(np.uint8))


def solve_dfj(p: GtspProblem, time_limit_s: float | None = None, seed: int = 0) -> Tour:
    """Assignment MIP with subtour and precedence cuts: first separated on the LP relaxation by
    max-flow, then lazily on each integer solution, re-solving until none is violated."""
    model = build_dfj_model(p)
    h = _make_highs(model, seed)
    deadline = None if time_limit_s is None else time.perf_counter() + time_limit_s
    _lp_phase(h, p, model, deadline)
    bound = 0.0
    while True:
        left = None if deadline is None else deadline - time.perf_counter()
        if left is not None and left <= 0:
            return _fallback(p, bound, "dfj")
        res = solve_highs(h, len(model.tails), left)
        if res.status == "infeasible":
            raise no_route_error(p, "dfj")
        if res.status not in ("optimal", "time_limit"):
            raise SolverError(f"dfj: HiGHS stopped with status {res.status!r}")
        bound = max(bound, res.bound) if np.isfinite(res.bound) else bound
        if not len(res.x):
            return _fallback(p, bound, "dfj")
        main, subtours = _cycles(_successors(model, res.x), model.dummy)
        cuts = _dfj_cuts(p, model, main, subtours)
        if not cuts:
            optimal = res.status == "optimal"
            return Tour(_path_visits(main, model.n_visits), res.objective, optimal, 0.0 if optimal else res.gap)
        if res.status == "time_limit":
            return _fallback(p, bound, "dfj")
        _add_cuts(h, p, model, cuts)

