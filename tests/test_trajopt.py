"""Stage III: gradient, certificate soundness, limits, smoothness vs the initial curve and plain
interpolation, certification of the result, impossible inputs, time-optimal mode, vehicles."""

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from vlmplan.errors import ConfigError, TrajectoryError
from vlmplan.experiments.bench_trajopt import format_table, random_walk
from vlmplan.geometry import collider
from vlmplan.metrics import curvature
from vlmplan.scenes import SceneBuilder
from vlmplan.trajopt import TrajoptConfig, build_problem, certify, min_snap_through, optimize_trajectory
from vlmplan.vehicles import VEHICLES, Vehicle, get_vehicle, limit_ratios, time_scale_for_limits

MARGIN = 0.5
CFG = TrajoptConfig(vehicle="tello", margin=MARGIN)
# a zig-zag past a 4 x 4 x 6 m crate and a 1.5 m ball; the second segment runs 0.7 m from the crate
WAYPOINTS = np.array([[-6, -5, 0], [-5, 2.7, 1], [4, 2.7, 2], [5, -2, 1], [12, 0, 3], [12, 6, 4]], float)
IS_POI = np.array([0, 1, 0, 1, 0, 0], bool)


@pytest.fixture(scope="module")
def col():
    b = SceneBuilder("primitives")
    b.add(trimesh.creation.box((4, 4, 6)), object="crate")
    ball = trimesh.creation.icosphere(3, 1.5)
    ball.apply_translation((8, 3, 2))
    b.add(ball, object="ball")
    c = collider(b.build(flight_bounds=np.array([[-8, -7, -4], [14, 8, 6]])))
    _ = c.field
    return c


@pytest.fixture(scope="module")
def result(col):
    assert col.segments_free(WAYPOINTS[:-1], WAYPOINTS[1:], MARGIN).all()
    return optimize_trajectory(col, WAYPOINTS, IS_POI, CFG)


def smoothness(vel, acc, jerk, duration, n=4000):
    """(mean curvature over uniform time samples as vlmplan.metrics, integral of |jerk| dt)."""
    t = np.linspace(0.0, duration, n)
    v, a, j = vel(t), acc(t), jerk(t)
    speed = np.linalg.norm(v, axis=1)
    k = curvature(v, a, 1e-3 * np.trapezoid(speed, t) / duration)
    return float(np.nanmean(k)), float(np.trapezoid(np.linalg.norm(j, axis=1), t))


# ---- the cost ------------------------------------------------------------------------------------


def test_gradient_matches_finite_differences(col):
    prob = build_problem(col, WAYPOINTS, IS_POI, CFG)
    rng = np.random.default_rng(0)
    for _ in range(20):  # a point where every term, the collision penalty included, is active
        z = rng.normal(size=prob.n_var) * 0.4
        terms = prob.cost_terms(z)
        if terms["collision"] > 0:
            break
    assert all(terms[k] > 0 for k in ("snap", "collision", "waypoint", "control", "jerk")), terms
    f0, g = prob.cost_and_grad(z)
    assert g.shape == (prob.n_var,) and np.all(np.isfinite(g))
    live = np.flatnonzero(g != 0)
    dirs = [rng.normal(size=prob.n_var) for _ in range(5)] + [g / np.linalg.norm(g)]
    for j in rng.choice(live, 8, replace=False):
        e = np.zeros(prob.n_var)
        e[j] = 1.0
        dirs.append(e)
    eps = 1e-6
    for v in dirs:
        fd = (prob.cost(z + eps * v) - prob.cost(z - eps * v)) / (2 * eps)
        exact = float(g @ v)
        assert abs(fd - exact) <= 1e-5 * max(abs(exact), 1e-3 * np.linalg.norm(g) * np.linalg.norm(v)), (fd, exact)


def test_snap_reference_interpolates():
    T = np.array([2.0, 3.0, 2.5])
    wp = np.array([[0, 0, 0], [3, 1, 0], [5, 4, 1], [8, 4, 2.0]])
    snap, tr = min_snap_through(wp, T)
    assert snap > 0
    assert np.allclose(tr.position(tr.knot_times), wp, atol=1e-9)
    assert np.abs(tr.joint_jumps(3)).max() < 1e-8


