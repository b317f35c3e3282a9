"""The roadmap (vlmplan.prm.build_roadmap): free nodes, collision-free edges, connectivity,
Poisson spacing, determinism, and the disconnected / impossible cases."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh
from conftest import build_toy_scene
from plan_scene import build_yard
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import pdist

from vlmplan import raycast
from vlmplan.experiments.mesh_check import mesh_distance, mesh_index
from vlmplan.errors import DisconnectedRoadmap, RoadmapError
from vlmplan.geometry import collider, flight_region
from vlmplan.prm import RoadmapConfig, build_roadmap, default_margin, poisson_sparsify
from vlmplan.scenes import SceneBuilder

CFG = RoadmapConfig(n_samples=300)


def exact_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Exact float64 point-triangle distances by vlmplan.experiments.mesh_check (numpy and a k-d
    tree: independent of every ray engine and of trimesh's rtree search)."""
    return mesh_distance(points, mesh_index(vertices, faces, n_big=8))


@pytest.fixture(scope="module")
def toy_roadmap(toy_scene):
    return build_roadmap(toy_scene, CFG)


def dense_edge_samples(rm, step):
    """Points along every edge at most `step` apart (both ends included)."""
    pts = []
    for a, b in rm.edges:
        n = max(int(np.ceil(np.linalg.norm(rm.nodes[b] - rm.nodes[a]) / step)), 1)
        s = np.linspace(0.0, 1.0, n + 1)[:, None]
        pts.append(rm.nodes[a] + s * (rm.nodes[b] - rm.nodes[a]))
    return np.concatenate(pts)


def check_free(scene, rm):
    col = collider(scene)
    # nodes: outside solids, exact clearance >= margin, inside the flight region
    assert not col.inside(rm.nodes).any()
    assert (col.clearance(rm.nodes) >= rm.margin).all()
    region = flight_region(scene)
    assert np.all((rm.nodes >= region[0]) & (rm.nodes <= region[1]))
    # edges: exact clearance on samples at most margin / 2 apart, and never inside a solid
    pts = dense_edge_samples(rm, 0.5 * rm.margin)
    assert not col.inside(pts).any()
    d = col.clearance(pts)
    assert d.min() >= rm.margin - 1e-9, f"an edge comes {d.min():.3f} m close (margin {rm.margin:.3f} m)"


def check_graph(rm):
    assert rm.n >= 2 and len(rm.edges) >= rm.n - 1
    assert rm.n_components() == 1
    e = rm.edges
    assert (e[:, 0] != e[:, 1]).all() and e.min() >= 0 and e.max() < rm.n
    assert len({tuple(sorted(x)) for x in e.tolist()}) == len(e)  # no duplicate edges
    np.testing.assert_allclose(rm.lengths, np.linalg.norm(rm.nodes[e[:, 0]] - rm.nodes[e[:, 1]], axis=1))


def test_nodes_and_edges_are_free(toy_scene, toy_roadmap):
    assert toy_roadmap.margin == pytest.approx(default_margin(toy_scene))
    check_free(toy_scene, toy_roadmap)


def solid_parts(scene) -> list[trimesh.Trimesh]:
    return [trimesh.Trimesh(scene.vertices, scene.faces[scene.face_part == p], process=True)
            for p in np.flatnonzero(scene.part_solid)]


@pytest.mark.parametrize("engine", raycast.available_engines())
@pytest.mark.parametrize("which", ["toy", "yard"])
def test_margin_holds_by_an_independent_exact_test(engine, which, monkeypatch):
    """Nodes keep twice the margin and edge samples (at most margin / 2 apart) the margin, by
    exact float64 point-triangle distances and trimesh's contains, on each ray engine; and the
    same seed gives the same roadmap. The yard's ground lies below the distance field's grid
    (its flight region starts 1 m up): the field once ignored it and let nodes 1.0 m above it
    pass for twice its 0.58 m margin."""
    monkeypatch.setenv(raycast.ENV_VAR, engine)
    make = build_toy_scene if which == "toy" else build_yard
    scene = make()
    rm = build_roadmap(scene, RoadmapConfig(n_samples=150))
    assert collider(scene).engine.name == engine
    d_nodes = exact_distance(rm.nodes, scene.vertices, scene.faces)
    assert d_nodes.min() >= 2 * rm.margin, (d_nodes.min(), rm.margin)
    pts = dense_edge_samples(rm, 0.5 * rm.margin)
    d = exact_distance(pts, scene.vertices, scene.faces)
    assert d.min() >= rm.margin, f"an edge comes {d.min():.4f} m close (margin {rm.margin:.3f} m)"
    for solid in solid_parts(scene):
        assert solid.is_watertight and not solid.contains(np.concatenate([rm.nodes, pts])).any()
    check_graph(rm)
    again = build_roadmap(make(), RoadmapConfig(n_samples=150))
    np.testing.assert_array_equal(again.nodes, rm.nodes)
    np.testing.assert_array_equal(again.edges, rm.edges)


