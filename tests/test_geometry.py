"""Collision queries against exact ones: trimesh closest points, contains, and pure-Python rays.

The toy scene (tests/conftest.py) holds a closed box, a closed icosphere, a thin open quad (not
watertight: only its distance counts) and an open ground plane. The property tests run on every
ray engine that imports here (vlmplan.raycast: embree always, open3d with the extra).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import trimesh
from conftest import build_toy_scene, quad
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial import cKDTree

from vlmplan import geometry, raycast
from vlmplan.distance_field import field_grid, inside_cells, mark_triangle_cells
from vlmplan.errors import SceneError
from vlmplan.experiments.mesh_check import mesh_distance, mesh_index
from vlmplan.geometry import Collider, collider, flight_region, sample_surface_covering
from vlmplan.scenes import SceneBuilder

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# one scene for the whole module: hypothesis re-runs the test body, fixtures are not re-made
SCENE = build_toy_scene()
COL = collider(SCENE)
REGION = np.stack([COL.field.origin, COL.field.upper])  # the grid's extent (covers the flight region)
ENGINES = raycast.available_engines()
COLS = {name: collider(SCENE, name) for name in ENGINES}
EXACT_RAYS = trimesh.ray.ray_triangle.RayMeshIntersector(SCENE.mesh)  # pure Python, float64


def solid_parts(scene) -> list[trimesh.Trimesh]:
    return [trimesh.Trimesh(scene.vertices, scene.faces[scene.face_part == p], process=True)
            for p in np.flatnonzero(scene.part_solid)]


SOLIDS = solid_parts(SCENE)


def exact_clearance(points: np.ndarray) -> np.ndarray:
    return trimesh.proximity.closest_point(SCENE.mesh, np.asarray(points, float))[1]


def exact_inside(points: np.ndarray, solids=SOLIDS) -> np.ndarray:
    out = np.zeros(len(points), bool)
    for m in solids:
        assert m.is_watertight
        out |= m.contains(points)
    return out


def to_region(u: np.ndarray, region=REGION) -> np.ndarray:
    return region[0] + u * (region[1] - region[0])


@st.composite
def query_points(draw, n: int = 60, scene=SCENE, region=REGION):
    """n points uniform in the region plus n points within 0.4 m of a random face of a random part."""
    far = to_region(draw(arrays(np.float64, (n, 3), elements=st.floats(0, 1))), region)
    parts = draw(arrays(np.int64, n, elements=st.integers(0, int(scene.face_part.max()))))
    pick = draw(arrays(np.int64, n, elements=st.integers(0, 10_000)))
    faces = np.array([np.flatnonzero(scene.face_part == p)[k % np.sum(scene.face_part == p)]
                      for p, k in zip(parts, pick)])
    bc = draw(arrays(np.float64, (n, 2), elements=st.floats(0, 1)))
    flip = bc.sum(1) > 1
    bc[flip] = 1 - bc[flip]
    tri = scene.vertices[scene.faces[faces]]
    on = tri[:, 0] + bc[:, :1] * (tri[:, 1] - tri[:, 0]) + bc[:, 1:] * (tri[:, 2] - tri[:, 0])
    off = draw(arrays(np.float64, (n, 3), elements=st.floats(-0.4, 0.4)))
    near = np.clip(on + off, region[0], region[1])
    return np.concatenate([far, near])


# ---------------------------------------------------------------------------------------------
# segments


@st.composite
def segments(draw, n: int = 6):
    a = draw(query_points(n // 2))
    delta = draw(arrays(np.float64, a.shape, elements=st.floats(-4, 4)))
    b = np.clip(a + delta, REGION[0], REGION[1])
    return a, b


def _open_outlines(scene) -> dict[int, np.ndarray]:
    """Boundary edges (k, 2, 3) of every open (not solid) part: edges with one face."""
    out = {}
    for p in np.flatnonzero(~scene.part_solid):
        m = trimesh.Trimesh(scene.vertices, scene.faces[scene.face_part == p], process=True)
        once = trimesh.grouping.group_rows(m.edges_sorted, require_count=1)
        out[int(p)] = m.vertices[m.edges_sorted[once]]
    return out


OPEN_OUTLINES = _open_outlines(SCENE)


def _distance_to_edges(point: np.ndarray, edges: np.ndarray) -> float:
    a, ab = edges[:, 0], edges[:, 1] - edges[:, 0]
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.einsum("ij,ij->i", ab, ab), 0, 1)
    return float(np.min(np.linalg.norm(a + t[:, None] * ab - point, axis=1)))


def crosses_mesh(a: np.ndarray, b: np.ndarray) -> bool:
    """Independent (float64, pure-Python rays, trimesh contains) test: segment a-b goes through the mesh.

    Through a solid: some point strictly inside it (> 1e-6 from its faces). Through an open
    surface: a hit, not parallel to the face, away from the ends and from the surface's outline.
    Touching (sliding along a face, grazing an edge or a corner) is not going through.
    """
    d = b - a
    length = np.linalg.norm(d)
    if length < 1e-12:
        return False
    u = d / length
    loc, _, tri = EXACT_RAYS.intersects_location([a], [u], multiple_hits=True)
    loc = np.reshape(loc, (-1, 3))
    t = np.linalg.norm(loc - a, axis=1)
    mid = (t > 1e-6) & (t < length - 1e-6)
    for h, f in zip(loc[mid], np.asarray(tri)[mid]):
        part = int(SCENE.face_part[f])
        if part in OPEN_OUTLINES:
            n = trimesh.triangles.normals(SCENE.vertices[SCENE.faces[f]][None])[0][0]
            if abs(np.dot(n, u)) > 1e-6 and _distance_to_edges(h, OPEN_OUTLINES[part]) > 1e-6:
                return True
    # solids: midpoints between consecutive hits (and the ends) are where a segment is inside
    cuts = np.unique(np.concatenate([[0.0, length], t[mid]]))
    probes = a + ((cuts[1:] + cuts[:-1]) / 2)[:, None] * u
    return bool(np.any(exact_inside(probes) & (exact_clearance(probes) > 1e-6)))


def dense_min_clearance(a, b, spacing: float) -> float:
    """Exact clearance sampled at ``spacing``, refined 100x around the three lowest samples.

    The true minimum lies within spacing / 200 of the result (distance is 1-Lipschitz), unless it
    sits away from those three samples, where it is within spacing / 2.
    """
    length = np.linalg.norm(b - a)
    n = max(int(np.ceil(length / spacing)), 1)
    s = np.linspace(0, 1, n + 1)
    d = exact_clearance(a + s[:, None] * (b - a))
    h = 1.0 / n
    fine = np.concatenate([np.linspace(max(s[k] - h, 0), min(s[k] + h, 1), 201) for k in np.argsort(d)[:3]])
    return float(min(d.min(), exact_clearance(a + fine[:, None] * (b - a)).min()))


def tolerance(col, points: np.ndarray) -> np.ndarray:
    """(n,) metres: how far below the exact distance the collider's clearance may be (0: exact)."""
    if not col.has_distance:
        return np.zeros(len(points))
    d = col.engine.distance(points)
    return 2 * col.engine.distance_tolerance(points, d)


