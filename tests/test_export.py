"""Exporters against their formats' rules: CSV, QGroundControl .plan (MAVLink), DJI Tello SDK."""

from __future__ import annotations

import csv
import io
import json
import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vlmplan.errors import ExportError, VlmplanError
from vlmplan.export import (
    direction_from_heading_pitch,
    export_plan,
    flight_points,
    geodetic_to_local,
    local_to_geodetic,
    tello_replay,
    to_csv,
    to_qgc,
    to_tello,
    heading_pitch,
)

ORIGIN = (47.397, 8.545, 488.0)
VALID_COMMANDS = {16, 20, 21, 22, 178, 195, 197, 205, 1000}
POSITIONAL = {16, 21, 22, 195}
ITEM_KEYS = {"autoContinue", "command", "doJumpId", "frame", "params", "type"}


# ------------------------------------------------------------------------------ synthetic plans


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def make_plan(positions: np.ndarray, t: np.ndarray, directions: np.ndarray,
              visits: list[tuple[str, int, list[float] | None]]) -> dict:
    """A version-1 plan dict; visits are (poi, sample index, look_at or None)."""
    waypoints = [{"position": positions[0].tolist(), "poi": None, "look_at": None}]
    for poi, k, look in visits:
        waypoints.append({"position": positions[k].tolist(), "poi": poi, "look_at": look})
    waypoints.append({"position": positions[-1].tolist(), "poi": None, "look_at": None})
    return {
        "version": 1,
        "scene": {"name": "synthetic", "up": "z", "units": "m"},
        "request": "inspect the tower base, then its top, then the buoy",
        "task": {"ordered": [{"name": p, "relation": "in_front"} for p, _, _ in visits], "unordered": []},
        "config": {},
        "waypoints": waypoints,
        "visits": [{"poi": p, "t": float(t[k]), "position": positions[k].tolist()} for p, k, _ in visits],
        "trajectory": {"t": t.tolist(), "position": positions.tolist(), "direction": directions.tolist()},
        "metrics": {},
        "vlm": {"backend": "oracle", "calls": 0},
    }