def test_connected(toy_roadmap):
    check_graph(toy_roadmap)


def test_shortest_paths_follow_edges(toy_roadmap):
    rm = toy_roadmap
    d, pred = rm.shortest_paths([0])
    far = int(np.argmax(d[0]))
    path = rm.path(0, far, pred[0])
    assert path[0] == 0 and path[-1] == far
    edges = {tuple(sorted(x)) for x in rm.edges.tolist()}
    steps = list(zip(path[:-1], path[1:]))
    assert all(tuple(sorted(s)) in edges for s in steps)
    assert sum(np.linalg.norm(rm.nodes[a] - rm.nodes[b]) for a, b in steps) == pytest.approx(d[0, far])
    # the straight line is a lower bound of the path length
    assert d[0, far] >= np.linalg.norm(rm.nodes[far] - rm.nodes[0]) - 1e-9


def test_poisson_spacing_without_bridging(toy_scene):
    """With bridging off, every node comes from the first (Poisson) pass: all pairs >= spacing."""
    rm = build_roadmap(toy_scene, RoadmapConfig(n_samples=300, bridge_rounds=0))
    assert rm.spacing == pytest.approx(0.10 * toy_scene.diagonal)
    assert pdist(rm.nodes).min() >= rm.spacing
    absolute = build_roadmap(toy_scene, RoadmapConfig(n_samples=300, spacing=2.5, bridge_rounds=0))
    assert absolute.spacing == 2.5 and pdist(absolute.nodes).min() >= 2.5
    assert absolute.n < rm.n  # a larger spacing keeps fewer nodes


def test_spacing_with_bridging(toy_roadmap):
    """What holds with bridging on: bridge nodes keep > spacing / 4 from the nodes they join and
    spacing / 2^(r+1) among themselves (round r), so all pairs >= min(1/4, 2^-rounds) x spacing."""
    rm = toy_roadmap
    bound = min(0.25, 2.0 ** -rm.config.bridge_rounds) * rm.spacing
    assert pdist(rm.nodes).min() >= bound


def test_seeded_and_deterministic(toy_scene, toy_roadmap):
    again = build_roadmap(toy_scene, CFG)
    np.testing.assert_array_equal(again.nodes, toy_roadmap.nodes)
    np.testing.assert_array_equal(again.edges, toy_roadmap.edges)
    other = build_roadmap(toy_scene, RoadmapConfig(n_samples=300, seed=1))
    assert other.n != toy_roadmap.n or not np.array_equal(other.nodes, toy_roadmap.nodes)


def test_altitude_band(toy_scene):
    rm = build_roadmap(toy_scene, RoadmapConfig(n_samples=200, altitude=(1.5, 3.0)))
    assert rm.nodes[:, 2].min() >= 1.5 and rm.nodes[:, 2].max() <= 3.0
    check_graph(rm)


# ---- a world whose free space is split by a wall ----------------------------------------------

def two_rooms(door: bool):
    """Flight region 10 x 4 x 3 m over a floor, split at x = 5 by a solid wall that reaches past
    the region on every side; with ``door``, a 1.2 x 2 m opening in it."""
    b = SceneBuilder("two_rooms_door" if door else "two_rooms")
    b.add(trimesh.creation.box((12.0, 6.0, 0.2)).apply_translation((5.0, 2.0, -0.1)), object="floor")
    if door:  # the wall in three pieces around the doorway y in [1.4, 2.6], z in [0, 2]
        b.add(trimesh.creation.box((0.4, 2.4, 5.0)).apply_translation((5.0, 0.2, 2.5)), object="wall")
        b.add(trimesh.creation.box((0.4, 2.4, 5.0)).apply_translation((5.0, 3.8, 2.5)), object="wall")
        b.add(trimesh.creation.box((0.4, 1.2, 3.0)).apply_translation((5.0, 2.0, 3.5)), object="wall")
    else:
        b.add(trimesh.creation.box((0.4, 6.0, 5.0)).apply_translation((5.0, 2.0, 2.5)), object="wall")
    return b.build(flight_bounds=np.array([[0.0, 0.0, 0.1], [10.0, 4.0, 3.0]]))


def test_split_world_keeps_the_largest_with_a_warning():
    scene = two_rooms(door=False)
    with pytest.warns(UserWarning, match=r"2 components after bridging") as rec:
        rm = build_roadmap(scene, RoadmapConfig(n_samples=300))
    msg = str(rec[0].message)
    assert "two_rooms" in msg and "largest" in msg and "centred near" in msg
    check_graph(rm)
    check_free(scene, rm)
    side = rm.nodes[:, 0] < 5.0
    assert side.all() or (~side).all()  # one room only


def test_split_world_raises_when_asked_not_to_drop():
    with pytest.raises(DisconnectedRoadmap, match=r"2 components") as e:
        build_roadmap(two_rooms(door=False), RoadmapConfig(n_samples=300, keep_largest=False))
    assert isinstance(e.value, RoadmapError)