@settings(max_examples=40, **SETTINGS)
@given(segs=segments(), margin=st.sampled_from([0.0, 0.05, 0.3]), engine=st.sampled_from(ENGINES))
def test_segments_free_is_sound_and_not_overcautious(segs, margin, engine):
    a, b = segs
    free = COLS[engine].segments_free(a, b, margin)
    # a point on a face is inside or not by convention: only count ends clearly inside
    ends_inside = np.zeros(len(a), bool)
    for end in (a, b):
        ends_inside |= exact_inside(end) & (exact_clearance(end) > 1e-6)
    spacing = max(margin, 0.1) / 4
    for i in range(len(a)):
        crossing = crosses_mesh(a[i], b[i])
        dmin = dense_min_clearance(a[i], b[i], spacing)
        if free[i]:  # sound: no crossing, ends outside solids, clearance >= margin everywhere sampled
            assert not crossing, (a[i], b[i])
            assert not ends_inside[i], (a[i], b[i])
            assert dmin >= margin - 1e-9, (a[i], b[i], dmin, margin)
        elif not crossing and not ends_inside[i]:
            # rejected without a collision: only allowed when it comes within 1.25 margin (samples
            # at spacing <= margin/2 need margin + spacing/2), or touches a face (margin 0)
            limit = 1.25 * margin + spacing / 2 if margin > 0 else 1e-3
            assert dmin < limit, (a[i], b[i], dmin, margin)


