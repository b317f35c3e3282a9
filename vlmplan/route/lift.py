"""Stage II-a on the roadmap: from candidates to a roadmap-restricted path (paper III-B).

:func:`build_route` builds the metric closure between candidate entries (a node serving two POIs
appears twice, at distance 0: the paper's clones), solves the generalized TSP with precedence
(:func:`vlmplan.route.solve_gtsp`), and expands the visiting sequence into roadmap node paths, each
waypoint labelled with the POIs it serves or as a connector.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InfeasibleRoute
from ..geometry import collider
from ..perceive import Candidate, Perception
from ..prm import Roadmap
from .solve import RouteSolution, solve_gtsp


@dataclass(frozen=True, eq=False)
class Route:
    """A roadmap-restricted path that visits one candidate of every POI."""

    positions: np.ndarray
    """(w, 3) metres: waypoints in flight order."""
    pois: tuple[tuple[int, ...], ...]
    """Per waypoint, the POI indices (Task.pois) it serves; () for connectors."""
    nodes: np.ndarray
    """(w,) roadmap node per waypoint (-1 for a free start/end position)."""
    visits: tuple[Candidate, ...]
    """The chosen candidate of each POI, in visiting order."""
    solution: RouteSolution
    """The solver's answer (sequence over candidate entries, cost, optimality, timing)."""

    @property
    def is_poi(self) -> np.ndarray:
        return np.array([bool(p) for p in self.pois])

    @property
    def steps(self) -> int:
        """Line segments of the roadmap-restricted path (the paper's 'steps')."""
        return max(len(self.positions) - 1, 0)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.positions, axis=0), axis=1).sum())

    @property
    def visit_order(self) -> tuple[int, ...]:
        return tuple(c.poi_index for c in self.visits)


def _attach(scene, roadmap: Roadmap, position, what: str) -> int:
    """Nearest roadmap node joined to ``position`` by a free straight segment."""
    col = collider(scene)
    p = np.asarray(position, float)
    if not col.points_free(p[None], roadmap.margin)[0]:
        raise InfeasibleRoute(f"the {what} position {p.round(2).tolist()} is not free (margin {roadmap.margin:.2f} m)")
    k = min(20, roadmap.n)
    _, idx = cKDTree(roadmap.nodes).query(p, k=k)
    idx = np.atleast_1d(idx)
    ok = col.segments_free(np.broadcast_to(p, (k, 3)), roadmap.nodes[idx], roadmap.margin)
    if not ok.any():
        raise InfeasibleRoute(f"no roadmap node is reachable in a straight line from the {what} position "
                              f"{p.round(2).tolist()}")
    return int(idx[np.flatnonzero(ok)[0]])


def build_route(scene, roadmap: Roadmap, perception: Perception, start=None, end=None, method: str = "auto",
                time_limit_s: float | None = None, seed: int = 0, distinct_viewpoints: bool = False) -> Route:
    """Solve the visiting order and expand it into a roadmap path.

    start / end: optional (3,) positions (take-off, landing); each is attached to its nearest
    reachable roadmap node. With both free and one node serving every POI, the route is that one
    waypoint (0 steps, length 0): Stage III then hovers there. distinct_viewpoints: no two POIs
    visited one after the other from the same node (a clone pair is unreachable), so each POI
    gets a viewpoint of its own unless the route comes back to a node later.
    """
    entries = [c for cs in perception.candidates for c in cs]
    clusters, k = [], 0
    for cs in perception.candidates:
        clusters.append(list(range(k, k + len(cs))))
        k += len(cs)
    names = [p.name for p in perception.task.pois]
    for name, cl in zip(names, clusters):
        if not cl:
            raise InfeasibleRoute(f"POI {name!r} has no candidate node")
    entry_nodes = [c.node for c in entries]
    extra_nodes, start_i, end_i = [], None, None
    if start is not None:
        start_node = _attach(scene, roadmap, start, "start")
        start_i = len(entry_nodes) + len(extra_nodes)
        extra_nodes.append(start_node)
    if end is not None:
        end_node = _attach(scene, roadmap, end, "end")
        end_i = len(entry_nodes) + len(extra_nodes)
        extra_nodes.append(end_node)
    all_nodes = np.array(entry_nodes + extra_nodes, int)
    uniq, inv = np.unique(all_nodes, return_inverse=True)
    d_nodes, pred = roadmap.shortest_paths(uniq)
    dist = d_nodes[inv][:, all_nodes]
    if not np.isfinite(dist).all():
        raise InfeasibleRoute("some candidates are not connected on the roadmap")
    if distinct_viewpoints:
        en = np.array(entry_nodes, int)
        cl = np.repeat(np.arange(len(clusters)), [len(c) for c in clusters])
        same = (en[:, None] == en[None, :]) & (cl[:, None] != cl[None, :])
        dist[:len(en), :len(en)][same] = np.inf
    sol = solve_gtsp(dist, clusters, order=perception.task.order, start=start_i, end=end_i, method=method,
                     time_limit_s=time_limit_s, seed=seed, names=names)
    # expand entries into roadmap paths
    seq = list(sol.sequence)
    positions: list[np.ndarray] = []
    pois: list[tuple[int, ...]] = []
    nodes: list[int] = []
    visits: list[Candidate] = []

    def label_of(e: int) -> tuple[int, ...]:
        return (entries[e].poi_index,) if e < len(entries) else ()

    if start is not None:
        positions.append(np.asarray(start, float))
        pois.append(())
        nodes.append(-1)
    for a, e in enumerate(seq):
        node = int(all_nodes[e])
        if e < len(entries):
            visits.append(entries[e])
        if not nodes or nodes[-1] == -1:  # first node, or right after a free start position
            positions.append(roadmap.nodes[node].copy())
            pois.append(label_of(e))
            nodes.append(node)
            continue
        prev = nodes[-1]
        if prev == node:  # clone: the same node serves another POI
            pois[-1] = pois[-1] + label_of(e)
            continue
        row = int(np.flatnonzero(uniq == prev)[0])
        path = roadmap.path(prev, node, pred[row])
        for q in path[1:-1]:
            positions.append(roadmap.nodes[q].copy())
            pois.append(())
            nodes.append(q)
        positions.append(roadmap.nodes[node].copy())
        pois.append(label_of(e))
        nodes.append(node)
    if end is not None:
        positions.append(np.asarray(end, float))
        pois.append(())
        nodes.append(-1)
    return Route(np.array(positions), tuple(pois), np.array(nodes), tuple(visits), sol)