def test_world_with_a_door_is_bridged():
    scene = two_rooms(door=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no component may be dropped
        rm = build_roadmap(scene, RoadmapConfig(n_samples=400, keep_largest=False))
    check_graph(rm)
    check_free(scene, rm)
    left, right = rm.nodes[:, 0] < 5.0, rm.nodes[:, 0] > 5.0
    assert left.any() and right.any()
    crossing = left[rm.edges[:, 0]] != left[rm.edges[:, 1]]
    assert crossing.any()
    for a, b in rm.edges[crossing]:  # every crossing edge goes through the doorway
        t = (5.0 - rm.nodes[a, 0]) / (rm.nodes[b, 0] - rm.nodes[a, 0])
        y, z = (rm.nodes[a] + t * (rm.nodes[b] - rm.nodes[a]))[1:]
        assert 1.4 < y < 2.6 and z < 2.0


# ---- impossible free space ----------------------------------------------------------------

def test_no_free_space():
    """A 20 cm slot between two sheets cannot hold a node that needs 2 x 0.2 m of clearance."""
    b = SceneBuilder("slot")
    b.add(trimesh.Trimesh([[-5, -5, 0], [5, -5, 0], [5, 5, 0], [-5, 5, 0]], [[0, 1, 2], [0, 2, 3]]), object="floor")
    b.add(trimesh.Trimesh([[-5, -5, 0.3], [5, -5, 0.3], [5, 5, 0.3], [-5, 5, 0.3]], [[0, 1, 2], [0, 2, 3]]),
          object="ceiling")
    scene = b.build(flight_bounds=np.array([[-4.0, -4.0, 0.05], [4.0, 4.0, 0.25]]))
    with pytest.raises(RoadmapError, match="found 0 free points") as e:
        build_roadmap(scene, RoadmapConfig(n_samples=100, margin=0.2, max_draws=3))
    assert "slot" in str(e.value)
    # with room to spare the same slot has free points (the failure above is about the margin)
    assert build_roadmap(scene, RoadmapConfig(n_samples=100, margin=0.02, spacing=1.0)).n >= 2


def test_altitude_band_outside_the_region(toy_scene):
    with pytest.raises(RoadmapError, match="altitude band"):
        build_roadmap(toy_scene, RoadmapConfig(altitude=(100.0, 120.0)))


def test_margin_too_large(toy_scene):
    with pytest.raises(RoadmapError, match="margin"):
        build_roadmap(toy_scene, RoadmapConfig(n_samples=50, margin=50.0, max_draws=2))


# ---- Poisson-disk sparsification ---------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(st.integers(2, 200), st.floats(0.05, 3.0), st.integers(0, 10_000))
def test_poisson_sparsify(n, spacing, seed):
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 5, size=(n, 3))
    keep = poisson_sparsify(pts, spacing, np.random.default_rng(seed))
    assert len(keep) >= 1 and len(set(keep.tolist())) == len(keep)
    if len(keep) > 1:
        assert pdist(pts[keep]).min() >= spacing  # spacing respected
    # maximal: every dropped point is within spacing of a kept one
    dropped = np.setdiff1d(np.arange(n), keep)
    if len(dropped):
        d = np.linalg.norm(pts[dropped][:, None] - pts[keep][None], axis=2).min(axis=1)
        assert (d < spacing + 1e-12).all()
    # seeded
    np.testing.assert_array_equal(keep, poisson_sparsify(pts, spacing, np.random.default_rng(seed)))


def test_a_tight_cluster_of_new_points_joins_the_roadmap(toy_scene, toy_roadmap):
    """Refinement adds a dozen points close together (above a small object): each point's k
    nearest nodes are then mostly its own cluster, and the cluster still has to join the old
    roadmap, not be dropped as a component of its own."""
    from vlmplan.prm import extend_roadmap

    rm = toy_roadmap
    col = collider(toy_scene)
    region = flight_region(toy_scene)
    rng = np.random.default_rng(0)
    centre = None
    for i in rng.permutation(rm.n):  # a free spot away from every node, with free room around it
        c = rm.nodes[i] + rng.normal(0.0, 1.0, 3) * 0.3 * rm.spacing
        inner = np.all((c >= region[0] + 2 * rm.margin) & (c <= region[1] - 2 * rm.margin))
        if inner and col.points_free(c[None], 4 * rm.margin)[0]:
            centre = c
            break
    pts = centre + rng.uniform(-1, 1, (rm.config.k_neighbors + 2, 3)) * rm.margin
    pts = pts[col.points_free(pts, 2 * rm.margin)]
    assert len(pts) > rm.config.k_neighbors  # each point's k nearest include only its own cluster
    out, added = extend_roadmap(toy_scene, rm, pts)
    assert len(added) == len(pts) and out.n == rm.n + len(pts)
    check_graph(out)
    check_free(toy_scene, out)
