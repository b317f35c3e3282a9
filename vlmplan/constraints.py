"""Planning within a task's limits (issue 23): standoff, dwell, speed, flight time, altitude.

The task (vlmplan.task) carries the limits a user states; this module turns each into what a
stage of the planner needs, with nothing read from annotations: the standoff is checked against
the POI's *located* box (vlmplan.locate), never the annotated one.

* **Standoff** (``distance_m``, ``gsd_cm``, ``fill`` of a POI) restricts where a viewpoint may
  serve the POI (:func:`standoff_ok`). ``distance_m`` and ``gsd_cm`` bound the distance from the
  viewpoint to the object's surface as perception sampled it: the lifted mask points inside the
  located box (:func:`surface_distance_estimate_m`: the nearest for a lower bound, the nearest 2%
  for an upper one, so a bled mask's stray points do not pull the estimate in; the box alone
  where there are none, which errs near: a box corner is nearer than a tapered tower's wall). The flown camera (:class:`Sensor`, ``width_px``
  pixels across a horizontal field of view ``hfov``) samples a surface seen head-on at distance
  ``d`` at ``2 d tan(hfov / 2) / width_px`` metres per pixel, so ``gsd_cm`` bounds
  ``d <= gsd_cm / 100 * width_px / (2 tan(hfov / 2))`` (an oblique view samples coarser; the
  grade measures the visit's distance). ``fill`` asks that the object's bounding sphere (radius
  ``r`` about the box centre) span at least that fraction of the vertical field of view ``vfov``:
  ``2 asin(r / c) >= fill * vfov``, i.e. a centre distance ``c <= r / sin(fill * vfov / 2)``. A
  located box is at most as large as the object, so this bound errs close (the object fills more).
* **Dwell** (``dwell_s``): the camera holds the POI that long (:func:`poi_holds_s`); a waypoint
  serving a POI with a dwell is a hover (vlmplan.orient).
* **Speed** (``max_speed_m_s``): the vehicle's speed limit for Stage III (:func:`limited_vehicle`).
* **Flight time** (``max_duration_s``): the holds alone are known before any judge call
  (:func:`check_holds_fit`); after Stage III a flight that is too long flies the same path faster
  where the vehicle's limits, the camera's yaw rate and the holds allow (:func:`fit_duration`),
  else a one-line TaskError names the shortest duration of the route.
* **Altitude** (``altitude_m``): the roadmap's sampling band (:func:`altitude_band`), lowered by
  the vehicle's margin so the smooth curve has room, and the trajectory's Bezier control points
  checked against the band (:func:`altitude_certificate`: the curve lies in their convex hull).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from .errors import ConfigError, TaskError
from .geometry import flight_region
from .relations import Box, box_distance
from .scene import with_ghost_parts
from .task import POI, Task
from .vehicles import Vehicle, time_scale_for_limits


@dataclass(frozen=True)
class Sensor:
    """The camera the vehicle flies (for a task's ``gsd_cm`` and ``fill``)."""

    width_px: int = 4000
    """Pixels across the image (a 12 MP drone camera, 4000 x 3000)."""
    fov_y_deg: float = 50.0
    """Vertical field of view, degrees (the keyframes' default, PlanConfig.keyframe_fov_deg)."""
    aspect: float = 4.0 / 3.0
    """Image width / height."""

    def __post_init__(self):
        if not (isinstance(self.width_px, int) and self.width_px >= 1):
            raise ConfigError(f"sensor.width_px must be a positive integer; got {self.width_px!r}")
        if not 0 < self.fov_y_deg < 180:
            raise ConfigError(f"sensor.fov_y_deg must be in (0, 180) degrees; got {self.fov_y_deg!r}")
        if not self.aspect > 0:
            raise ConfigError(f"sensor.aspect must be > 0; got {self.aspect!r}")

    @property
    def tan_half_hfov(self) -> float:
        """tan of half the horizontal field of view."""
        return math.tan(math.radians(self.fov_y_deg) / 2.0) * self.aspect

    def gsd_cm_at(self, distance_m: np.ndarray) -> np.ndarray:
        """Centimetres per pixel on a surface seen head-on at ``distance_m``."""
        return 100.0 * 2.0 * np.asarray(distance_m, float) * self.tan_half_hfov / self.width_px

    def distance_for_gsd_m(self, gsd_cm: float) -> float:
        """The largest distance (metres) at which a head-on surface is sampled at ``gsd_cm``."""
        return gsd_cm / 100.0 * self.width_px / (2.0 * self.tan_half_hfov)

    def fill_at(self, centre_distance_m: np.ndarray, radius_m: float) -> np.ndarray:
        """Fraction of the vertical field of view a sphere of ``radius_m`` spans at that distance."""
        ratio = np.clip(radius_m / np.maximum(np.asarray(centre_distance_m, float), 1e-12), 0.0, 1.0)
        return 2.0 * np.degrees(np.arcsin(ratio)) / self.fov_y_deg

    def distance_for_fill_m(self, fill: float, radius_m: float) -> float:
        """The largest centre distance (metres) at which the sphere spans ``fill`` of the frame."""
        half = math.radians(min(fill * self.fov_y_deg, 180.0)) / 2.0
        return radius_m / max(math.sin(half), 1e-12)


def surface_bounds_m(poi: POI, sensor: Sensor) -> tuple[float, float]:
    """(lo, hi) metres from the located box that ``distance_m`` and ``gsd_cm`` allow (0, inf when unset)."""
    lo, hi = 0.0, math.inf
    if poi.distance_m is not None:
        lo = poi.distance_m[0] if poi.distance_m[0] is not None else lo
        hi = poi.distance_m[1] if poi.distance_m[1] is not None else hi
    if poi.gsd_cm is not None:
        hi = min(hi, sensor.distance_for_gsd_m(poi.gsd_cm))
    return lo, hi


def has_standoff(poi: POI) -> bool:
    """Whether the POI restricts where it is seen from."""
    return poi.distance_m is not None or poi.gsd_cm is not None or poi.fill is not None


NEAR_QUANTILE = 0.02
"""The share of the sampled surface nearer than the distance an upper bound is checked on: a mask
that bleeds onto something nearer adds a few stray points, which the nearest point would follow."""
NEAR_POINTS_MAX = 12
"""At most this many sampled points nearer than that distance: on a large object (a stadium's
thousands of mask points) 2% of the surface is a patch metres wide, and the estimate would put a
viewpoint 2.3 m from the stands at 3.0 m; a stray patch is rarely this many points."""


def surface_distance_estimate_m(points_m: np.ndarray, box: Box, surface_m: np.ndarray | None = None,
                                quantile: float = 0.0) -> np.ndarray:
    """(n,) metres from viewpoints (n, 3) to the object as perception knows it: over the lifted mask
    points ``surface_m`` (m, 3) that lie in the located ``box`` (the robust fit's inliers), the
    ``quantile`` of their distances (0: the nearest; at most the ``NEAR_POINTS_MAX``-th nearest),
    never below the distance to the box; the
    box alone where there are none. The nearest point errs near (a stray point of a bled mask
    pulls it in): right for a lower bound. A low quantile resists the strays and errs far, as a
    sampled surface does anyway (it is never nearer than the surface): right for an upper bound."""
    p = np.atleast_2d(np.asarray(points_m, float))
    d_box = box_distance(p, box.bounds)
    if surface_m is None or not len(surface_m):
        return d_box
    lo, hi = box.bounds
    s = np.asarray(surface_m, float)
    s = s[np.all((s >= lo - 1e-6) & (s <= hi + 1e-6), axis=1)]
    if not len(s):
        return d_box
    if quantile <= 0.0:
        return np.maximum(cKDTree(s).query(p)[0], d_box)
    k = max(1, min(int(np.ceil(quantile * len(s))), NEAR_POINTS_MAX))
    d, _ = cKDTree(s).query(p, k=k)
    d = np.asarray(d, float).reshape(len(p), -1)
    return np.maximum(d[:, -1], d_box)


def standoff_ok(points_m: np.ndarray, box: Box | None, poi: POI, sensor: Sensor = Sensor(),
                surface_m: np.ndarray | None = None, upper_by_box: bool = False) -> np.ndarray:
    """(n,) bool: viewpoints (n, 3) metres from which POI ``poi``, located at ``box`` (its mask
    points ``surface_m``, optional), may be seen within its standoff (module docstring). All True
    without a standoff or before a box is located. ``upper_by_box``: the upper bound against the
    distance to the box alone (never more than the surface's: where a viewpoint *may* be near
    enough), for drawing new viewpoints (:func:`standoff_filter`)."""
    p = np.atleast_2d(np.asarray(points_m, float))
    if box is None or not has_standoff(poi):
        return np.ones(len(p), bool)
    lo, hi = surface_bounds_m(poi, sensor)
    ok = np.ones(len(p), bool)
    if lo > 0:
        ok &= surface_distance_estimate_m(p, box, surface_m) >= lo
    if math.isfinite(hi):
        ok &= surface_distance_estimate_m(p, box, None if upper_by_box else surface_m, NEAR_QUANTILE) <= hi
    if poi.fill is not None:
        ok &= np.linalg.norm(p - box.center, axis=1) <= sensor.distance_for_fill_m(poi.fill, box.radius)
    return ok


def standoff_filter(poi: POI, box: Box | None, sensor: Sensor = Sensor(), surface_m: np.ndarray | None = None):
    """``within(points) -> bool mask`` for :func:`vlmplan.locate.relation_viewpoints`: where new
    viewpoints for ``poi`` (located at ``box``, mask points ``surface_m``) may be drawn; None
    without a standoff. An upper bound is checked against the box, not the mask points: the
    masks so far may not cover the side the relation faces (monastery's main gate, in front from
    within 3 m: seen from three other sides, no viewpoint in front was within 3 m of a mask point,
    and refinement drew none), and a drawn viewpoint is only a place to look; whether it serves
    is checked on the mask points its own views add."""
    if box is None or not has_standoff(poi):
        return None
    return lambda points_m: standoff_ok(points_m, box, poi, sensor, surface_m, upper_by_box=True)


def standoff_text(poi: POI, sensor: Sensor = Sensor()) -> str:
    """The POI's standoff in words (for warnings): 'within 8 m', 'at least 3 m, filling 0.33 of the frame'."""
    lo, hi = surface_bounds_m(poi, sensor)
    out = []
    if lo > 0:
        out.append(f"at least {lo:g} m")
    if math.isfinite(hi):
        out.append(f"within {hi:.3g} m")
    if poi.fill is not None:
        out.append(f"filling {poi.fill:.2g} of the frame")
    return ", ".join(out)


def poi_holds_s(task: Task) -> dict[int, float]:
    """POI index (Task.pois order) -> seconds the camera must hold it, for POIs with a dwell."""
    return {j: float(p.dwell_s) for j, p in enumerate(task.pois) if p.dwell_s is not None}


def limited_vehicle(vehicle: Vehicle, task: Task) -> Vehicle:
    """``vehicle`` with its speed limit lowered to the task's ``max_speed_m_s`` (when lower)."""
    if task.max_speed_m_s is None or task.max_speed_m_s >= vehicle.v_max:
        return vehicle
    return replace(vehicle, v_max=float(task.max_speed_m_s))


def check_holds_fit(task: Task) -> None:
    """Before any judge call: the holds the task asks for fit its flight time (one-line TaskError)."""
    if task.max_duration_s is None:
        return
    holds = sum(poi_holds_s(task).values())
    if holds > task.max_duration_s:
        raise TaskError(f"the task holds its POIs for {holds:g} s in all, longer than its flight time of "
                        f"{task.max_duration_s:g} s; the shortest flight is longer than {holds:g} s: "
                        "shorten the holds or allow more time")


def fit_duration(duration_s: float, min_scale: float, task: Task) -> float:
    """After Stage III: the time scale (<= 1) that brings a flight of ``duration_s`` seconds within
    the task's flight time, flying the same path faster but no faster than ``min_scale`` allows
    (the binding one of the vehicle's limits, the camera's yaw rate and the holds; see
    vlmplan.pipeline). 1.0 when it fits already; a one-line TaskError naming the shortest duration
    (``duration_s * min_scale``) when even that is too long."""
    if task.max_duration_s is None or duration_s <= task.max_duration_s:
        return 1.0
    shortest = duration_s * min_scale
    if shortest > task.max_duration_s * (1 + 1e-9):
        raise TaskError(f"the flight takes {duration_s:.1f} s, over the task's {task.max_duration_s:g} s; the "
                        f"shortest this route can fly within the vehicle's limits, the camera's yaw rate and "
                        f"the holds is {shortest:.1f} s: allow more time, drop a POI or a hold, or raise the "
                        "speed limit")
    return task.max_duration_s / duration_s


def scale_limits(trajectory, vehicle: Vehicle, fraction: float, yaw_peak_deg_s: float, holds_ratio: float) -> float:
    """The smallest uniform time scale a flight allows: its vehicle limits at ``fraction``
    (vlmplan.vehicles.time_scale_for_limits), its camera's peak yaw rate over the vehicle's, and
    ``holds_ratio`` (the largest asked hold over the hold flown: holds shrink with the scale)."""
    return max(time_scale_for_limits(trajectory, vehicle, fraction), yaw_peak_deg_s / vehicle.yaw_rate_max,
               holds_ratio)


def altitude_band(task: Task, region_z: tuple[float, float], margin_m: float) -> tuple[float, float] | None:
    """The z band (metres) for the roadmap's viewpoints: the task's band inside the flight region's,
    each side pulled in by ``margin_m`` where the band allows (room for the smooth curve); None
    without a band. A band outside the flight region is a one-line TaskError."""
    if task.altitude_m is None:
        return None
    lo = region_z[0] if task.altitude_m[0] is None else max(region_z[0], task.altitude_m[0])
    hi = region_z[1] if task.altitude_m[1] is None else min(region_z[1], task.altitude_m[1])
    if not lo < hi:
        raise TaskError(f"the altitude band {list(task.altitude_m)} m leaves no room in the scene's flight region "
                        f"(z from {region_z[0]:g} to {region_z[1]:g} m)")
    inner = (lo + margin_m if task.altitude_m[0] is not None else lo,
             hi - margin_m if task.altitude_m[1] is not None else hi)
    return inner if inner[0] < inner[1] else (lo, hi)


def banded_scene(scene, task: Task, margin_m: float, keep=()):
    """``scene`` with its flight region cut to the task's altitude band (each bounded side pulled in
    by ``margin_m``), so that the roadmap, refinement and the trajectory's distance field all stay
    in it; the floor is not raised above a point of ``keep`` (take-off and landing, which climb
    through it). ``scene`` itself when the task has no band."""
    band = altitude_band(task, tuple(flight_region(scene)[:, 2]), margin_m)
    if band is None:
        return scene
    region = flight_region(scene).copy()
    floor = min([band[0]] + [float(np.asarray(k, float)[2]) for k in keep if k is not None])
    region[0, 2], region[1, 2] = max(region[0, 2], floor), band[1]
    return replace(scene, flight_bounds=region)


FENCE_PAD_M = 2.0
"""The fence planes reach this far beyond the flight region (and its distance field past them)."""


def fenced_scene(scene, task: Task, keep=()):
    """For Stage III: ``scene`` (already banded, :func:`banded_scene`) with a horizontal plane at
    the task's ceiling, and one at its floor unless a point of ``keep`` (take-off, landing) lies
    below it, as untextured, unannotated obstacles: the trajectory optimiser keeps its margin from
    them and its certificate covers them, so a certified trajectory stays in the band. Never
    rendered: the judge sees ``scene``. ``scene`` itself when the task has no band."""
    if task.altitude_m is None:
        return scene
    region = flight_region(scene).copy()
    lo, hi = task.altitude_m
    planes = [hi] if hi is not None else []
    if lo is not None and all(k is None or float(np.asarray(k, float)[2]) >= lo for k in keep):
        planes.append(lo)
    if not planes:
        return scene
    (x0, y0), (x1, y1) = region[0, :2] - FENCE_PAD_M, region[1, :2] + FENCE_PAD_M
    quads = [(np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float),
              np.array([[0, 1, 2], [0, 2, 3]]), False) for z in planes]
    region[0, 2] = min(region[0, 2], min(planes) - FENCE_PAD_M)
    region[1, 2] = max(region[1, 2], max(planes) + FENCE_PAD_M)
    return with_ghost_parts(scene, quads, flight_bounds=region)


def altitude_certificate(control_points_m: np.ndarray, task: Task, skip_pieces: tuple[int, ...] = ()) -> bool:
    """Whether every piece's Bezier control points (m, d+1, 3) lie in the task's band (so the
    curve does: it lies in their convex hull); pieces in ``skip_pieces`` (take-off and landing
    below the band's floor) are checked against the ceiling only."""
    if task.altitude_m is None:
        return True
    z = np.asarray(control_points_m, float)[..., 2]
    lo, hi = task.altitude_m
    ok = np.ones(len(z), bool)
    if hi is not None:
        ok &= z.max(axis=1) <= hi + 1e-9
    if lo is not None:
        floor_ok = z.min(axis=1) >= lo - 1e-9
        floor_ok[list(skip_pieces)] = True
        ok &= floor_ok
    return bool(ok.all())