# ---- the certificate -----------------------------------------------------------------------------

centre = st.tuples(st.floats(-4.5, 10.5), st.floats(-4.5, 5.0), st.floats(-3.5, 4.0))


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(c=centre, spread=st.floats(0.05, 2.0), seed=st.integers(0, 2 ** 31 - 1))
def test_certificate_is_sound(col, c, spread, seed):
    """Every sub-piece the certifier accepts keeps the margin on dense samples (exact distance)."""
    rng = np.random.default_rng(seed)
    cp = np.asarray(c) + rng.normal(size=(8, 3)) * spread
    cert = certify(col, cp[None], MARGIN, max_depth=3)
    if len(cert.piece) == 0:
        return
    u = np.linspace(0, 1, 12)
    for P in cert.control_points:
        pts = np.einsum("uk,kd->ud", _bern(u), P)
        assert np.all(col.clearance(pts) >= MARGIN - 1e-9)
        assert not col.inside(pts).any()
    if cert.ok:  # the halves cover the whole piece
        assert cert.u0[0] == 0 and cert.u1[-1] == 1 and np.allclose(cert.u1[:-1], cert.u0[1:])


def _bern(u):
    from vlmplan.trajectory import bernstein

    return bernstein(7, u)


def test_certificate_rejects_a_piece_through_an_obstacle(col):
    cp = np.linspace([-5, 0, 0], [5, 0, 0], 8)  # straight through the crate
    cert = certify(col, cp[None], MARGIN, max_depth=6)
    assert not cert.ok and list(cert.failed) == [0]
    cp = np.linspace([-5, -4, 0], [5, -4, 0], 8)  # 2 m beside it
    assert certify(col, cp[None], MARGIN, max_depth=6).ok


# ---- the optimised trajectory --------------------------------------------------------------------


def test_result_is_certified(col, result):
    tr = result.trajectory
    assert result.certified and result.min_clearance >= MARGIN
    # every piece of the returned curve passes the hull test by itself
    assert certify(col, tr.pieces, MARGIN, max_depth=0).ok
    t, p = tr.sample(n=3000)
    assert np.all(col.clearance(p) >= MARGIN) and not col.inside(p).any()
    assert result.min_clearance == pytest.approx(col.clearance(p).min(), abs=0.05)
    # C3 joints (by construction), rest at both ends, on the first and last waypoints
    scale = [np.abs(tr.derivative(t, k)).max() + 1e-9 for k in range(4)]
    assert np.all(tr.joint_jumps(3) <= 1e-7 * np.array(scale))
    assert np.allclose(tr.position(0.0), WAYPOINTS[0]) and np.allclose(tr.position(tr.duration), WAYPOINTS[-1])
    assert np.allclose(tr.velocity(np.array([0.0, tr.duration])), 0.0, atol=1e-9)
    # POI waypoints stay close (tight tolerance), poi_times are in order
    assert len(result.poi_times) == IS_POI.sum() and np.all(np.diff(result.poi_times) > 0)
    assert np.linalg.norm(tr.position(result.poi_times) - WAYPOINTS[IS_POI], axis=1).max() < 0.1
    assert result.iterations > 0 and len(result.cost_history) > 0 and result.n_pieces == tr.n_pieces
    terms = result.cost_terms
    assert terms["final"]["snap"] < terms["initial"]["snap"]


def test_limits_hold_on_samples(result):
    veh = VEHICLES["tello"]
    tr = result.trajectory
    t = np.linspace(0, tr.duration, 20001)
    speed = np.linalg.norm(tr.velocity(t), axis=1)
    acc = np.linalg.norm(tr.acceleration(t), axis=1)
    assert speed.max() <= veh.v_max * (1 + 1e-9) and acc.max() <= veh.a_max * (1 + 1e-9)
    assert speed.max() >= 0.9 * veh.v_max  # and the timing is not needlessly slow
    assert result.max_speed == pytest.approx(speed.max(), rel=1e-3)


