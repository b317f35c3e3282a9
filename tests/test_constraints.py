"""vlmplan.constraints: the task's limits as the planner's stages use them, checked against
hand-computed geometry (a camera's footprint, a sphere's angle, a box's distance)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vlmplan as vp
from vlmplan.constraints import (Sensor, altitude_band, altitude_certificate, banded_scene, check_holds_fit,
                                 fenced_scene, fit_duration, limited_vehicle, poi_holds_s, standoff_ok,
                                 surface_distance_estimate_m)
from vlmplan.errors import ConfigError, TaskError
from vlmplan.geometry import collider
from vlmplan.relations import Box
from vlmplan.vehicles import get_vehicle

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import build_yard  # noqa: E402

BOX = Box(np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]]))


def test_gsd_is_the_camera_footprint_over_its_pixels():
    """A 90-degree horizontal view (tan 45 = 1) 1000 px wide sees 2 d metres across: at 10 m
    that is 2 cm per pixel, and 2 cm per pixel allows at most 10 m."""
    s = Sensor(width_px=1000, fov_y_deg=2 * math.degrees(math.atan(0.75)), aspect=4 / 3)
    assert s.tan_half_hfov == pytest.approx(1.0)
    assert s.gsd_cm_at(10.0) == pytest.approx(2.0)
    assert s.distance_for_gsd_m(2.0) == pytest.approx(10.0)


@given(st.floats(0.05, 0.9), st.floats(0.1, 20.0))
@settings(max_examples=60, deadline=None)
def test_fill_bound_is_where_the_sphere_spans_that_fraction(fill, radius):
    s = Sensor()
    d = s.distance_for_fill_m(fill, radius)
    assert float(s.fill_at(d, radius)) == pytest.approx(fill, rel=1e-6)
    assert float(s.fill_at(1.01 * d, radius)) < fill < float(s.fill_at(0.99 * d, radius))


def test_standoff_bounds_the_distance_to_the_located_box():
    poi = vp.POI("thing", "arbitrary", distance_m=(2.0, 5.0))
    pts = np.array([[2.5, 0, 1], [4.0, 0, 1], [6.5, 0, 1], [1.0, 1.0, 7.5]])  # box distances 1.5, 3, 5.5, 5.5
    assert standoff_ok(pts, BOX, poi).tolist() == [False, True, False, False]
    assert standoff_ok(pts, None, poi).all(), "before a box is located nothing is ruled out"
    assert standoff_ok(pts, BOX, vp.POI("thing", "arbitrary")).all(), "no standoff, no restriction"


def test_the_sampled_surface_is_used_and_outliers_outside_the_box_are_not():
    """A tapered object: the box corner is nearer than its surface; the mask points inside the
    box say how near the surface is, a bled point far outside the box does not count."""
    surface = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 2.0]])  # a thin pole on the box's axis
    bled = np.array([[3.9, 0.0, 1.0]])
    p = np.array([[4.0, 0.0, 1.0]])
    assert surface_distance_estimate_m(p, BOX)[0] == pytest.approx(3.0)
    assert surface_distance_estimate_m(p, BOX, surface)[0] == pytest.approx(math.hypot(4.0, 1.0))
    assert surface_distance_estimate_m(p, BOX, np.vstack([surface, bled]))[0] == pytest.approx(math.hypot(4.0, 1.0))
    poi = vp.POI("pole", "arbitrary", distance_m=(None, 3.5))
    assert standoff_ok(p, BOX, poi)[0] and not standoff_ok(p, BOX, poi, surface_m=surface)[0]


def test_an_upper_bound_on_a_large_sampled_surface_looks_at_its_nearest_points_not_a_share():
    """A wall sampled every 0.25 m over 40 x 10 m: a viewpoint 2 m in front of it is within 2.2 m
    by a handful of the nearest points, although 2% of the samples (130) spread over metres."""
    from vlmplan.constraints import NEAR_POINTS_MAX, NEAR_QUANTILE
    y, z = np.meshgrid(np.arange(-20.0, 20.0, 0.25), np.arange(0.0, 10.0, 0.25))
    wall = np.stack([np.zeros(y.size), y.ravel(), z.ravel()], axis=1)
    box = Box(np.array([[-0.1, -20.0, 0.0], [0.1, 20.0, 10.0]]))
    p = np.array([[2.0, 0.1, 5.1]])
    d = surface_distance_estimate_m(p, box, wall, NEAR_QUANTILE)[0]
    assert 2.0 <= d <= 2.2
    assert NEAR_QUANTILE * len(wall) > 10 * NEAR_POINTS_MAX, "the share alone would have counted far more points"
    stray = np.array([[0.1, 0.1, 5.1]])  # a stray point of a bled mask, in the box and nearer than the wall
    assert surface_distance_estimate_m(p, box, np.vstack([wall, stray]), NEAR_QUANTILE)[0] >= 2.0


def test_new_viewpoints_may_be_drawn_near_a_side_no_mask_covers():
    """Masks so far only of the box's -x face: a viewpoint 1 m off its +x face is 3 m from every
    mask point, so it does not serve a 'within 1.5 m' (the masks say so), but it is a place worth
    looking from (the filter for drawing new viewpoints measures to the box)."""
    from vlmplan.constraints import standoff_filter

    y, z = np.meshgrid(np.linspace(-1, 1, 9), np.linspace(0, 2, 9))
    west = np.stack([np.full(y.size, -1.0), y.ravel(), z.ravel()], axis=1)
    poi = vp.POI("thing", "arbitrary", distance_m=(None, 1.5))
    east = np.array([[2.0, 0.0, 1.0]])
    assert not standoff_ok(east, BOX, poi, surface_m=west)[0]
    assert standoff_filter(poi, BOX, Sensor(), west)(east)[0]
    assert not standoff_filter(poi, BOX, Sensor(), west)(np.array([[2.6, 0.0, 1.0]]))[0], "the box still bounds it"


def test_gsd_and_fill_restrict_like_their_distances():
    s = Sensor()
    gsd = vp.POI("thing", "arbitrary", gsd_cm=1.0)
    d = s.distance_for_gsd_m(1.0)
    assert standoff_ok(np.array([[1 + 0.99 * d, 0, 1], [1 + 1.01 * d, 0, 1]]), BOX, gsd, s).tolist() == [True, False]
    fill = vp.POI("thing", "arbitrary", fill=0.5)
    c = s.distance_for_fill_m(0.5, BOX.radius)
    centre = BOX.center
    pts = centre + np.array([[0.99 * c, 0, 0], [1.01 * c, 0, 0]])
    assert standoff_ok(pts, BOX, fill, s).tolist() == [True, False]


def test_holds_speed_and_flight_time():
    task = vp.Task((vp.POI("a", dwell_s=20.0), vp.POI("b")), (vp.POI("c", dwell_s=15.0),), max_speed_m_s=2.0,
                   max_duration_s=30.0)
    assert poi_holds_s(task) == {0: 20.0, 2: 15.0}
    quad = get_vehicle("quadrotor")
    assert limited_vehicle(quad, task).v_max == 2.0 and limited_vehicle(quad, task).a_max == quad.a_max
    assert limited_vehicle(quad, vp.Task((vp.POI("a"),), max_speed_m_s=1e3)) is quad
    with pytest.raises(TaskError, match="35 s in all.*30 s"):
        check_holds_fit(task)
    check_holds_fit(vp.Task((vp.POI("a", dwell_s=20.0),), max_duration_s=30.0))


def test_fit_duration_speeds_up_to_the_budget_or_names_the_shortest():
    task = vp.Task((vp.POI("a"),), max_duration_s=60.0)
    assert fit_duration(50.0, 0.5, task) == 1.0
    assert fit_duration(100.0, 0.5, task) == pytest.approx(0.6)
    with pytest.raises(TaskError, match="shortest .* is 80.0 s"):
        fit_duration(100.0, 0.8, task)
    assert fit_duration(1e6, 1.0, vp.Task((vp.POI("a"),))) == 1.0


def test_altitude_band_and_certificate():
    task = vp.Task((vp.POI("a"),), altitude_m=(None, 10.0))
    assert altitude_band(task, (1.0, 40.0), 0.5) == (1.0, 9.5)
    assert altitude_band(vp.Task((vp.POI("a"),)), (1.0, 40.0), 0.5) is None
    with pytest.raises(TaskError, match="no room"):
        altitude_band(vp.Task((vp.POI("a"),), altitude_m=(50.0, None)), (1.0, 40.0), 0.5)
    cp = np.zeros((3, 6, 3))
    cp[:, :, 2] = 5.0
    assert altitude_certificate(cp, task)
    cp[1, 2, 2] = 10.5
    assert not altitude_certificate(cp, task)
    floor = vp.Task((vp.POI("a"),), altitude_m=(4.0, None))
    cp[0, 0, 2] = 0.0  # take-off from below the floor
    assert not altitude_certificate(cp, floor) and altitude_certificate(cp, floor, skip_pieces=(0,))


def test_banded_and_fenced_scenes():
    """The band cuts the flight region (not below a take-off point); the fence adds planes the
    collider sees and the renderer's scene does not have."""
    scene = build_yard()  # flight region z 1-16 m
    task = vp.Task((vp.POI(scene.object_names[0]),), altitude_m=(None, 6.0))
    banded = banded_scene(scene, task, 0.5)
    assert banded.flight_bounds[1, 2] == pytest.approx(5.5) and banded.n_faces == scene.n_faces
    assert banded_scene(scene, vp.Task((vp.POI(scene.object_names[0]),)), 0.5) is scene
    fenced = fenced_scene(banded, task)
    assert fenced.n_faces == scene.n_faces + 2
    probe = np.array([[float(np.mean(banded.flight_bounds[:, 0])), float(np.mean(banded.flight_bounds[:, 1])), 5.8]])
    assert collider(fenced).clearance(probe)[0] == pytest.approx(0.2, abs=1e-3)
    floored = vp.Task((vp.POI(scene.object_names[0]),), altitude_m=(3.0, 6.0))
    low_home = np.array([0.0, 0.0, 1.0])
    assert banded_scene(scene, floored, 0.5, keep=(low_home,)).flight_bounds[0, 2] <= 1.0
    assert fenced_scene(banded, floored, keep=(low_home,)).n_faces == scene.n_faces + 2, "no floor under a take-off"


def test_a_bad_sensor_is_one_line():
    with pytest.raises(ConfigError, match="width_px"):
        Sensor(width_px=0)
    with pytest.raises(ConfigError, match="fov_y_deg"):
        Sensor(fov_y_deg=180.0)
