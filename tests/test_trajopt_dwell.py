"""Flights that stop (vlmplan.trajopt.optimize_with_dwells): legs rest to rest, joined by hovers."""

from __future__ import annotations

import numpy as np
import pytest

from vlmplan.errors import TrajectoryError
from vlmplan.geometry import collider
from vlmplan.trajopt import TrajoptConfig, hover_piece, optimize_trajectory, optimize_with_dwells

CFG = TrajoptConfig(vehicle="quadrotor", margin=0.3, max_iterations=60)


@pytest.fixture(scope="module")
def col(toy_scene):
    return collider(toy_scene)


def _free_polyline(col, toy_scene):
    """A square 1.5 m above the toy objects, inside the distance field's region."""
    z = 3.5
    wps = np.array([[-3.0, -3.0, z], [3.0, -3.0, z], [3.0, 3.0, z], [-3.0, 3.0, z]])
    assert col.points_free(wps, 1.0).all()
    return wps


def test_a_hover_in_the_middle(col, toy_scene):
    wps = _free_polyline(col, toy_scene)
    dwell = np.array([0.0, 4.0, 0.0, 0.0])
    r = optimize_with_dwells(col, wps, np.array([0, 1, 1, 0], bool), dwell, CFG)
    tr = r.trajectory
    assert r.certified and r.min_clearance >= CFG.margin - 1e-9
    t1 = r.waypoint_times[1]
    hold = np.linspace(t1, t1 + 4.0, 9)
    np.testing.assert_allclose(tr.position(hold), np.repeat(wps[1][None], 9, axis=0), atol=1e-9)
    assert np.abs(tr.velocity(hold)).max() < 1e-9
    # continuity is kept at every joint: position, velocity, acceleration, jerk
    assert tr.joint_jumps(3).max() < 1e-6
    np.testing.assert_allclose(tr.position(r.waypoint_times), wps, atol=0.2)
    assert r.waypoint_times[2] >= t1 + 4.0 - 1e-9 and tr.duration > 4.0
    np.testing.assert_array_equal(r.dwell_s, dwell)


def test_the_legs_are_the_plain_optimiser_and_the_hover_adds_its_time(col, toy_scene):
    wps = _free_polyline(col, toy_scene)
    a = optimize_trajectory(col, wps[:2], np.array([0, 1], bool), CFG)
    b = optimize_trajectory(col, wps[1:], np.array([1, 0, 0], bool), CFG)
    r = optimize_with_dwells(col, wps, np.array([0, 1, 0, 0], bool), np.array([0, 2.5, 0, 0]), CFG)
    assert r.trajectory.duration == pytest.approx(a.trajectory.duration + 2.5 + b.trajectory.duration)
    assert r.trajectory.arc_length() == pytest.approx(a.trajectory.arc_length() + b.trajectory.arc_length(), rel=1e-9)


def test_no_dwell_is_the_plain_optimiser(col, toy_scene):
    wps = _free_polyline(col, toy_scene)
    poi = np.array([0, 1, 1, 0], bool)
    a = optimize_trajectory(col, wps, poi, CFG)
    b = optimize_with_dwells(col, wps, poi, np.zeros(4), CFG)
    np.testing.assert_array_equal(a.trajectory.control_points, b.trajectory.control_points)


def test_a_single_waypoint_is_a_pure_hover(col, toy_scene):
    p = _free_polyline(col, toy_scene)[:1]
    r = optimize_with_dwells(col, p, np.array([True]), np.array([5.0]), CFG)
    assert r.trajectory.duration == pytest.approx(5.0) and r.trajectory.arc_length() == 0.0 and r.certified


def test_bad_dwells_and_blocked_hovers_raise(col, toy_scene):
    wps = _free_polyline(col, toy_scene)
    with pytest.raises(TrajectoryError, match="dwell"):
        optimize_with_dwells(col, wps, np.zeros(4, bool), np.array([0, -1.0, 0, 0]), CFG)
    with pytest.raises(TrajectoryError, match="disagree"):
        optimize_with_dwells(col, wps, np.zeros(4, bool), np.zeros(3), CFG)
    inside = toy_scene.objects[0].center
    with pytest.raises(TrajectoryError):
        optimize_with_dwells(col, inside[None], np.array([True]), np.array([2.0]), CFG)


def test_hover_piece_is_constant():
    h = hover_piece(np.array([1.0, 2.0, 3.0]), 2.0, 7)
    assert h.duration == 2.0 and h.degree == 7
    np.testing.assert_allclose(h.position(np.linspace(0, 2, 5)), [[1, 2, 3]] * 5)