def test_smoother_than_initial_and_plain_interpolation(col, result, record_property):
    tr = result.trajectory
    k_opt, j_opt = smoothness(tr.velocity, tr.acceleration, tr.jerk, tr.duration)
    ini = result.initial
    k_ini, j_ini = smoothness(ini.velocity, ini.acceleration, ini.jerk, ini.duration)
    assert k_opt < k_ini and j_opt < j_ini
    # the waypoints smoothed by plain interpolation with the same timing (times of closest approach).
    # A vehicle starts and ends in hover (zero acceleration), so the acceleration steps these curves
    # ask for (at the ends; at every waypoint for the C1 Catmull-Rom) count as jerk impulses |Delta a|.
    tw = result.waypoint_times
    cs = CubicSpline(tw, WAYPOINTS, bc_type="clamped")
    k_cs, j_cs = smoothness(cs.derivative(1), cs.derivative(2), cs.derivative(3), tr.duration)
    j_cs += np.linalg.norm(cs(0.0, 2)) + np.linalg.norm(cs(tr.duration, 2))
    tang = np.zeros_like(WAYPOINTS)
    tang[1:-1] = (WAYPOINTS[2:] - WAYPOINTS[:-2]) / (tw[2:] - tw[:-2])[:, None]
    cr = CubicHermiteSpline(tw, WAYPOINTS, tang)
    k_cr, j_cr = smoothness(cr.derivative(1), cr.derivative(2), cr.derivative(3), tr.duration)
    j_cr += sum(np.linalg.norm(cr(t, 2, extrapolate=True) - cr(t - 1e-9, 2)) for t in tw[1:-1])
    j_cr += np.linalg.norm(cr(0.0, 2)) + np.linalg.norm(cr(tr.duration, 2))
    assert k_opt < k_cs and j_opt < j_cs, (k_opt, k_cs, j_opt, j_cs)
    assert k_opt < k_cr and j_opt < j_cr, (k_opt, k_cr, j_opt, j_cr)
    # does plain interpolation keep the margin? (part of the story; it is not certified either way)
    ts = np.linspace(0, tr.duration, 4000)
    for name, curve in (("cubic_spline", cs), ("catmull_rom", cr)):
        clr = float(col.clearance(curve(ts)).min())
        collides = bool(clr < MARGIN or col.inside(curve(ts)).any())
        record_property(f"{name}_min_clearance_m", round(clr, 3))
        record_property(f"{name}_violates_margin", collides)
        print(f"{name}: min clearance {clr:.3f} m, {'VIOLATES' if collides else 'keeps'} the {MARGIN} m margin; "
              f"trajopt: {result.min_clearance:.3f} m, certified")


def test_control_initial_and_time_optimal(col, result):
    ctl = optimize_trajectory(col, WAYPOINTS, IS_POI, TrajoptConfig(vehicle="tello", margin=MARGIN, initial="control"))
    assert ctl.certified and ctl.initial_kind == "control" and ctl.min_clearance >= MARGIN
    assert certify(col, ctl.trajectory.pieces, MARGIN, max_depth=0).ok
    fast = optimize_trajectory(col, WAYPOINTS, IS_POI, TrajoptConfig(vehicle="tello", margin=MARGIN, time_optimal=True))
    assert fast.certified and certify(col, fast.trajectory.pieces, MARGIN, max_depth=0).ok
    assert fast.trajectory.duration < 0.97 * result.trajectory.duration
    r = limit_ratios(fast.trajectory, VEHICLES["tello"], 64)
    assert r[:, 0].max() <= 1.0 and r[:, 1].max() <= 1.0
    assert fast.trajectory.joint_jumps(3)[:, 1:].max() <= 1e-6


