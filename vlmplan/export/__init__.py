"""Flight files from a plan: CSV samples, QGroundControl ``.plan`` missions, DJI Tello commands.

Every exporter reads a plan in the ``plan.json`` version-1 format (DESIGN section 3) as a plain
dict. Frames and conventions used throughout:

- **Local frame** (the plan's world frame): x east, y north, z up, metres. Camera
  ``direction`` vectors are unit viewing directions in this frame.
- **Yaw** is a compass heading in degrees: 0 = north (+y), 90 = east (+x), clockwise seen from
  above, in [0, 360). **Pitch** is degrees above the horizon: 0 level, -90 straight down, in
  [-90, 90]. A vertical direction has no heading; its yaw is reported as 0.
- **Geodetic** coordinates (QGC only) come from the local frame through a local tangent plane at
  a user-given ``origin = (lat_deg, lon_deg, alt_m)``, the geodetic position of local (0, 0, 0);
  see :func:`local_to_geodetic` for the model and its accuracy.
- **Tello body frame**: x forward, y left, z up, centimetres, relative to the drone's current
  position and heading; see :func:`to_tello`.

Exported missions follow the plan's waypoints, not its Bezier timing, and nothing here knows
about obstacles: fly every export in a simulator before flying it for real.

Layout: :mod:`.plan` (validation), :mod:`.angles` (yaw / pitch), :mod:`.resample` (the mission
waypoints), :mod:`.geodesy` (local <-> WGS-84), :mod:`.csv_json`, :mod:`.qgc` (QGroundControl
``.plan``), :mod:`.tello` (DJI Tello commands and replay) and :mod:`.files` (:func:`export_plan`).
Everything public is re-exported here.
"""

from __future__ import annotations

from ..errors import ExportError
from .angles import direction_from_heading_pitch, heading_pitch
from .csv_json import to_csv, to_json
from .files import FORMATS, SUFFIXES, Format, export_plan, read_plan
from .geodesy import WGS84_A, WGS84_E2, WGS84_F, geodetic_to_local, local_to_geodetic, radii_of_curvature
from .plan import REQUIRED_KEYS, TRAJECTORY_KEYS, validate_plan
from .qgc import (
    MAV_AUTOPILOT,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
    MAV_CMD_DO_MOUNT_CONTROL,
    MAV_CMD_DO_SET_ROI_LOCATION,
    MAV_CMD_DO_SET_ROI_NONE,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_FRAME_MISSION,
    MAV_MOUNT_MODE_MAVLINK_TARGETING,
    MAV_TYPE_QUADROTOR,
    Firmware,
    Gimbal,
    MissionEnd,
    to_qgc,
)
from .resample import FlightPoint, flight_points
from .tello import (
    TELLO_GO,
    TELLO_GO_MAX_CM,
    TELLO_GO_MIN_CM,
    TELLO_MOVE,
    TELLO_ROTATE,
    TELLO_SPEED_CM_S,
    Heading,
    body_to_world,
    tello_replay,
    to_tello,
    world_to_body,
)

__all__ = [
    # files
    "FORMATS", "SUFFIXES", "Format", "export_plan", "read_plan",
    # plan validation
    "REQUIRED_KEYS", "TRAJECTORY_KEYS", "validate_plan", "ExportError",
    # angles
    "direction_from_heading_pitch", "heading_pitch",
    # csv / json
    "to_csv", "to_json",
    # resampling
    "FlightPoint", "flight_points",
    # geodesy
    "WGS84_A", "WGS84_E2", "WGS84_F", "geodetic_to_local", "local_to_geodetic", "radii_of_curvature",
    # QGroundControl
    "MAV_AUTOPILOT", "MAV_CMD_DO_CHANGE_SPEED", "MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW",
    "MAV_CMD_DO_MOUNT_CONTROL", "MAV_CMD_DO_SET_ROI_LOCATION", "MAV_CMD_DO_SET_ROI_NONE",
    "MAV_CMD_NAV_LAND", "MAV_CMD_NAV_RETURN_TO_LAUNCH", "MAV_CMD_NAV_TAKEOFF", "MAV_CMD_NAV_WAYPOINT",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT", "MAV_FRAME_MISSION", "MAV_MOUNT_MODE_MAVLINK_TARGETING",
    "MAV_TYPE_QUADROTOR", "Firmware", "Gimbal", "MissionEnd", "to_qgc",
    # DJI Tello
    "TELLO_GO", "TELLO_GO_MAX_CM", "TELLO_GO_MIN_CM", "TELLO_MOVE", "TELLO_ROTATE", "TELLO_SPEED_CM_S",
    "Heading", "body_to_world", "tello_replay", "to_tello", "world_to_body",
]
