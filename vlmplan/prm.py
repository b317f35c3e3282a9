"""The roadmap: free-space samples, Poisson-disk sparsified, joined by collision-free edges.

1. Sample ``n_samples`` points uniformly in the flight region (optionally an altitude band) and
   keep the free ones (clearance >= margin).
2. Sparsify by Poisson-disk selection: visit samples in a seeded random order, keep one if no
   kept node is closer than ``spacing`` (default 10% of the scene's bounding-box diagonal, as
   the paper), so nearby nodes with redundant views do not cost VLM calls.
3. Join each node to its ``k`` nearest neighbours by straight edges that keep the margin.
4. Make the graph connected: try longer cross-component edges, then add bridging samples at
   half the spacing; if components remain, keep the largest (with a warning naming what was
   dropped) or raise DisconnectedRoadmap when ``keep_largest`` is off.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from .errors import DisconnectedRoadmap, RoadmapError
from .geometry import collider, flight_region
from .scene import Scene


@dataclass(frozen=True)
class RoadmapConfig:
    n_samples: int = 800
    """Free-space samples drawn before sparsification (the paper uses 800)."""
    spacing_frac: float = 0.10
    """Poisson-disk minimum spacing as a fraction of the scene's bounding-box diagonal."""
    spacing: float | None = None
    """Absolute spacing in metres (overrides spacing_frac)."""
    k_neighbors: int = 10
    """Nearest neighbours each node tries to connect to."""
    margin: float | None = None
    """Clearance kept by nodes and edges, metres; None = 1% of the diagonal, within [0.1, 1.0]."""
    altitude: tuple[float, float] | None = None
    """Optional (z_min, z_max) band in metres, intersected with the flight region."""
    max_draws: int = 20
    """Rounds of sampling to reach n_samples free points before giving up."""
    bridge_rounds: int = 3
    """Rounds of bridging (longer edges, extra samples) to join components."""
    keep_largest: bool = True
    """Drop components bridging could not join (warn) instead of raising DisconnectedRoadmap."""
    seed: int = 0
    """Seed of every random choice."""


@dataclass(frozen=True, eq=False)
class Roadmap:
    """A connected roadmap graph in free space."""

    nodes: np.ndarray
    """(n, 3) metres, world frame."""
    edges: np.ndarray
    """(m, 2) int node pairs (undirected)."""
    lengths: np.ndarray
    """(m,) metres."""
    margin: float
    """Clearance every node and edge keeps, metres."""
    spacing: float
    """Poisson-disk spacing used, metres."""
    config: RoadmapConfig = field(default_factory=RoadmapConfig)
    """How it was built."""
    n_raw: int = 0
    """Free samples before sparsification."""

    @property
    def n(self) -> int:
        return int(len(self.nodes))

    def graph(self) -> sparse.csr_matrix:
        """Symmetric sparse adjacency with edge lengths (metres)."""
        n = self.n
        i, j = self.edges[:, 0], self.edges[:, 1]
        w = np.maximum(self.lengths, 1e-9)
        return sparse.csr_matrix((np.r_[w, w], (np.r_[i, j], np.r_[j, i])), shape=(n, n))

    def shortest_paths(self, sources) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra from each source: distances (s, n) metres and predecessors (s, n)."""
        d, pred = csgraph.dijkstra(self.graph(), directed=False, indices=np.asarray(sources, int),
                                   return_predecessors=True)
        return np.atleast_2d(d), np.atleast_2d(pred)

    def path(self, i: int, j: int, predecessors: np.ndarray | None = None) -> list[int]:
        """Node indices of a shortest path i -> j (predecessors: row for source i, optional)."""
        if predecessors is None:
            _, pred = self.shortest_paths([i])
            predecessors = pred[0]
        out = [int(j)]
        while out[-1] != i:
            p = int(predecessors[out[-1]])
            if p < 0:
                raise RoadmapError(f"roadmap nodes {i} and {j} are not connected")
            out.append(p)
        return out[::-1]

    def n_components(self) -> int:
        return int(csgraph.connected_components(self.graph(), directed=False)[0])

    def to_dict(self) -> dict:
        return {"nodes": self.nodes.tolist(), "edges": self.edges.tolist(), "margin": self.margin,
                "spacing": self.spacing}


def default_margin(scene: Scene) -> float:
    """1% of the scene diagonal, clamped to [0.1, 1.0] metres."""
    return float(np.clip(0.01 * scene.diagonal, 0.1, 1.0))


def sample_free(scene: Scene, n: int, margin: float, region: np.ndarray, rng: np.random.Generator,
                max_draws: int = 20) -> np.ndarray:
    """(<= n, 3) uniform free samples in region (2, 3) with clearance >= margin."""
    col = collider(scene)
    kept: list[np.ndarray] = []
    total = 0
    for _ in range(max_draws):
        need = n - total
        if need <= 0:
            break
        pts = rng.uniform(region[0], region[1], size=(max(2 * need, 64), 3))
        ok = col.points_free(pts, margin)
        good = pts[ok][:need]
        kept.append(good)
        total += len(good)
    return np.concatenate(kept) if kept else np.zeros((0, 3))


def poisson_sparsify(points: np.ndarray, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Indices of a subset with pairwise distances >= spacing (greedy, seeded random order)."""
    order = rng.permutation(len(points))
    tree = cKDTree(points)
    taken = np.zeros(len(points), bool)
    blocked = np.zeros(len(points), bool)
    for i in order:
        if blocked[i]:
            continue
        taken[i] = True
        blocked[tree.query_ball_point(points[i], spacing)] = True
    return np.flatnonzero(taken)