def test_impossible_inputs_raise(col):
    inside = WAYPOINTS.copy()
    inside[2] = [0.0, 0.0, 0.0]  # in the crate
    with pytest.raises(TrajectoryError, match="inside an obstacle"):
        optimize_trajectory(col, inside, IS_POI, CFG)
    through = np.array([[-5.0, 0, 0], [5.0, 0, 0]])  # both ends free, the segment crosses the crate
    with pytest.raises(TrajectoryError, match="cannot certify the straight segment"):
        optimize_trajectory(col, through, np.zeros(2, bool), CFG)
    with pytest.raises(TrajectoryError, match="inside an obstacle"):  # a single waypoint must be free too
        optimize_trajectory(col, np.zeros((1, 3)), np.ones(1, bool), CFG)
    with pytest.raises(TrajectoryError):
        optimize_trajectory(col, WAYPOINTS, IS_POI[:3], CFG)
    with pytest.raises(TrajectoryError):
        optimize_trajectory(col, np.zeros((0, 3)), np.zeros(0, bool), CFG)
    with pytest.raises(ConfigError):
        TrajoptConfig(degree=5, continuity=3)


def test_a_single_waypoint_is_a_certified_hover(col):
    res = optimize_trajectory(col, WAYPOINTS[:1], np.ones(1, bool), CFG)
    tr = res.trajectory
    assert res.certified and res.min_clearance >= MARGIN and tr.duration == CFG.hover_s > 0
    t = np.linspace(0.0, tr.duration, 50)
    np.testing.assert_allclose(tr.position(t), np.repeat(WAYPOINTS[:1], 50, axis=0), rtol=0, atol=1e-12)
    assert not tr.velocity(t).any() and not tr.jerk(t).any() and tr.arc_length() == 0.0
    assert res.max_speed == 0.0 and res.iterations == 0 and "hover" in res.notes[0]
    assert res.waypoint_times.tolist() == [tr.duration / 2] and res.poi_times.tolist() == [tr.duration / 2]
    # waypoints that all coincide are the same hover, for as long as the config says
    same = optimize_trajectory(col, np.repeat(WAYPOINTS[:1], 3, axis=0), np.array([False, True, False]),
                               TrajoptConfig(vehicle="tello", margin=MARGIN, hover_s=5.0))
    assert same.trajectory.duration == 5.0 and same.poi_times.tolist() == [2.5] and len(same.waypoint_times) == 3
    with pytest.raises(TrajectoryError, match="single point"):
        build_problem(col, WAYPOINTS[:1], np.ones(1, bool), CFG)
    with pytest.raises(ConfigError, match="hover_s"):
        TrajoptConfig(hover_s=0.0)


# ---- vehicles, timing, bench helpers -------------------------------------------------------------


def test_vehicles_and_uniform_time_scaling(result):
    assert set(VEHICLES) == {"tello", "quadrotor", "rov"}
    assert get_vehicle("rov").a_max == 0.3 and get_vehicle(VEHICLES["tello"]) is VEHICLES["tello"]
    with pytest.raises(ConfigError, match="presets"):
        get_vehicle("blimp")
    with pytest.raises(ConfigError):
        Vehicle("bad", v_max=0.0, a_max=1.0)
    tr = result.trajectory
    jv = Vehicle("jerky", v_max=10.0, a_max=10.0, j_max=0.01)
    s = time_scale_for_limits(tr, jv, 1.0)
    assert np.nanmax(limit_ratios(tr.time_scaled(s), jv)[:, 2]) == pytest.approx(1.0, rel=1e-9)
    assert s > 1


def test_random_walk_and_table(col):
    wp = random_walk(col, 5, MARGIN, seed=3, step=4.0)
    assert wp.shape == (5, 3) and col.segments_free(wp[:-1], wp[1:], MARGIN).all()
    row = {"scene": "s", "waypoints": 5, "variables": 60, "compile_s": 1.0, "grad_ms": 0.5, "optimize_s": 0.2,
           "iterations": 10, "evaluations": 12, "pieces": 9, "min_clearance_m": 1.0, "margin_m": 0.5,
           "duration_s": 10.0, "length_m": 20.0, "certified": True}
    assert "cost+grad ms" in format_table([row])