def helix_plan(n: int = 600, radius: float = 3.0, turns: float = 1.5, z0: float = 2.0,
               climb: float = 3.0, duration: float = 60.0) -> dict:
    """A climbing helix around a tower at the origin, camera looking at the axis and slightly down."""
    t = np.linspace(0.0, duration, n)
    th = 2 * np.pi * turns * t / duration
    pos = np.stack([radius * np.cos(th), radius * np.sin(th), z0 + climb * t / duration], axis=1)
    direction = _unit(np.stack([-pos[:, 0], -pos[:, 1], np.full(n, -1.0)], axis=1))
    visits = [("tower_base", n // 4, [0.0, 0.0, 0.0]),
              ("tower_top", n // 2, [0.0, 0.0, 5.0]),
              ("buoy", (3 * n) // 4, None)]
    return make_plan(pos, t, direction, visits)


def polyline_plan(corners: np.ndarray, visit_at: list[int], samples_per_leg: int = 30,
                  speed: float = 1.0) -> dict:
    """A piecewise-linear plan through corners; visits at the given corner indices (looking north-down)."""
    pos = [corners[0]]
    for a, b in zip(corners[:-1], corners[1:]):
        for u in np.linspace(0, 1, samples_per_leg + 1)[1:]:
            pos.append(a + u * (b - a))
    pos = np.array(pos)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
    t = s / speed + np.arange(len(s)) * 1e-3  # strictly increasing even on zero-length legs
    direction = _unit(np.tile([0.0, 1.0, -0.3], (len(pos), 1)))
    visits = [(f"poi{j}", c * samples_per_leg, (corners[c] + [0.0, 2.0, -0.5]).tolist())
              for j, c in enumerate(visit_at)]
    return make_plan(pos, t, direction, visits)


def dist_to_polyline(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """(m,) distance of each point to the polyline (n, 3)."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    out = []
    for p in np.atleast_2d(points):
        u = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0, 1)
        out.append(np.min(np.linalg.norm(a + u[:, None] * ab - p, axis=1)))
    return np.array(out)


# ------------------------------------------------------------------------------ independent geodesy

A, F = 6378137.0, 1 / 298.257223563
E2 = F * (2 - F)


def _lla_to_ecef(lat: float, lon: float, h: float) -> np.ndarray:
    la, lo = math.radians(lat), math.radians(lon)
    n = A / math.sqrt(1 - E2 * math.sin(la) ** 2)
    return np.array([(n + h) * math.cos(la) * math.cos(lo), (n + h) * math.cos(la) * math.sin(lo),
                     (n * (1 - E2) + h) * math.sin(la)])


def _ecef_to_lla(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x, y, z = X[:, 0], X[:, 1], X[:, 2]
    p = np.hypot(x, y)
    lat = np.arctan2(z, p * (1 - E2))
    for _ in range(10):
        n = A / np.sqrt(1 - E2 * np.sin(lat) ** 2)
        h = p / np.cos(lat) - n
        lat = np.arctan2(z, p * (1 - E2 * n / (n + h)))
    return np.degrees(lat), np.degrees(np.arctan2(y, x)), h


def enu_to_lla_exact(enu: np.ndarray, lat0: float, lon0: float, h0: float):
    """Exact tangent-plane ENU -> ECEF -> geodetic (iterative latitude)."""
    la, lo = math.radians(lat0), math.radians(lon0)
    e = np.array([-math.sin(lo), math.cos(lo), 0.0])
    n = np.array([-math.sin(la) * math.cos(lo), -math.sin(la) * math.sin(lo), math.cos(la)])
    u = np.array([math.cos(la) * math.cos(lo), math.cos(la) * math.sin(lo), math.sin(la)])
    X = _lla_to_ecef(lat0, lon0, h0) + enu[:, :1] * e + enu[:, 1:2] * n + enu[:, 2:3] * u
    return _ecef_to_lla(X)


def haversine_m(lat1, lon1, lat2, lon2, r: float = 6371008.8) -> np.ndarray:
    p1, p2 = np.radians(lat1), np.radians(lat2)
    a = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(np.radians(lon2 - lon1) / 2) ** 2
    return 2 * r * np.arcsin(np.sqrt(a))


# ------------------------------------------------------------------------------ yaw / pitch


@pytest.mark.parametrize("d, yaw, pitch", [
    ((0, 1, 0), 0, 0), ((1, 0, 0), 90, 0), ((0, -1, 0), 180, 0), ((-1, 0, 0), 270, 0),
    ((1, 1, 0), 45, 0), ((-1, 1, 0), 315, 0), ((0, 1, -1), 0, -45), ((0, 0, -1), 0, -90),
    ((0, 0, 2), 0, 90), ((0, 3, math.sqrt(3) * 3), 0, 60),
])
def test_yaw_pitch_hand_cases(d, yaw, pitch):
    y, p = heading_pitch(np.array([d], float))
    assert y.shape == (1,) and p.shape == (1,)
    assert y[0] == pytest.approx(yaw, abs=1e-9)
    assert p[0] == pytest.approx(pitch, abs=1e-9)


def test_yaw_is_in_0_360_for_directions_just_west_of_north():
    y, _ = heading_pitch(np.array([[-1e-18, 1.0, 0.0], [-1e-9, 1.0, 0.0]]))
    assert np.all((y >= 0) & (y < 360))


unit_like = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 3).filter(lambda v: math.dist(v, (0, 0, 0)) > 1e-3)


@given(st.lists(unit_like, min_size=1, max_size=20))
def test_direction_yaw_pitch_direction_round_trip(vs):
    d = np.array(vs)
    yaw, pitch = heading_pitch(d)
    assert np.all((yaw >= 0) & (yaw < 360)) and np.all((pitch >= -90) & (pitch <= 90))
    np.testing.assert_allclose(direction_from_heading_pitch(yaw, pitch), _unit(d), atol=1e-9)


@given(st.floats(0, 359.999), st.floats(-89, 89))
def test_yaw_pitch_direction_yaw_pitch_round_trip(yaw, pitch):
    y, p = heading_pitch(direction_from_heading_pitch(yaw, pitch)[None])
    assert abs(((y[0] - yaw + 180) % 360) - 180) < 1e-7
    assert p[0] == pytest.approx(pitch, abs=1e-7)


def test_yaw_pitch_rejects_bad_input():
    with pytest.raises(ExportError):
        heading_pitch(np.zeros((2, 3)))
    with pytest.raises(ExportError):
        heading_pitch(np.ones((2, 2)))


# ------------------------------------------------------------------------------ CSV


def test_csv_parses_and_matches_samples():
    plan = helix_plan()
    text = to_csv(plan)
    assert text.splitlines()[0] == "t,x,y,z,yaw_deg,pitch_deg"
    rows = list(csv.DictReader(io.StringIO(text)))
    tr = plan["trajectory"]
    assert len(rows) == len(tr["t"])
    got = np.array([[float(r[k]) for k in ("t", "x", "y", "z", "yaw_deg", "pitch_deg")] for r in rows])
    np.testing.assert_allclose(got[:, 0], tr["t"], atol=1e-6)
    np.testing.assert_allclose(got[:, 1:4], tr["position"], atol=1e-6)
    yaw, pitch = heading_pitch(np.array(tr["direction"]))
    np.testing.assert_allclose(got[:, 4], yaw, atol=1e-4)
    np.testing.assert_allclose(got[:, 5], pitch, atol=1e-4)
    # Camera looks at the tower axis from (r cos th, r sin th): heading of (-cos th, -sin th).
    np.testing.assert_allclose(got[:, 5], -math.degrees(math.atan2(1, 3)), atol=1e-3)


# ------------------------------------------------------------------------------ geodesy


@pytest.mark.parametrize("lat0", [-80.0, -33.9, 0.0, 47.397, 64.1, 80.0])
def test_local_to_geodetic_matches_exact_ecef_within_1km(lat0):
    rng = np.random.default_rng(int(lat0 * 10) % 1000)
    ang, r = rng.uniform(0, 2 * np.pi, 2000), 1000 * np.sqrt(rng.uniform(0, 1, 2000))
    enu = np.stack([r * np.sin(ang), r * np.cos(ang), np.zeros_like(r)], axis=1)
    enu[:4, :2] = [[1000, 0], [0, 1000], [707.1, 707.1], [-707.1, -707.1]]
    lat, lon, _ = enu_to_lla_exact(enu, lat0, -122.1, 40.0)
    got = local_to_geodetic(enu, (lat0, -122.1, 40.0))
    err = haversine_m(got[:, 0], got[:, 1], lat, lon)
    assert err.max() < 0.01  # documented: < 1 mm; the brief's bound is 0.1 m
    np.testing.assert_allclose(geodetic_to_local(got, (lat0, -122.1, 40.0)), enu, atol=1e-6)


def test_geodetic_altitude_and_distance_scale():
    g = local_to_geodetic(np.array([[0, 0, 0], [0, 0, 12.5], [100, 0, 0], [0, 100, 0]], float), ORIGIN)
    assert g[0].tolist() == pytest.approx(list(ORIGIN))
    assert g[1, 2] == pytest.approx(ORIGIN[2] + 12.5)
    assert haversine_m(ORIGIN[0], ORIGIN[1], g[2, 0], g[2, 1]) == pytest.approx(100, rel=5e-3)  # sphere vs ellipsoid
    assert haversine_m(ORIGIN[0], ORIGIN[1], g[3, 0], g[3, 1]) == pytest.approx(100, rel=5e-3)  # sphere vs ellipsoid
    assert g[2, 1] > ORIGIN[1] and g[3, 0] > ORIGIN[0]  # east = +lon, north = +lat


def test_longitude_wraps_at_antimeridian():
    g = local_to_geodetic(np.array([[1000.0, 0, 0]]), (10.0, 179.999, 0.0))
    assert -180 <= g[0, 1] < -179.99
    np.testing.assert_allclose(geodetic_to_local(g, (10.0, 179.999, 0.0)), [[1000, 0, 0]], atol=1e-6)


# ------------------------------------------------------------------------------ QGroundControl


def _nav_waypoints(plan_json: dict) -> list[dict]:
    return [it for it in plan_json["mission"]["items"] if it["command"] == 16]


def test_qgc_structure_follows_plan_format():
    qgc = to_qgc(helix_plan(), origin=ORIGIN)
    json.dumps(qgc, allow_nan=False)  # strict JSON: NaN must appear as null
    assert qgc["fileType"] == "Plan" and qgc["version"] == 1 and qgc["groundStation"] == "QGroundControl"
    assert qgc["geoFence"] == {"circles": [], "polygons": [], "version": 2}
    assert qgc["rallyPoints"] == {"points": [], "version": 2}
    m = qgc["mission"]
    assert {"version", "firmwareType", "vehicleType", "cruiseSpeed", "hoverSpeed", "items",
            "plannedHomePosition"} <= set(m)
    assert m["version"] == 2 and m["firmwareType"] == 12 and m["vehicleType"] == 2
    assert len(m["plannedHomePosition"]) == 3
    items = m["items"]
    assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
    for it in items:
        assert set(it) == ITEM_KEYS and it["type"] == "SimpleItem" and it["autoContinue"] is True
        assert it["command"] in VALID_COMMANDS
        assert len(it["params"]) == 7
        assert all(p is None or (isinstance(p, float) and math.isfinite(p)) for p in it["params"])
        assert it["frame"] == (3 if it["command"] in POSITIONAL else 2)
    assert items[0]["command"] == 22
    assert items[-1]["command"] == 20
    for it in _nav_waypoints(qgc):
        assert it["params"][3] is None or 0 <= it["params"][3] < 360


def test_qgc_options_firmware_and_land():
    assert to_qgc(helix_plan(), origin="47.397,8.545,488") == to_qgc(helix_plan(), origin=ORIGIN)
    qgc = to_qgc(helix_plan(), origin=ORIGIN, firmware="ardupilot", end="land")
    assert qgc["mission"]["firmwareType"] == 3
    last = qgc["mission"]["items"][-1]
    assert last["command"] == 21 and last["frame"] == 3 and last["params"][6] == 0
    end = np.array(helix_plan()["trajectory"]["position"][-1])
    back = geodetic_to_local(np.array([last["params"][4:7]]), ORIGIN)[0]
    np.testing.assert_allclose(back[:2], end[:2], atol=0.01)


def test_qgc_positions_round_trip_to_the_trajectory():
    plan = helix_plan()
    path = np.array(plan["trajectory"]["position"])
    qgc = to_qgc(plan, origin=ORIGIN, waypoint_spacing_m=1.0)
    items = qgc["mission"]["items"]
    pos_items = [it for it in items if it["command"] in (16, 22)]
    lla = np.array([it["params"][4:7] for it in pos_items])
    # Independent check: every coordinate lies within the path's horizontal reach of the origin.
    reach = np.linalg.norm(path[:, :2], axis=1).max()
    assert np.all(haversine_m(ORIGIN[0], ORIGIN[1], lla[:, 0], lla[:, 1]) <= reach + 0.5)
    # Inverse: alt is metres above home (home_z_m = 0), i.e. the local z.
    local = geodetic_to_local(np.column_stack([lla[:, :2], lla[:, 2] + ORIGIN[2]]), ORIGIN)
    assert dist_to_polyline(local, path).max() < 0.1
    np.testing.assert_allclose(local[0], path[0], atol=0.01)  # take-off above the first sample
    np.testing.assert_allclose(local[-1], path[-1], atol=0.01)  # last waypoint at the end
    wp = local[1:]
    steps = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    assert steps.max() <= 1.0 + 1e-6
    home = qgc["mission"]["plannedHomePosition"]
    np.testing.assert_allclose(geodetic_to_local(np.array([home]), ORIGIN)[0], [path[0, 0], path[0, 1], 0.0],
                               atol=0.01)
    assert pos_items[0]["params"][6] == pytest.approx(path[0, 2], abs=1e-3)


def test_qgc_home_z_shifts_relative_altitudes():
    plan = helix_plan()
    a = to_qgc(plan, origin=ORIGIN)["mission"]["items"]
    b = to_qgc(plan, origin=ORIGIN, home_z_m=1.5)["mission"]["items"]
    for ia, ib in zip(a, b):
        if ia["command"] in (16, 22, 195):
            assert ib["params"][6] == pytest.approx(ia["params"][6] - 1.5, abs=2e-3)


def test_qgc_visits_have_waypoints_roi_and_gimbal_items():
    plan = helix_plan()
    qgc = to_qgc(plan, origin=ORIGIN, poi_hold_s=3.0)
    items = qgc["mission"]["items"]
    to_local = lambda it: geodetic_to_local(  # noqa: E731
        np.array([[it["params"][4], it["params"][5], it["params"][6] + ORIGIN[2]]]), ORIGIN)[0]
    holds = [i for i, it in enumerate(items) if it["command"] == 16 and it["params"][0] == 3.0]
    assert len(holds) == len(plan["visits"])
    looks = {w["poi"]: w["look_at"] for w in plan["waypoints"] if w["poi"]}
    for i, visit in zip(holds, plan["visits"]):
        np.testing.assert_allclose(to_local(items[i]), visit["position"], atol=0.01)
        if looks[visit["poi"]] is not None:
            assert items[i - 1]["command"] == 195
            np.testing.assert_allclose(to_local(items[i - 1]), looks[visit["poi"]], atol=0.01)
            assert items[i + 1]["command"] == 197
        else:
            assert items[i - 1]["command"] == 1000 and items[i + 1]["command"] != 197
            k = plan["trajectory"]["t"].index(visit["t"])
            _, pitch = heading_pitch(np.array([plan["trajectory"]["direction"][k]]))
            assert items[i - 1]["params"][0] == pytest.approx(pitch[0], abs=0.01)
        k = plan["trajectory"]["t"].index(visit["t"])
        yaw, _ = heading_pitch(np.array([plan["trajectory"]["direction"][k]]))
        assert items[i]["params"][3] == pytest.approx(yaw[0], abs=0.01)
    n_roi = sum(1 for v in looks.values() if v is not None)
    assert sum(it["command"] == 195 for it in items) == n_roi
    assert sum(it["command"] == 197 for it in items) == n_roi
    mount = to_qgc(plan, origin=ORIGIN, gimbal="mount_control")["mission"]["items"]
    assert [it["params"][6] for it in mount if it["command"] == 205] == [2.0]
    none = to_qgc(plan, origin=ORIGIN, gimbal="none")["mission"]["items"]
    assert not any(it["command"] in (205, 1000) for it in none)


def test_qgc_speed_default_and_override():
    plan = helix_plan()
    path = np.array(plan["trajectory"]["position"])
    mean = np.linalg.norm(np.diff(path, axis=0), axis=1).sum() / plan["trajectory"]["t"][-1]
    qgc = to_qgc(plan, origin=ORIGIN)
    assert qgc["mission"]["hoverSpeed"] == pytest.approx(mean, abs=1e-3)
    change = [it for it in qgc["mission"]["items"] if it["command"] == 178]
    assert len(change) == 1 and change[0]["params"][1] == pytest.approx(mean, abs=1e-3)
    assert to_qgc(plan, origin=ORIGIN, cruise_speed_m_s=3.0)["mission"]["cruiseSpeed"] == 3.0


def test_flight_points_include_visits_and_ends():
    plan = helix_plan()
    pts = flight_points(plan, 0.7)
    path = np.array(plan["trajectory"]["position"])
    np.testing.assert_allclose(pts[0].position, path[0])
    np.testing.assert_allclose(pts[-1].position, path[-1])
    assert [p.poi for p in pts if p.poi] == [v["poi"] for v in plan["visits"]]
    pos = np.array([p.position for p in pts])
    assert np.linalg.norm(np.diff(pos, axis=0), axis=1).max() <= 0.7 + 1e-9
    assert dist_to_polyline(pos, path).max() < 1e-6


# ------------------------------------------------------------------------------ Tello

GO = re.compile(r"^go (-?\d+) (-?\d+) (-?\d+) (\d+)$")
ROT = re.compile(r"^(cw|ccw) (\d+)$")


def check_tello_grammar(cmds: list[str]) -> None:
    """Every command is SDK grammar and within the SDK's limits."""
    assert cmds[:2] == ["command", "takeoff"] and cmds[-1] == "land"
    for c in cmds[2:-1]:
        if m := GO.match(c):
            xyz = [int(m[i]) for i in (1, 2, 3)]
            assert all(-500 <= v <= 500 for v in xyz), c
            assert max(abs(v) for v in xyz) >= 20, c
            assert 10 <= int(m[4]) <= 100, c
        elif m := ROT.match(c):
            assert 1 <= int(m[2]) <= 360, c
        else:
            raise AssertionError(f"not a Tello SDK command: {c!r}")


def _start(plan: dict, cmds_yaw: float | None = None) -> tuple[np.ndarray, float]:
    p0 = np.array(plan["trajectory"]["position"][0])
    yaw = heading_pitch(np.array([plan["trajectory"]["direction"][0]]))[0][0] if cmds_yaw is None else cmds_yaw
    return p0, float(yaw)


@pytest.mark.parametrize("heading", ["poi", "fixed"])
def test_tello_commands_valid_and_replay_follows_the_path(heading):
    plan = helix_plan()
    cmds = to_tello(plan, speed_cm_s=40, heading=heading)
    check_tello_grammar(cmds)
    assert all(c.endswith(" 40") for c in cmds if c.startswith("go "))
    p0, yaw0 = _start(plan)
    replay = tello_replay(cmds, p0, yaw0)
    path = np.array(plan["trajectory"]["position"])
    assert dist_to_polyline(replay, path).max() < 0.02
    np.testing.assert_allclose(replay[-1], path[-1], atol=0.02)
    for v in plan["visits"]:
        assert np.linalg.norm(replay - v["position"], axis=1).min() < 0.02
    wps = np.array([p.position for p in flight_points(plan, 0.8)])  # to_tello default spacing
    assert np.all(np.linalg.norm(replay[:, None] - wps[None], axis=2).min(axis=0) < 0.02)
    n_rot = sum(bool(ROT.match(c)) for c in cmds)
    assert (n_rot > 0) if heading == "poi" else (n_rot == 0)


def test_tello_turns_face_the_poi_and_later_moves_use_the_new_heading():
    plan = helix_plan()
    cmds = to_tello(plan, start_yaw_deg=0.0)
    p0, _ = _start(plan)
    yaw, pos, faced = 0.0, p0, []
    for c in cmds:
        if m := ROT.match(c):
            yaw = (yaw + (int(m[2]) if m[1] == "cw" else -int(m[2]))) % 360
            faced.append((pos.copy(), yaw))
        elif GO.match(c):
            pos = tello_replay([c], pos, yaw)[-1]
    np.testing.assert_allclose(pos, plan["trajectory"]["position"][-1], atol=0.02)
    looks = [np.array(w["look_at"]) if w["look_at"] else None for w in plan["waypoints"] if w["poi"]]
    assert len(faced) == len(plan["visits"])
    for (where, heading), look, v in zip(faced, looks, plan["visits"]):
        np.testing.assert_allclose(where, v["position"], atol=0.02)
        target = look - where if look is not None else np.array(plan["trajectory"]["direction"][
            plan["trajectory"]["t"].index(v["t"])])
        want = math.degrees(math.atan2(target[0], target[1])) % 360
        assert abs(((heading - want + 180) % 360) - 180) <= 0.6  # whole-degree turns, cm positions


def test_tello_splits_long_moves():
    plan = polyline_plan(np.array([[0, 0, 1.0], [12.0, 3.0, 1.0], [12.0, 3.0, 8.0]]), visit_at=[1])
    cmds = to_tello(plan, waypoint_spacing_m=20.0)
    check_tello_grammar(cmds)
    assert sum(bool(GO.match(c)) for c in cmds) >= 5
    p0, yaw0 = _start(plan)
    replay = tello_replay(cmds, p0, yaw0)
    np.testing.assert_allclose(replay[-1], [12, 3, 8], atol=0.02)
    assert np.linalg.norm(replay - [12, 3, 1], axis=1).min() < 0.02


def test_tello_reaches_close_visits_with_a_dogleg():
    corners = np.array([[0, 0, 1.0], [2.0, 0, 1.0], [2.1, 0.05, 1.0], [2.1, 0.05, 1.05], [4, 0, 1.0]])
    plan = polyline_plan(corners, visit_at=[1, 2, 3])
    cmds = to_tello(plan, heading="fixed")
    check_tello_grammar(cmds)
    p0, yaw0 = _start(plan)
    replay = tello_replay(cmds, p0, yaw0)
    for c in corners[1:]:
        assert np.linalg.norm(replay - c, axis=1).min() < 0.02
    np.testing.assert_allclose(replay[-1], corners[-1], atol=0.02)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(corners=st.lists(st.tuples(*[st.floats(-6, 6)] * 2, st.floats(0.5, 4)), min_size=2, max_size=6),
       yaw0=st.floats(0, 359.9), heading=st.sampled_from(["poi", "fixed"]),
       spacing=st.sampled_from([0.3, 0.5, 1.5, 7.0]), speed=st.integers(10, 100))
def test_tello_property_limits_and_reach(corners, yaw0, heading, spacing, speed):
    c = np.array(corners)
    plan = polyline_plan(c, visit_at=list(range(1, len(c) - 1)))
    cmds = to_tello(plan, speed_cm_s=speed, waypoint_spacing_m=spacing, heading=heading, start_yaw_deg=yaw0)
    check_tello_grammar(cmds)
    replay = tello_replay(cmds, c[0], yaw0)
    np.testing.assert_allclose(replay[-1], c[-1], atol=0.02)
    for v in plan["visits"]:
        assert np.linalg.norm(replay - v["position"], axis=1).min() < 0.02


def test_tello_replay_single_axis_moves_and_errors():
    r = tello_replay(["command", "takeoff", "forward 100", "cw 90", "forward 50", "up 20", "ccw 90",
                      "left 30", "land"], (0, 0, 1), 0.0)
    np.testing.assert_allclose(r[-1], [0.2, 1.0, 1.2], atol=1e-9)  # north 1 m, east 0.5 m, up, west 0.3
    for bad in ["go 10 10 10 50", "go 600 0 0 50", "go 30 0 0 5", "cw 0", "flip l", "forward 10"]:
        with pytest.raises(ExportError):
            tello_replay([bad])


# ------------------------------------------------------------------------------ export_plan, files


def test_export_plan_writes_every_format(tmp_path):
    plan = helix_plan()
    src = tmp_path / "demo" / "plan.json"
    src.parent.mkdir()
    src.write_text(json.dumps(plan))
    p_csv = export_plan(src, "csv")
    p_qgc = export_plan(src, "qgc", origin=ORIGIN)
    p_tello = export_plan(src, "tello", speed_cm_s=30)
    p_json = export_plan(src, "json")
    assert [p.name for p in (p_csv, p_qgc, p_tello, p_json)] == \
        ["plan.csv", "plan.plan", "plan.tello.txt", "plan.export.json"]
    assert p_csv.read_text() == to_csv(plan)
    assert json.loads(p_qgc.read_text()) == to_qgc(plan, origin=ORIGIN)
    assert p_tello.read_text().splitlines() == to_tello(plan, speed_cm_s=30)
    assert json.loads(p_json.read_text()) == plan
    out = export_plan(plan, "qgc", tmp_path / "mission.plan", origin=ORIGIN, end="land")
    assert out == tmp_path / "mission.plan" and json.loads(out.read_text())["mission"]["items"][-1]["command"] == 21
    assert export_plan(plan, "csv", tmp_path).name == "plan.csv"
    assert export_plan(plan, "csv") == to_csv(plan)  # a dict without out: the text, nothing written


def _without(plan: dict, *keys: str) -> dict:
    return {k: v for k, v in plan.items() if k not in keys}


@pytest.mark.parametrize("mutate, words", [
    (lambda p: _without(p, "trajectory"), ["trajectory"]),
    (lambda p: _without(p, "visits", "waypoints"), ["waypoints", "visits"]),
    (lambda p: {**p, "version": 2}, ["version"]),
    (lambda p: {**p, "trajectory": {"t": p["trajectory"]["t"]}}, ["position", "direction"]),
    (lambda p: {**p, "scene": {"up": "y", "units": "m"}}, ["z-up"]),
    (lambda p: {**p, "trajectory": {**p["trajectory"], "t": p["trajectory"]["t"][:-1]}}, ["shapes"]),
    (lambda p: {**p, "visits": [{"poi": "x", "t": 1e6, "position": [0, 0, 0]}]}, ["outside"]),
    (lambda p: {**p, "waypoints": [{"position": [0, 0, 1], "poi": "x", "look_at": [1, 2]}]}, ["look_at"]),
])
def test_bad_plans_raise_export_error_naming_the_problem(mutate, words):
    bad = mutate(helix_plan())
    for fn in (to_csv, lambda p: to_qgc(p, origin=ORIGIN), to_tello):
        if "outside" in words and fn is to_csv:
            continue  # CSV does not use visits' times
        with pytest.raises(ExportError) as err:
            fn(bad)
        assert all(w in str(err.value) for w in words), str(err.value)


def test_export_errors_name_the_valid_options(tmp_path):
    plan = helix_plan()
    with pytest.raises(ExportError, match="csv, qgc, tello, json"):
        export_plan(plan, "kml")
    with pytest.raises(ExportError, match="origin"):
        export_plan(plan, "qgc")
    with pytest.raises(ExportError, match="valid: .*speed_cm_s"):
        export_plan(plan, "tello", origin=ORIGIN)
    with pytest.raises(ExportError, match="px4, ardupilot"):
        to_qgc(plan, origin=ORIGIN, firmware="inav")
    with pytest.raises(ExportError, match="rtl, land"):
        to_qgc(plan, origin=ORIGIN, end="hover")
    with pytest.raises(ExportError, match="home_z_m"):
        to_qgc(plan, origin=ORIGIN, home_z_m=10.0)
    with pytest.raises(ExportError, match="origin"):
        to_qgc(plan, origin=(95.0, 0.0, 0.0))
    for speed in (5, 150, 50.5):
        with pytest.raises(ExportError, match="10..100"):
            to_tello(plan, speed_cm_s=speed)
    with pytest.raises(ExportError, match="spacing"):
        to_tello(plan, waypoint_spacing_m=0)
    with pytest.raises(ExportError, match="not found"):
        export_plan(tmp_path / "nope.json", "csv")
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(ExportError, match="cannot read"):
        export_plan(tmp_path / "broken.json", "csv")
    assert issubclass(ExportError, VlmplanError)


def test_qgc_gives_every_poi_of_a_shared_waypoint_its_own_roi_and_yaw():
    """A stop serving two POIs: each visit is its own mission waypoint with the POI's own ROI and the
    camera's yaw at that visit."""
    from vlmplan.export import MAV_CMD_DO_SET_ROI_LOCATION, MAV_CMD_NAV_WAYPOINT, to_qgc

    t = np.linspace(0, 10, 21)
    pos = np.column_stack([np.clip(t, 0, 4), np.zeros_like(t), np.full_like(t, 5.0)])
    d = np.tile([1.0, 0.0, 0.0], (len(t), 1))
    d[(t >= 4) & (t <= 6)] = [0.0, 1.0, 0.0]
    d[t > 6] = [0.0, -1.0, 0.0]
    plan = {"version": 1,
            "waypoints": [{"position": [0, 0, 5], "poi": None, "pois": []},
                          {"position": [4, 0, 5], "poi": "a", "pois": ["a", "b"], "look_at": [4, 9, 0],
                           "look_at_per_poi": [[4, 9, 0], [4, -9, 0]], "dwell_s": 6.0}],
            "visits": [{"poi": "a", "t": 5.0, "position": [4, 0, 5]}, {"poi": "b", "t": 8.0, "position": [4, 0, 5]}],
            "trajectory": {"t": t.tolist(), "position": pos.tolist(), "direction": d.tolist()}}
    items = to_qgc(plan, origin=(47.0, 8.0, 400.0))["mission"]["items"]
    rois = [it for it in items if it["command"] == MAV_CMD_DO_SET_ROI_LOCATION]
    assert len(rois) == 2 and rois[0]["params"][4] > rois[1]["params"][4]  # a is north of b
    wps = [it for it in items if it["command"] == MAV_CMD_NAV_WAYPOINT and it["params"][0] > 0]
    assert [round(w["params"][3]) % 360 for w in wps] == [0, 180]  # yaw north for a, south for b