def test_segments_free_known_cases():
    box = SCENE.object("boat")  # box x 1.25..2.75, y -0.5..0.5, z 0.5..1.5
    c = box.center
    a = np.array([[c[0], -3, c[2]],      # straight through the box
                  [c[0], -3, 3.0],       # above it, 1.5 m clear
                  [c[0], -3, 1.6],       # 0.1 m above its top
                  c,                     # starts inside the box
                  [0.0, -1.0, 1.5],      # parallel to the thin sign, 1 m in front of it
                  [0.3, -3.0, 1.2]])     # through the thin open sign (y = -2)
    b = np.array([[c[0], 3, c[2]], [c[0], 3, 3.0], [c[0], 3, 1.6], c + (0.1, 0, 0),
                  [0.5, -1.0, 1.5], [0.3, -1.0, 1.2]])
    assert COL.segments_free(a, b, 0.0).tolist() == [False, True, True, False, True, False]
    assert COL.segments_free(a, b, 0.05).tolist() == [False, True, True, False, True, False]
    assert COL.segments_free(a, b, 0.2).tolist() == [False, True, False, False, True, False]
    # a zero-length segment is a point
    assert COL.segments_free(c[None], c[None]).tolist() == [False]
    assert COL.segments_free(a[1:2], a[1:2], 0.5).tolist() == [True]


# ---------------------------------------------------------------------------------------------
# distance field


FIELDS = {f"{name} {size}": (col.field if size == "default" else col.field_at(0.3))
          for name, col in COLS.items() for size in ("default", "coarse")}


@settings(max_examples=30, **SETTINGS)
@given(pts=query_points(), which=st.sampled_from(sorted(FIELDS)))
def test_lower_bound_is_a_lower_bound(pts, which):
    field = FIELDS[which]
    lb = field.lower_bound(pts)
    exact = exact_clearance(pts)
    assert np.all(lb <= exact + 1e-5), np.max(lb - exact)
    inside = exact_inside(pts)
    assert not np.any(inside & (lb > 0)), pts[inside & (lb > 0)]


def test_lower_bound_is_not_vacuous():
    rng = np.random.default_rng(1)
    pts = to_region(rng.random((3000, 3)))
    free = ~exact_inside(pts)
    for field in FIELDS.values():
        lb = field.lower_bound(pts[free])
        exact = exact_clearance(pts[free])
        gap = exact - lb
        assert np.isfinite(lb).all()
        # the exact-band field's values are lower bounds already (error_bound 0): its gap is the
        # distance to the best of the 8 corners, about a voxel
        assert np.median(gap) < 3 * field.error_bound + 1.5 * field.voxel, (np.median(gap), field.error_bound)
        assert np.mean(lb > 0) > 0.8  # most free space is certified free


def test_lower_bound_outside_grid_is_minus_inf():
    f = COL.field
    outside = np.array([f.origin - 1.0, f.upper + 1.0, [f.origin[0], f.origin[1], f.upper[2] + 0.5]])
    assert np.all(f.lower_bound(outside) == -np.inf)


def test_field_error_bound_matches_its_construction():
    for name, f in FIELDS.items():
        exact_band = COLS[name.split()[0]].has_distance
        assert f.error_bound == (0.0 if exact_band else pytest.approx(0.5 * f.voxel + np.sqrt(3) / 2 * f.voxel))
        assert np.all(f.origin <= flight_region(SCENE)[0]) and np.all(f.upper >= flight_region(SCENE)[1])
        assert np.any(f.values < 0)  # solids are marked inside