def _connect(scene: Scene, nodes: np.ndarray, k: int, margin: float, pairs_done: set,
             only_between: np.ndarray | None = None) -> list[tuple[int, int]]:
    col = collider(scene)
    tree = cKDTree(nodes)
    kk = min(k + 1, len(nodes))
    _, nbr = tree.query(nodes, k=kk)
    cand = set()
    for i in range(len(nodes)):
        for j in np.atleast_1d(nbr[i])[1:]:
            a, b = (i, int(j)) if i < j else (int(j), i)
            if a == b or (a, b) in pairs_done:
                continue
            if only_between is not None and only_between[a] == only_between[b]:
                continue
            cand.add((a, b))
    cand = sorted(cand)
    pairs_done.update(cand)
    if not cand:
        return []
    c = np.array(cand)
    ok = col.segments_free(nodes[c[:, 0]], nodes[c[:, 1]], margin)
    return [tuple(x) for x in c[ok]]


def build_roadmap(scene: Scene, config: RoadmapConfig = RoadmapConfig()) -> Roadmap:
    """Build a connected roadmap (see the module docstring)."""
    rng = np.random.default_rng(config.seed)
    margin = default_margin(scene) if config.margin is None else float(config.margin)
    region = flight_region(scene).copy()
    if config.altitude is not None:
        region[0, 2] = max(region[0, 2], config.altitude[0])
        region[1, 2] = min(region[1, 2], config.altitude[1])
        if region[0, 2] >= region[1, 2]:
            raise RoadmapError(f"altitude band {config.altitude} does not overlap the flight region "
                               f"z in [{region[0, 2]:.1f}, {region[1, 2]:.1f}]")
    spacing = config.spacing if config.spacing is not None else config.spacing_frac * scene.diagonal
    # nodes keep twice the margin so that edges leaving them have room to keep the margin
    raw = sample_free(scene, config.n_samples, 2.0 * margin, region, rng, config.max_draws)
    if len(raw) < 2:
        raise RoadmapError(f"found {len(raw)} free points in the flight region of {scene.name!r} "
                           f"with margin {margin:.2f} m; enlarge flight_bounds or lower the margin")
    nodes = raw[poisson_sparsify(raw, spacing, rng)]
    done: set = set()
    edges = _connect(scene, nodes, config.k_neighbors, margin, done)
    for r in range(config.bridge_rounds):
        n_comp, labels = _components(len(nodes), edges)
        if n_comp == 1:
            break
        # longer edges between components
        edges += _connect(scene, nodes, config.k_neighbors * (3 + 2 * r), margin, done, only_between=labels)
        n_comp, labels = _components(len(nodes), edges)
        if n_comp == 1:
            break
        # bridging samples: raw samples near the small components, at a finer spacing
        big = int(np.argmax(np.bincount(labels)))
        small_nodes = nodes[labels != big]
        d_small, _ = cKDTree(small_nodes).query(raw)
        d_all, _ = cKDTree(nodes).query(raw)
        pool = raw[(d_small < 1.5 * spacing) & (d_all > 0.25 * spacing)]
        if len(pool) == 0:
            continue
        extra = pool[poisson_sparsify(pool, spacing / (2 ** (r + 1)), rng)]
        nodes = np.concatenate([nodes, extra])
        edges += _connect(scene, nodes, config.k_neighbors, margin, done)
    nodes, edges = _drop_unused(nodes, edges, config, scene)
    e = np.array(sorted(set(edges)), dtype=np.int64).reshape(-1, 2)
    lengths = np.linalg.norm(nodes[e[:, 0]] - nodes[e[:, 1]], axis=1) if len(e) else np.zeros(0)
    return Roadmap(nodes, e, lengths, margin, float(spacing), config, n_raw=len(raw))


def _components(n: int, edges) -> tuple[int, np.ndarray]:
    if not edges:
        return n, np.arange(n)
    e = np.array(edges)
    g = sparse.csr_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    return csgraph.connected_components(g, directed=False)


