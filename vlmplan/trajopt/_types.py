"""Stage III settings and result: :class:`TrajoptConfig`, :class:`TrajoptResult` (and the ``Initial`` choice)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..errors import ConfigError
from ..trajectory import Trajectory
from ..vehicles import Vehicle


Initial = Literal["interpolating", "control"]


@dataclass(frozen=True)
class TrajoptConfig:
    """Stage III settings."""

    vehicle: str | Vehicle | None = None
    """Vehicle preset name or a Vehicle; None = "quadrotor"."""
    margin: float | None = None
    """Clearance to certify, metres; None = the vehicle's margin."""
    degree: int = 7
    """Degree of every Bezier piece (>= 2 * continuity + 1)."""
    continuity: int = 3
    """Joints are C^continuity (2 or more)."""
    initial: Initial = "interpolating"
    """Initial curve: "interpolating" (through the waypoints) or "control" (waypoints as control points)."""
    straight_ends: bool = True
    """Straight lead-in / lead-out pieces on the first / last segment."""
    lead_fraction: float = 0.2
    """Length of a lead piece as a fraction of its segment (interpolating initial)."""
    time_optimal: bool = False
    """Shorten under-used pieces by iterative per-piece rescaling (see the module docstring)."""
    w_snap: float = 1.0
    """Weight of the integrated squared snap (normalised: 1 = the min-snap interpolating curve's, per segment)."""
    w_jerk: float = 1.0
    """Weight of the integrated squared jerk (normalised the same way, by the same curve's jerk). Snap
    alone gave a larger integral of |jerk| than a C2 cubic spline through the same waypoints and
    times; the mix (as in Mellinger & Kumar's weighted derivative costs) fixes that."""
    w_collision: float = 100.0
    """Weight of the distance-field penalty (per median segment length, per voxel^2); raised on backtracks."""
    w_waypoint: float = 1.0
    """Weight of the waypoint penalty sum |p(t_k) - w_k|^2 / tol_k^2."""
    w_control: float = 1e-3
    """Weight of sum |P - P_initial|^2 / L^2 over all control points (a weak regulariser)."""
    waypoint_tolerance: float = 0.15
    """tol_k of a connector waypoint, as a fraction of the median segment length L."""
    poi_tolerance: float = 0.02
    """tol_k of a POI waypoint (keeps its view), as a fraction of L."""
    pin_poi: bool = False
    """Keep POI waypoints exactly where they are (interpolating initial only)."""
    soft_margin_voxels: float = 1.0
    """The penalty pushes the field value above margin + error_bound + this many voxels."""
    sample_spacing_voxels: float = 1.0
    """Spacing of the penalty samples along each piece, in voxels (4 to 64 samples per piece)."""
    max_iterations: int = 300
    """L-BFGS iterations in all (per time-optimal round)."""
    check_every: int = 50
    """Certify the iterate every this many L-BFGS iterations."""
    max_backtracks: int = 4
    """Halvings of an uncertified step before giving it up."""
    max_depth: int = 10
    """Deepest subdivision of a piece in the certificate (2**max_depth sub-pieces)."""
    limit_fraction: float = 0.98
    """Uniform time scaling brings the binding limit to this fraction of it (sampling slack)."""
    time_optimal_rounds: int = 4
    """Rounds of per-piece rescaling when time_optimal."""
    tolerance: float = 1e-10
    """L-BFGS-B ftol (relative decrease of the cost at which it stops)."""
    hover_s: float = 3.0
    """Seconds of the hover that a single waypoint (one viewpoint serves every POI) becomes: the
    trajectory stays at that point; every waypoint time is the hover's midpoint."""

    def __post_init__(self):
        if self.continuity < 2:
            raise ConfigError(f"trajopt continuity must be >= 2 (C2 joints); got {self.continuity}")
        if self.degree < 2 * self.continuity + 1:
            raise ConfigError(f"trajopt degree {self.degree} cannot carry C{self.continuity} joints; "
                              f"use degree >= {2 * self.continuity + 1}")
        if self.initial not in ("interpolating", "control"):
            raise ConfigError(f"unknown initial curve {self.initial!r}; options: interpolating, control")
        if not 0.0 < self.lead_fraction <= 0.3:
            raise ConfigError(f"lead_fraction must be in (0, 0.3]; got {self.lead_fraction}")
        if not (self.hover_s > 0 and np.isfinite(self.hover_s)):
            raise ConfigError(f"hover_s must be a positive number of seconds; got {self.hover_s}")


@dataclass(frozen=True, eq=False)
class TrajoptResult:
    """What Stage III returns."""

    trajectory: Trajectory
    """The certified, timed curve (every piece passes the hull test by itself)."""
    certified: bool
    """Hull certificate holds and dense samples keep the margin (always True: otherwise it raises)."""
    min_clearance: float
    """Metres: exact smallest distance to the mesh over dense samples."""
    margin: float
    """Metres: the clearance that was certified."""
    iterations: int
    """L-BFGS iterations in all."""
    compile_s: float
    """Seconds spent compiling the JAX kernel in this call (0 when it was cached)."""
    solve_s: float
    """Seconds of everything else: initial curve, optimisation, certificates, timing, final check."""
    cost_history: np.ndarray
    """(k,) cost after every L-BFGS iteration (dimensionless; jumps where the collision weight rose)."""
    n_pieces: int
    """Pieces of ``trajectory``."""
    poi_times: np.ndarray
    """(p,) seconds: time of closest approach to each POI waypoint, in input order."""
    waypoint_times: np.ndarray
    """(n,) seconds: time of closest approach to every input waypoint."""
    initial: Trajectory
    """The certified initial curve (subdivided like its certificate), timed to the same limits."""
    initial_kind: str
    """"interpolating" or "control"."""
    vehicle: Vehicle
    """The limits used."""
    max_speed: float
    """m/s on dense samples."""
    max_acceleration: float
    """m/s^2 on dense samples."""
    backtracks: int
    """Step halvings caused by uncertified iterates."""
    evaluations: int
    """Cost + gradient evaluations."""
    cost_terms: dict
    """Unweighted terms (snap, collision, waypoint, control) at the initial and the final curve."""
    notes: tuple[str, ...] = ()
    dwell_s: np.ndarray | None = None
    """(n,) seconds hovered at each input waypoint (``optimize_with_dwells``), or None: no stops."""
    """Anything worth knowing (stops, fallbacks)."""