# ---------------------------------------------------------------------------------------------
# inside / points_free


def overlap_scene():
    b = SceneBuilder("overlap")
    b.add(trimesh.creation.box((2, 2, 2), trimesh.transformations.translation_matrix((1, 1, 1))), object="a")
    b.add(trimesh.creation.box((2, 2, 2), trimesh.transformations.translation_matrix((2, 1, 1))), object="b")
    b.add(trimesh.creation.box((0.5, 0.5, 0.5), trimesh.transformations.translation_matrix((1.5, 1, 1))),
          object="core")  # nested inside both
    sheet, _ = quad((-1, -1, 2.5), (5, 0, 0), (0, 4, 0))  # open sheet above, not a solid
    b.add(sheet, object="sheet")
    return b.build()


OVERLAP = overlap_scene()
OVERLAP_COL = collider(OVERLAP)
OVERLAP_REGION = np.array([[-1.0, -1.0, -1.0], [4.0, 3.0, 3.0]])


def in_boxes(p: np.ndarray) -> np.ndarray:
    """Analytic: inside box a = [0,2]^3 or box b = [1,3]x[0,2]x[0,2] (strictly)."""
    a = np.all((p > 0) & (p < 2), axis=1)
    b = (p[:, 0] > 1) & (p[:, 0] < 3) & np.all((p[:, 1:] > 0) & (p[:, 1:] < 2), axis=1)
    return a | b


@settings(max_examples=30, **SETTINGS)
@given(u=arrays(np.float64, (150, 3), elements=st.floats(0, 1)))
def test_inside_overlapping_and_nested_boxes(u):
    p = to_region(u, OVERLAP_REGION)
    d = trimesh.proximity.closest_point(OVERLAP.mesh, p)[1]
    p = p[d > 1e-6]  # on a face the answer is a convention
    assert np.array_equal(OVERLAP_COL.inside(p), in_boxes(p))
    assert np.array_equal(OVERLAP_COL.inside(p), exact_inside(p, solid_parts(OVERLAP)))


def test_inside_overlap_points():
    p = np.array([[1.5, 1.0, 1.0], [1.5, 1.0, 1.4], [1.1, 0.1, 1.9], [0.5, 1, 1], [2.5, 1, 1], [3.5, 1, 1],
                  [1.5, 1.0, 2.7]])
    assert OVERLAP_COL.inside(p).tolist() == [True, True, True, True, True, False, False]
    assert OVERLAP.part_solid.tolist() == [True, True, True, False]
    # the near-vertical ray from here leaves a and b through their shared top at one point
    assert OVERLAP_COL.inside(np.array([[0.9921875, 0.59375, 0.59375]])).tolist() == [True]
    # dense: coincident faces of the touching/overlapping solids never flip the answer
    q = to_region(np.random.default_rng(5).random((20_000, 3)), OVERLAP_REGION)
    q = q[trimesh.proximity.closest_point(OVERLAP.mesh, q)[1] > 1e-6]
    assert np.array_equal(OVERLAP_COL.inside(q), in_boxes(q))
    assert np.array_equal(OVERLAP_COL.points_free(q, 0.0), ~in_boxes(q))


@settings(max_examples=30, **SETTINGS)
@given(pts=query_points(), engine=st.sampled_from(ENGINES))
def test_inside_agrees_with_trimesh_contains(pts, engine):
    d = exact_clearance(pts)
    pts = pts[d > 1e-6]
    assert np.array_equal(COLS[engine].inside(pts), exact_inside(pts))


@settings(max_examples=30, **SETTINGS)
@given(pts=query_points(), margin=st.sampled_from([0.0, 0.02, 0.1, 0.5]), engine=st.sampled_from(ENGINES))
def test_points_free_agrees_with_exact(pts, margin, engine):
    col = COLS[engine]
    d = exact_clearance(pts)
    # exact up to the clearance's tolerance, where it may only say "not free" (conservative)
    keep = (d < margin - 1e-6) | (d > margin + 1e-6 + tolerance(col, pts)) if margin > 0 else np.abs(d) > 1e-6
    pts, d = pts[keep], d[keep]
    expected = ~exact_inside(pts) & (d >= margin)
    assert np.array_equal(col.points_free(pts, margin), expected)