def _drop_unused(nodes, edges, config: RoadmapConfig, scene: Scene):
    n_comp, labels = _components(len(nodes), edges)
    if n_comp == 1:
        return nodes, edges
    sizes = np.bincount(labels)
    big = int(np.argmax(sizes))
    others = sorted((int(s) for i, s in enumerate(sizes) if i != big), reverse=True)
    where = [np.round(nodes[labels == i].mean(0), 1).tolist() for i in np.argsort(-sizes)[1:4]]
    msg = (f"roadmap of {scene.name!r} has {n_comp} components after bridging: largest {int(sizes[big])} nodes, "
           f"others {others[:8]} (centred near {where})")
    if not config.keep_largest or sizes[big] < 2:
        raise DisconnectedRoadmap(msg + "; enlarge flight_bounds, add samples or lower the margin")
    warnings.warn(msg + "; keeping the largest", stacklevel=3)
    keep = np.flatnonzero(labels == big)
    remap = -np.ones(len(nodes), int)
    remap[keep] = np.arange(len(keep))
    new_edges = [(int(remap[a]), int(remap[b])) for a, b in edges if labels[a] == big and labels[b] == big]
    return nodes[keep], new_edges


def extend_roadmap(scene: Scene, roadmap: Roadmap, points: np.ndarray, k: int | None = None) -> tuple[Roadmap, np.ndarray]:
    """Add free points (m, 3) to the roadmap, joined by free edges to their k nearest nodes and to
    their k nearest existing nodes (a tight cluster of new points, as refinement adds above a
    small object, would otherwise only join itself and be dropped).

    Returns the new roadmap and the indices of the added nodes that got connected (points that
    connect to nothing are dropped). Existing node indices are unchanged.
    """
    col = collider(scene)
    pts = np.atleast_2d(np.asarray(points, float))
    pts = pts[col.points_free(pts, 2.0 * roadmap.margin)] if len(pts) else pts
    if len(pts) == 0:
        return roadmap, np.zeros(0, int)
    n0 = roadmap.n
    nodes = np.concatenate([roadmap.nodes, pts])
    k = k or roadmap.config.k_neighbors
    tree = cKDTree(nodes)
    _, nbr = tree.query(pts, k=min(k + 1, len(nodes)))
    near_old = np.zeros((len(pts), 0), int)
    if n0:
        _, near_old = cKDTree(roadmap.nodes).query(pts, k=min(k, n0))
        near_old = np.asarray(near_old).reshape(len(pts), -1)
    pairs = sorted({(min(n0 + i, int(j)), max(n0 + i, int(j))) for i in range(len(pts))
                    for j in np.r_[np.atleast_1d(nbr[i])[1:], near_old[i]] if int(j) != n0 + i})
    new_edges = []
    if pairs:
        c = np.array(pairs)
        ok = col.segments_free(nodes[c[:, 0]], nodes[c[:, 1]], roadmap.margin)
        new_edges = [tuple(x) for x in c[ok]]
    edges = [tuple(e) for e in roadmap.edges.tolist()] + new_edges
    n_comp, labels = _components(len(nodes), edges)
    main = labels[0]
    keep_new = [i for i in range(n0, len(nodes)) if labels[i] == main]
    keep = np.r_[np.arange(n0), np.array(keep_new, int)].astype(int)
    remap = -np.ones(len(nodes), int)
    remap[keep] = np.arange(len(keep))
    e = np.array(sorted({(int(remap[a]), int(remap[b])) for a, b in edges if remap[a] >= 0 and remap[b] >= 0}),
                 dtype=np.int64).reshape(-1, 2)
    nodes = nodes[keep]
    lengths = np.linalg.norm(nodes[e[:, 0]] - nodes[e[:, 1]], axis=1)
    out = Roadmap(nodes, e, lengths, roadmap.margin, roadmap.spacing, roadmap.config, roadmap.n_raw)
    return out, np.arange(n0, len(nodes))


def refinement_samples(scene: Scene, roadmap: Roadmap, seeds: np.ndarray, radius: float, spacing: float,
                       max_new: int, rng: np.random.Generator) -> np.ndarray:
    """Free points within ``radius`` of the seed nodes, at least ``spacing`` from every node."""
    col = collider(scene)
    region = flight_region(scene)
    seeds = np.atleast_2d(seeds)
    if len(seeds) == 0:
        return np.zeros((0, 3))
    per = max(8, 4 * max_new // len(seeds))
    d = rng.normal(size=(len(seeds) * per, 3))
    d *= (radius * rng.random(len(d)) ** (1 / 3) / np.linalg.norm(d, axis=1))[:, None]
    pts = np.repeat(seeds, per, axis=0) + d
    pts = pts[np.all((pts >= region[0]) & (pts <= region[1]), axis=1)]
    if len(pts) == 0:
        return pts
    dist, _ = cKDTree(roadmap.nodes).query(pts)
    pts = pts[dist >= spacing]
    pts = pts[col.points_free(pts, 2.0 * roadmap.margin)] if len(pts) else pts
    if len(pts) == 0:
        return pts
    pts = pts[poisson_sparsify(pts, spacing, rng)]
    return pts[:max_new]
