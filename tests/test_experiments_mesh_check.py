"""The soak's exact collision check (vlmplan.experiments.mesh_check) against trimesh's own queries,
which it must agree with while sharing none of their code."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from vlmplan.experiments.mesh_check import (check_trajectory, inside_solid, mesh_distance, mesh_index,
                                            point_triangle_distance)
from vlmplan.scenes import SceneBuilder
from vlmplan.trajectory import Trajectory

coords = st.floats(-3, 3, allow_nan=False, width=64)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(coords, coords, coords), min_size=4, max_size=4))
def test_point_triangle_distance_is_trimeshs(pts):
    p, a, b, c = (np.array([x]) for x in pts)
    tri = np.stack([a[0], b[0], c[0]])
    if np.linalg.norm(np.cross(tri[1] - tri[0], tri[2] - tri[0])) < 1e-6:
        return  # degenerate: trimesh's answer is not defined either
    ours = point_triangle_distance(p, a, b, c)[0]
    theirs = trimesh.triangles.closest_point(tri[None], p)[0]
    assert ours == pytest.approx(np.linalg.norm(theirs - p[0]), abs=1e-9)


@pytest.mark.parametrize("mesh", [trimesh.creation.icosphere(3), trimesh.creation.box((4, 1, 0.5)),
                                  trimesh.creation.annulus(1, 2, 1)])
def test_mesh_distance_is_exact_with_its_pruning(mesh):
    rng = np.random.default_rng(0)
    pts = rng.uniform(-3, 3, (400, 3))
    ours = mesh_distance(pts, mesh_index(mesh.vertices, mesh.faces, n_big=8))
    _, theirs, _ = trimesh.proximity.closest_point(mesh, pts)
    assert np.allclose(ours, theirs, atol=1e-9)


def _scene(mesh, solid=True):
    b = SceneBuilder("t")
    b.add(mesh, solid=solid)
    return b.build()


def test_inside_solid_is_parity_against_closed_parts_only():
    box = trimesh.creation.box((2, 2, 2))
    pts = np.array([[0, 0, 0], [0.9, 0.9, 0.9], [1.1, 0, 0], [5, 5, 5]])
    assert inside_solid(pts, _scene(box)).tolist() == [True, True, False, False]
    inverted = box.copy()
    inverted.invert()  # winding does not matter to parity
    assert inside_solid(pts, _scene(inverted)).tolist() == [True, True, False, False]
    assert not inside_solid(pts, _scene(box, solid=False)).any()  # a thin surface has no inside


def _line(a, b, duration: float = 4.0) -> Trajectory:
    """A straight cubic from a to b (one piece)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return Trajectory(np.array([[a + (b - a) * k / 3 for k in range(4)]]), np.array([duration]))


def test_check_trajectory_finds_a_pass_through_a_solid():
    scene = _scene(trimesh.creation.box((2, 2, 2)))
    ok = check_trajectory(scene, _line([-3, -3, 0], [3, -3, 0]), margin=0.5)
    assert ok.collisions == 0 and ok.below_margin == 0 and ok.min_clearance_m == pytest.approx(2.0)
    assert ok.spacing_m <= 0.5 / 4 + 1e-12 and not ok.start_inside
    bad = check_trajectory(scene, _line([-3, 0, 0], [3, 0, 0]), margin=0.5)
    assert bad.collisions > 0 and bad.min_clearance_m < bad.spacing_m
    near = check_trajectory(scene, _line([-3, -1.3, 0], [3, -1.3, 0]), margin=0.5)
    assert near.collisions == 0 and near.below_margin > 0  # no contact, but inside the promised margin
    inside = check_trajectory(scene, _line([-0.5, 0, 0], [0.5, 0, 0]), margin=0.1)
    assert inside.start_inside and inside.collisions == 1  # far from the walls, yet inside the solid