def test_no_solids_means_nothing_inside():
    sheet, _ = quad((0, 0, 0), (1, 0, 0), (0, 1, 0))
    s = SceneBuilder("sheet").add(sheet, object="sheet").build()
    col = Collider(s)
    p = np.array([[0.5, 0.5, 0.5], [0.5, 0.5, -0.5], [0.2, 0.3, 0.01]])
    assert not col.inside(p).any()
    assert col.points_free(p, 0.1).tolist() == [True, True, False]


# ---------------------------------------------------------------------------------------------
# rays


def on_triangle(face: int, point: np.ndarray, edge_tol: float = 0.0) -> bool:
    """``point`` lies on triangle ``face`` (min barycentric >= -tol) and, with edge_tol, near its edge."""
    tri = SCENE.vertices[SCENE.faces[face]][None]
    bary = trimesh.triangles.points_to_barycentric(tri, point[None])[0]
    plane = abs(np.dot(trimesh.triangles.normals(tri)[0][0], point - tri[0, 0]))
    ok = plane < 1e-6 and bary.min() > -1e-6
    return ok and (bary.min() < edge_tol if edge_tol else True)


@settings(max_examples=40, **SETTINGS)
@given(u=arrays(np.float64, (40, 3), elements=st.floats(0, 1)),
       d=arrays(np.float64, (40, 3), elements=st.floats(-1, 1)),
       scale=st.floats(0.1, 10))
def test_first_hit_matches_exact_ray_casting(u, d, scale):
    o = to_region(u)
    keep = np.linalg.norm(d, axis=1) > 1e-2
    o, d = o[keep], d[keep] * scale
    tri, t = COL.first_hit(o, d)
    assert np.array_equal(tri < 0, t == np.inf)
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    loc, ray, face = EXACT_RAYS.intersects_location(o, unit, multiple_hits=True)
    loc = np.reshape(loc, (-1, 3))
    for i in range(len(o)):
        mine = ray == i
        dist = np.linalg.norm(loc[mine] - o[i], axis=1) / np.linalg.norm(d[i])
        if not mine.any():  # exact: miss. embree may only graze an edge (measure zero)
            assert tri[i] == -1 or on_triangle(tri[i], o[i] + t[i] * d[i], edge_tol=1e-5), (o[i], d[i])
            continue
        k = np.argmin(dist)
        if tri[i] < 0:  # embree missed: only allowed on an edge of the exact hit's triangle
            assert on_triangle(face[mine][k], loc[mine][k], edge_tol=1e-5), (o[i], d[i])
            continue
        # the same distance, in metres, to float32 precision: Open3D casts in float32, so a hit
        # point carries ~1e-7 of the coordinates' size (a last-bits bound, not bit equality)
        span = 1.0 + np.linalg.norm(o[i]) + dist[k] * np.linalg.norm(d[i])
        assert abs(t[i] - dist[k]) * np.linalg.norm(d[i]) <= 1e-5 * span, (o[i], d[i], t[i], dist[k])
        # the same triangle, or (on a shared edge) a neighbour that also holds the hit point
        assert tri[i] == face[mine][k] or on_triangle(tri[i], o[i] + t[i] * d[i]), (o[i], d[i])


