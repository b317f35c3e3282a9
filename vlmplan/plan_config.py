"""PlanConfig: every stage's configuration, the ablation switches of paper Table II, config files."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .config_check import MAX_SEED, Rule, above, at_least, between, check_fields, describe, each, matches, one_of
from .errors import ConfigError
from .fileio import read_mapping_file
from .orient import CameraConfig
from .perceive import PerceiveConfig
from .prm import RoadmapConfig
from .route import METHODS
from .scene import Scene
from .smooth import SmoothConfig
from .trajopt import TrajoptConfig
from .vehicles import VEHICLES, Vehicle, get_vehicle

ABLATIONS = ("full", "no_smoothing", "no_simplify_no_smoothing", "low_resolution", "paper_mode")
ROUTE_METHODS = METHODS

_POSITION = Rule(lambda v: isinstance(v, str) or len(v) == 3, "[x, y, z]")
RULES: dict[str, Rule] = {
    "roadmap.n_samples": between(1, 1_000_000), "roadmap.spacing_frac": between(0, 1, open_lo=True),
    "roadmap.spacing": above(0), "roadmap.k_neighbors": between(1, 1000), "roadmap.margin": at_least(0),
    "roadmap.altitude": Rule(lambda v: v[0] < v[1], "[z_min, z_max] with z_min < z_max"),
    "roadmap.max_draws": between(1, 1000), "roadmap.bridge_rounds": between(0, 100),
    "roadmap.seed": between(0, MAX_SEED),
    "perceive.render_size": between(16, 4096), "perceive.saliency_threshold": between(0, 1),
    "perceive.chunk": between(1, 100_000), "perceive.verify_slack": at_least(0),
    "perceive.verify_min_views": between(1, 6), "perceive.speculate": between(0, 1024),
    "perceive.front_votes": between(0, 100), "perceive.evidence": one_of(("combined", "single")),
    "perceive.min_confidence": between(0, 1, open_lo=True, open_hi=True), "perceive.evidence_budget": between(1, 10_000),
    "smooth.alpha_min": between(0, 1, open_lo=True), "smooth.max_sweeps": between(0, 10_000),
    "smooth.min_move": at_least(0), "smooth.min_gain": at_least(0),
    "smooth.batch_steps": between(0, 16),
    "trajopt.margin": at_least(0), "trajopt.degree": between(5, 15), "trajopt.continuity": between(2, 7),
    "trajopt.w_snap": at_least(0), "trajopt.w_jerk": at_least(0), "trajopt.w_collision": above(0),
    "trajopt.w_waypoint": at_least(0), "trajopt.w_control": at_least(0),
    "trajopt.waypoint_tolerance": above(0), "trajopt.poi_tolerance": above(0),
    "trajopt.soft_margin_voxels": at_least(0), "trajopt.sample_spacing_voxels": above(0),
    "trajopt.max_iterations": between(0, 1_000_000), "trajopt.check_every": between(1, 1_000_000),
    "trajopt.max_backtracks": between(0, 100), "trajopt.max_depth": between(0, 20),
    "trajopt.limit_fraction": between(0, 1, open_lo=True), "trajopt.time_optimal_rounds": between(0, 100),
    "trajopt.tolerance": above(0),
    "refine_rounds": between(0, 100), "flown_replans": between(0, 20),
    "route_method": one_of(ROUTE_METHODS), "vehicle": one_of(("auto", *VEHICLES)),
    "start": _POSITION, "end": _POSITION,
    "camera.hold_s": above(0), "camera.min_turn_s": above(0), "camera.window_s": above(0),
    "camera.yaw_margin": between(0, 1, open_lo=True),
    "trajectory_samples": between(2, 1_000_000), "keyframe_size": each(between(16, 8192)),
    "keyframe_fov_deg": between(1, 179),
}
"""The allowed range of every number in a PlanConfig (type checks come from the annotations)."""


@dataclass(frozen=True)
class PlanConfig:
    """Every stage's configuration, plus the ablation switches of paper Table II."""

    roadmap: RoadmapConfig = field(default_factory=RoadmapConfig)
    """Sampling, spacing, connection."""
    perceive: PerceiveConfig = field(default_factory=PerceiveConfig)
    """Rendering size and judging mode."""
    smooth: SmoothConfig = field(default_factory=SmoothConfig)
    """Simplification and VLM-guided smoothing switches."""
    trajopt: TrajoptConfig = field(default_factory=TrajoptConfig)
    """Stage III."""
    refine_rounds: int = 3
    """Rounds of judge-guided roadmap refinement for POIs without a candidate (0 = the paper's
    single pass)."""
    route_method: str = "auto"
    """Routing solver: auto (dp where it fits, else lns with a proven gap), dp, dfj, mtz, lns, greedy,
    random."""
    vehicle: str = "auto"
    """Vehicle preset (tello, quadrotor, rov) or auto: rov under water, tello indoors (scene
    diagonal < 25 m), quadrotor otherwise."""
    start: tuple[float, float, float] | str | None = "auto"
    """Take-off position (metres), "home" (the scene's home position), "auto" (home when the
    scene has one, else free) or None for a free start."""
    end: tuple[float, float, float] | str | None = "auto"
    """Landing position (metres), "home", "auto" (home when the scene has one) or None for a free end."""
    one_viewpoint_per_poi: bool = False
    """Give every POI its own viewpoint (no two POIs served from one waypoint); by default a
    waypoint may serve several POIs and the flight stops there and turns to each."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """How the camera holds and turns at the POIs (vlmplan.orient)."""
    clip_model: str | None = None
    """Local CLIP model dir (e.g. openai/clip-vit-base-patch32 saved with save_pretrained) for
    the CLIP-score metric; None = not computed (no weights ship with vlmplan)."""
    trajectory_samples: int = 400
    """Dense samples written to plan.json."""
    keyframe_size: tuple[int, int] = (512, 384)
    """Pixels (width, height) of the keyframe rendered at each POI visit."""
    keyframe_fov_deg: float = 50.0
    """Vertical field of view of the inspection camera at the keyframes, degrees."""
    flown_check: bool = True
    """After Stage III, ask the judge once per POI about the keyframe the flown camera will take at
    its visit (vlmplan.flown_check); a 'no' is evidence and the plan is verified, routed and flown
    again. Runs with lazy verification and ``perceive.evidence='combined'`` (the 'single' policy
    and the eager pass keep the paper's one-answer plan)."""
    flown_replans: int = 4
    """Most replans after flown 'no's (each costs one call per POI for its check, plus whatever
    the re-verification asks; only a plan whose pictures the check turns down pays). Measured on
    the 16 sim:gpt-4o robustness plans that failed a POI (docs/experiments.md): 2 replans served
    17 of their 34 POIs at 27.1 calls, 5 served 22 at 38.1."""

    def __post_init__(self):
        check_fields(self, "config", RULES)  # one ConfigError naming the field, what it must be and what it got
        for what in ("start", "end"):
            v = getattr(self, what)
            if isinstance(v, str) and v not in ("auto", "home"):
                raise ConfigError(f"config.{what} must be [x, y, z] (metres), 'home', 'auto' or null, not {v!r}")

    def ablation(self, name: str) -> PlanConfig:
        """This config with one ablation of paper Table II applied."""
        if name == "full":
            return self
        if name == "no_smoothing":
            return dataclasses.replace(self, smooth=dataclasses.replace(self.smooth, smooth=False))
        if name == "no_simplify_no_smoothing":
            return dataclasses.replace(self, smooth=dataclasses.replace(self.smooth, smooth=False, simplify=False))
        if name == "low_resolution":
            return dataclasses.replace(self, perceive=dataclasses.replace(
                self.perceive, render_size=max(32, self.perceive.render_size // 2)))
        if name == "paper_mode":
            return dataclasses.replace(self, perceive=dataclasses.replace(  # every node judged, as the paper does
                self.perceive, mode="per_poi", gate=False, lazy=False))
        raise ConfigError(f"unknown ablation {name!r}; valid: {', '.join(ABLATIONS)}")

    def to_dict(self) -> dict:
        return jsonable(dataclasses.asdict(self))

    @staticmethod
    def from_dict(data: dict) -> PlanConfig:
        """A config from nested dicts, e.g. {"roadmap": {"n_samples": 400}, "vehicle": "tello"}."""
        return _from_dict(PlanConfig, data, "config")


def _from_dict(cls, data: dict, where: str):
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping of settings, e.g. {{\"n_samples\": 400}}, got {data!r}"[:300])
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(fields)
    if unknown:
        raise ConfigError(f"unknown key(s) {sorted(map(str, unknown))} in {where}; valid: {', '.join(fields)}")
    hints = typing.get_type_hints(cls)
    kw = {}
    defaults = cls()
    for k, v in data.items():
        cur = getattr(defaults, k)
        if dataclasses.is_dataclass(cur):
            kw[k] = _from_dict(type(cur), v, f"{where}.{k}")
            continue
        if isinstance(v, list):  # JSON / YAML lists become tuples (configs are frozen and hashable)
            v = tuple(v)
        if not matches(v, hints[k]):  # before construction: a field's own checks then see the right types
            raise ConfigError(f"{where}.{k} must be {describe(hints[k])}, got {v!r}"[:300])
        kw[k] = v
    try:
        return cls(**kw)
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{where}: {e}") from None


def check_seed(seed) -> int:
    """``seed`` if it is an integer in [0, MAX_SEED], else ConfigError saying so."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= MAX_SEED:
        raise ConfigError(f"seed must be an integer from 0 to {MAX_SEED}, got {seed!r}")
    return int(seed)


def load_config(path: str | Path | dict) -> PlanConfig:
    """A PlanConfig from a JSON or YAML file (or from the mapping such a file holds)."""
    if isinstance(path, dict):
        return PlanConfig.from_dict(path)
    if not isinstance(path, (str, Path)):
        raise ConfigError(f"load_config takes a JSON/YAML file path or a mapping, not {type(path).__name__}")
    data = read_mapping_file(path, ConfigError, "config") or {}
    return PlanConfig.from_dict(data)


def jsonable(x):
    """x with numpy arrays and scalars turned into JSON-ready lists and numbers."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


def choose_vehicle(scene: Scene, name: str) -> Vehicle:
    """The vehicle preset ``name``, or for "auto": rov under water, tello indoors, quadrotor otherwise."""
    if name != "auto":
        return get_vehicle(name)
    if scene.medium == "water":
        return get_vehicle("rov")
    return get_vehicle("tello" if scene.diagonal < 25.0 else "quadrotor")


def resolve_position(scene: Scene, value, what: str):
    """A start/end position (3,) metres or None (free): from None, (x, y, z), "home" (the scene's
    home) or "auto" (home when the scene has one, else free)."""
    if value is None:
        return None
    if not isinstance(value, str):
        p = np.asarray(value, float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"{what} must be [x, y, z] (metres), 'home', 'auto' or null, not {value!r}")
        return p
    if value == "auto":
        return None if scene.home is None else np.asarray(scene.home, float)
    if value != "home":
        raise ConfigError(f"{what} must be [x, y, z], 'home', 'auto' or null, not {value!r}")
    if scene.home is None:
        raise ConfigError(f"scene {scene.name!r} has no home position (sidecar key 'home'); give {what} as [x, y, z]")
    return scene.home