def test_first_hit_known_rays():
    o = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, -1.0, 1.0], [0.0, 0.0, 3.0]])
    d = np.array([[2.0, 0.0, 0.0], [0.0, 0.0, -0.5], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
    tri, t = COL.first_hit(o, d)
    assert t[0] == pytest.approx(1.25 / 2)  # box face at x = 1.25, |d| = 2
    assert SCENE.face_object[tri[0]] == SCENE.object("boat").index
    assert t[1] == pytest.approx(2.0) and SCENE.face_object[tri[1]] == -1  # the ground
    assert t[2] == pytest.approx(1.0) and SCENE.face_object[tri[2]] == SCENE.object("sign").index
    assert tri[3] == -1 and t[3] == np.inf


# ---------------------------------------------------------------------------------------------
# surface sampling


@settings(max_examples=40, **SETTINGS)
@given(tri=arrays(np.float64, (3, 3, 3), elements=st.floats(-5, 5)),
       spacing=st.floats(0.1, 3.0), seed=st.integers(0, 2**31))
def test_sample_surface_covering_covers(tri, spacing, seed):
    vertices, faces = tri.reshape(-1, 3), np.arange(9).reshape(3, 3)
    samples = sample_surface_covering(vertices, faces, spacing)
    rng = np.random.default_rng(seed)
    bc = rng.random((600, 2))
    flip = bc.sum(1) > 1
    bc[flip] = 1 - bc[flip]
    k = rng.integers(0, 3, 600)
    t = tri[k]
    pts = t[:, 0] + bc[:, :1] * (t[:, 1] - t[:, 0]) + bc[:, 1:] * (t[:, 2] - t[:, 0])
    pts = np.concatenate([pts, vertices, (tri + np.roll(tri, 1, axis=1)).reshape(-1, 3) / 2])
    dist, _ = cKDTree(samples).query(pts)
    assert dist.max() <= spacing * (1 + 1e-9), (dist.max(), spacing)
    # samples lie on the triangles: inside the bounding box of some triangle, at least
    assert np.all((samples >= vertices.min(0) - 1e-9) & (samples <= vertices.max(0) + 1e-9))


def test_sample_surface_covering_on_scene_and_clipped():
    spacing = 0.2
    lo, hi = np.array([-3.0, -3.0, -0.5]), np.array([3.0, 3.0, 3.0])
    samples = sample_surface_covering(SCENE.vertices, SCENE.faces, spacing, lo, hi)
    pts, _ = trimesh.sample.sample_surface(SCENE.mesh, 20_000, seed=3)
    pts = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
    dist, _ = cKDTree(samples).query(pts)
    assert dist.max() <= spacing
    assert exact_clearance(samples[::23]).max() < 1e-9  # samples are on the surface
    # a box far outside [lo, hi] is skipped entirely
    far = trimesh.creation.box((1, 1, 1), trimesh.transformations.translation_matrix((50, 0, 0)))
    v = np.vstack([SCENE.vertices, far.vertices])
    f = np.vstack([SCENE.faces, far.faces + len(SCENE.vertices)])
    assert len(sample_surface_covering(v, f, spacing, lo, hi)) == len(samples)


# ---------------------------------------------------------------------------------------------
# embree


def test_collider_refuses_without_embree(monkeypatch):
    monkeypatch.setattr(trimesh.ray, "has_embree", False)
    with pytest.raises(SceneError, match="embreex"):
        Collider(SCENE, "embree")
    # with neither engine, "auto" refuses in one line naming both (never the pure-Python rays)
    monkeypatch.setattr(raycast, "_open3d_failure", "import open3d failed: ImportError: No module named 'open3d'")
    fresh = build_toy_scene()
    with pytest.raises(SceneError, match="embreex.*open3d.*not used") as err:
        geometry.collider(fresh)
    assert "\n" not in str(err.value)


def test_collider_is_cached_per_scene():
    assert collider(SCENE) is COL
    assert collider(build_toy_scene()) is not COL


# ---------------------------------------------------------------------------------------------
# the field's construction (vlmplan.distance_field)


def _every_centre_inside(col, grid) -> np.ndarray:
    """Brute force: the inside test on every voxel centre."""
    ijk = np.argwhere(np.ones(grid.shape, bool))
    return col.inside(grid.centres(ijk)).reshape(grid.shape)


def _grid_of(which: str):
    scene = SCENE if which == "toy" else OVERLAP
    grid = field_grid(flight_region(scene), voxel=0.25 if which == "toy" else 0.11)
    return scene, grid


@functools.lru_cache(maxsize=2)
def _exact_near_surface(which: str) -> np.ndarray:
    """Exact clearance at the marked centres and their neighbours (vlmplan.experiments.mesh_check: no
    ray engine involved), 0 elsewhere: lower bounds of the clearance at every centre."""
    from scipy import ndimage

    scene, grid = _grid_of(which)
    near = ndimage.binary_dilation(mark_triangle_cells(scene.vertices, scene.faces, grid))
    out = np.zeros(grid.shape)
    ijk = np.argwhere(near)
    out[tuple(ijk.T)] = mesh_distance(grid.centres(ijk), mesh_index(scene.vertices, scene.faces, n_big=8))
    return out


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("which", ["toy", "overlap"])
@pytest.mark.parametrize("with_bounds", [False, True])
def test_inside_cells_equal_testing_every_centre(which, engine, with_bounds):
    scene, grid = _grid_of(which)
    col = collider(scene, engine)
    marked = mark_triangle_cells(scene.vertices, scene.faces, grid)
    # with clearance bounds, marked centres also take their neighbours' answers (less 1 mm: bounds)
    lower = np.maximum(_exact_near_surface(which) - 1e-3, 0) if with_bounds else None
    fast = inside_cells(col, grid, marked, lower)
    slow = _every_centre_inside(col, grid)
    on_face = (exact_clearance(grid.centres(np.argwhere(fast != slow))) < 1e-6) if (fast != slow).any() else []
    assert np.all(on_face), np.argwhere(fast != slow)[:5]
    assert fast.sum() > 100  # the solids are in there


def test_marked_cells_cover_the_surface_and_project_outside_triangles():
    grid = field_grid(np.array([[-2.0, -2.0, 0.0], [2.0, 2.0, 2.0]]), voxel=0.2)
    marked = mark_triangle_cells(SCENE.vertices, SCENE.faces, grid)
    pts, _ = trimesh.sample.sample_surface(SCENE.mesh, 20_000, seed=4)
    g = (pts - grid.origin) / grid.voxel
    inside_grid = np.all((g > -0.5) & (g < np.array(grid.shape) - 0.5), axis=1)
    ijk = np.rint(g[inside_grid]).astype(int)
    assert marked[tuple(ijk.T)].all()
    # a triangle wholly beyond the grid marks the boundary cells its box projects onto
    far = np.array([[10.0, 0.0, 1.0], [11.0, 0.0, 1.0], [10.0, 0.5, 1.0]])
    m = mark_triangle_cells(far, np.array([[0, 1, 2]]), grid)
    assert m.sum() > 0 and np.all(np.argwhere(m)[:, 0] == grid.shape[0] - 1)


@pytest.mark.parametrize("engine", ENGINES)
def test_field_bounds_surfaces_beyond_its_grid(engine):
    """A wall just outside the grid (the mesh is larger than the flight region) still bounds it."""
    b = SceneBuilder("walled")
    b.add(trimesh.creation.box((0.5, 0.5, 0.5), trimesh.transformations.translation_matrix((0, 0, 1))), object="box")
    wall, _ = quad((2.6, -3, 0), (0, 6, 0), (0, 0, 3))  # x = 2.6: beyond the grid of x <= 2 + 3 voxels
    b.add(wall, object="wall")
    scene = b.build(flight_bounds=np.array([[-2.0, -2.0, 0.0], [2.0, 2.0, 2.0]]))
    col = Collider(scene, engine)
    f = col.field_at(0.1)
    assert f.upper[0] < 2.6
    rng = np.random.default_rng(3)
    pts = f.origin + rng.random((4000, 3)) * (f.upper - f.origin)
    lb = f.lower_bound(pts)
    exact = trimesh.proximity.closest_point(scene.mesh, pts)[1]
    assert np.all(lb <= exact + 1e-9), np.max(lb - exact)
    near_wall = pts[:, 0] > 2.2
    assert np.any(near_wall & (lb > 0.05))  # and not vacuous there
