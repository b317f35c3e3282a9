"""plan(): the stages composed, keeping every intermediate; plan.json (version 1) in and out.

    scene + request --extract--> Task --build_roadmap--> Roadmap --perceive--> Perception
      --route--> Route --smooth_route--> Smoothed --optimize_trajectory--> trajectory + directions

A notebook can call any stage itself and continue from its output; ``plan`` only composes them.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ConfigError, NoCandidates, TaskError
from .geometry import collider
from .perceive import PerceiveConfig, Perception, perceive, refine
from .prm import Roadmap, RoadmapConfig, build_roadmap
from .route import Route, build_route
from .scene import Scene
from .scenes import load_scene
from .smooth import SmoothConfig, Smoothed, smooth_route
from .task import Task
from .trajopt import TrajoptConfig, optimize_trajectory
from .vlm import VLM, make_vlm

PLAN_VERSION = 1
ABLATIONS = ("full", "no_smoothing", "no_simplify_no_smoothing", "low_resolution", "paper_mode")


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
    """Routing solver: auto (fastest exact), dp, dfj, mtz, greedy, random."""
    vehicle: str = "auto"
    """Vehicle preset (tello, quadrotor, rov) or auto: rov under water, tello indoors (scene
    diagonal < 25 m), quadrotor otherwise."""
    start: tuple[float, float, float] | str | None = None
    """Take-off position (metres), "home" (the scene's home position), or None for a free start."""
    end: tuple[float, float, float] | str | None = None
    """Landing position (metres), "home", or None for a free end."""
    clip_model: str | None = None
    """Local CLIP model dir (e.g. openai/clip-vit-base-patch32 saved with save_pretrained) for
    the CLIP-score metric; None = not computed (no weights ship with vlmplan)."""
    trajectory_samples: int = 400
    """Dense samples written to plan.json."""
    keyframe_size: tuple[int, int] = (512, 384)
    """Pixels (width, height) of the keyframe rendered at each POI visit."""
    keyframe_fov_deg: float = 50.0
    """Vertical field of view of the inspection camera at the keyframes, degrees."""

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
            return dataclasses.replace(self, perceive=dataclasses.replace(self.perceive, mode="per_poi"))
        raise ConfigError(f"unknown ablation {name!r}; valid: {', '.join(ABLATIONS)}")

    def to_dict(self) -> dict:
        return _jsonable(dataclasses.asdict(self))

    @staticmethod
    def from_dict(data: dict) -> PlanConfig:
        """A config from nested dicts, e.g. {"roadmap": {"n_samples": 400}, "vehicle": "tello"}."""
        return _from_dict(PlanConfig, data, "config")


def _from_dict(cls, data: dict, where: str):
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(fields)
    if unknown:
        raise ConfigError(f"unknown key(s) {sorted(unknown)} in {where}; valid: {', '.join(fields)}")
    kw = {}
    defaults = cls()
    for k, v in data.items():
        cur = getattr(defaults, k)
        if dataclasses.is_dataclass(cur):
            kw[k] = _from_dict(type(cur), v, f"{where}.{k}")
        elif isinstance(v, list):  # JSON / YAML lists become tuples (configs are frozen and hashable)
            kw[k] = tuple(v)
        else:
            kw[k] = v
    try:
        return cls(**kw)
    except TypeError as e:
        raise ConfigError(f"{where}: {e}") from None


def load_config(path: str | Path) -> PlanConfig:
    """A PlanConfig from a JSON or YAML file."""
    from .fileio import read_mapping_file

    data = read_mapping_file(path, ConfigError, "config") or {}
    return PlanConfig.from_dict(data)


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


def choose_vehicle(scene: Scene, name: str):
    from .vehicles import get_vehicle

    if name != "auto":
        return get_vehicle(name)
    if scene.medium == "water":
        return get_vehicle("rov")
    return get_vehicle("tello" if scene.diagonal < 25.0 else "quadrotor")


@dataclass(eq=False)
class Plan:
    """Everything a run produced, stage by stage."""

    scene: Scene
    request: str | None
    task: Task
    roadmap: Roadmap
    perception: Perception
    route: Route
    smoothed: Smoothed
    trajopt: object
    """vlmplan.trajopt.TrajoptResult."""
    directions: np.ndarray
    """(n, 3) unit camera directions at ``sample_t``."""
    sample_t: np.ndarray
    """(n,) seconds: the dense samples written to plan.json."""
    visit_times: dict[str, float]
    """POI name -> time (s) of its visit on the trajectory."""
    visit_positions: np.ndarray
    """(k, 3) positions on the trajectory at each POI's visit (Task.pois order)."""
    visit_directions: np.ndarray
    """(k, 3) camera directions at the visits."""
    vlm: VLM
    config: PlanConfig
    seed: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    ground_truth: list = field(default_factory=list)

    @property
    def trajectory(self):
        return self.trajopt.trajectory

    def to_dict(self) -> dict:
        """The plan.json (version 1) content."""
        traj = self.trajectory
        pos = traj.position(self.sample_t)
        wps = []
        for p, serves, tgt in zip(self.smoothed.positions, self.smoothed.pois, self.smoothed.targets):
            wps.append({"position": p.tolist(), "poi": self.task.pois[serves[0]].name if serves else None,
                        "pois": [self.task.pois[i].name for i in serves],
                        "look_at": None if tgt is None else np.asarray(tgt).tolist()})
        visits = sorted(({"poi": p.name, "t": float(self.visit_times[p.name]),
                          "position": self.visit_positions[i].tolist(),
                          "direction": self.visit_directions[i].tolist(), "relation": p.relation}
                         for i, p in enumerate(self.task.pois)), key=lambda v: v["t"])
        metrics = {k: v for k, v in self.metrics.items() if k != "vlm"}
        return _jsonable({
            "version": PLAN_VERSION,
            "scene": {"name": self.scene.name, "source": self.scene.source, "up": "z", "units": "m",
                      "triangles": self.scene.n_faces, "medium": self.scene.medium},
            "request": self.request,
            "task": self.task.to_dict(),
            "config": self.config.to_dict(),
            "seed": self.seed,
            "waypoints": wps,
            "visits": visits,
            "trajectory": {"t": self.sample_t.tolist(), "position": pos.tolist(),
                           "direction": self.directions.tolist(), "bezier": traj.to_dict(),
                           "certified": bool(self.trajopt.certified),
                           "min_clearance_m": float(self.trajopt.min_clearance)},
            "metrics": metrics,
            "vlm": self.metrics.get("vlm", {"backend": self.vlm.spec}),
            "timings_s": {k: round(v, 3) for k, v in self.timings.items()},
        })

    def save(self, out_dir: str | Path, html: bool = True, figures: bool = True) -> Path:
        """Write plan.json, scene.html (static meshcat), plan.png and keyframes/ under out_dir."""
        from .render import save_png

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "plan.json").write_text(json.dumps(self.to_dict(), indent=1))
        kf = out / "keyframes"
        kf.mkdir(exist_ok=True)
        for g in self.ground_truth:
            if g.get("view") is not None:
                save_png(g["view"].rgb, kf / f"{_slug(g['poi'])}.png")
        for c in self.route.visits:
            if c.keyframe is not None:
                save_png(c.keyframe, kf / f"{_slug(c.poi)}_candidate_view.png")
        transcript = getattr(self.vlm, "transcript", None)
        if transcript:
            from .vlm.cache import write_transcript

            write_transcript(out / "transcript.jsonl", self.vlm.backend_id, transcript,
                             getattr(self.vlm, "image_size", 512))
        if figures:
            from .viz.figures import save_plan_figures

            save_plan_figures(self, out)
        if html:
            from .viz.meshcat_scene import write_static_html

            write_static_html(self, out / "scene.html")
        return out


def _slug(name: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in name.lower()).strip("_")


def load_plan(path: str | Path) -> dict:
    """Read a plan.json (a path to the file or to its directory) and check its version."""
    p = Path(path)
    if p.is_dir():
        p = p / "plan.json"
    if not p.exists():
        raise ConfigError(f"plan file not found: {p}")
    data = json.loads(p.read_text())
    if data.get("version") != PLAN_VERSION:
        raise ConfigError(f"{p} is plan version {data.get('version')!r}; this vlmplan reads version {PLAN_VERSION}")
    return data


def plan(scene: Scene | str, request: str | None = None, task: Task | None = None, vlm: VLM | str = "oracle",
         config: PlanConfig = PlanConfig(), seed: int = 0, progress: bool = True, segmenter=None,
         **vlm_options) -> Plan:
    """Plan an inspection flight for ``request`` (or a ready ``task``) in ``scene``.

    vlm: a backend spec or instance (vlmplan.vlm); vlm_options go to make_vlm. segmenter: a
    Segmenter (default: ground truth from the renderer's object ids, which needs annotated
    objects; vlmplan.segment_hf.GroundedSAMSegmenter for real masks).
    """
    from .metrics import ground_truth_visits, plan_metrics
    from .orient import blend_directions, poi_directions

    timings: dict[str, float] = {}
    scene = load_scene(scene) if isinstance(scene, str) else scene
    if vlm_options or isinstance(vlm, str):
        opts = dict(vlm_options)
        if isinstance(vlm, str) and vlm.startswith("sim:"):
            opts.setdefault("seed", seed)
        vlm = make_vlm(vlm, **opts)
    if task is None and request is None:
        raise TaskError("give a request (text) or a task")
    from .segment import default_segmenter_spec, make_segmenter

    segmenter = make_segmenter(segmenter if segmenter is not None else default_segmenter_spec(vlm.spec))
    segmenter.check_scene(scene)
    config = dataclasses.replace(config, roadmap=dataclasses.replace(config.roadmap, seed=seed))
    t = time.perf_counter()
    if task is None:
        extra = {"scene": scene} if vlm.needs_scene else {}
        task = vlm.extract(request, scene_hint=list(scene.object_names), **extra)
    if vlm.needs_scene:
        for p in task.pois:
            scene.object(p.name)  # an unknown object is a clear error before any work
    timings["extract"] = time.perf_counter() - t
    t = time.perf_counter()
    roadmap = build_roadmap(scene, config.roadmap)
    timings["roadmap"] = time.perf_counter() - t
    t = time.perf_counter()
    perception = perceive(scene, roadmap, task, vlm, config.perceive, segmenter, request=request, progress=progress,
                          require_all=False)
    if config.refine_rounds > 0:
        roadmap, perception = refine(scene, roadmap, perception, vlm, config.perceive, config.refine_rounds,
                                     segmenter=segmenter, request=request, progress=progress, seed=seed)
    for p, cs in zip(task.pois, perception.candidates):
        if not cs:
            raise NoCandidates(p.name, p.relation, roadmap.n)
    timings["perceive"] = time.perf_counter() - t
    t = time.perf_counter()
    rt = build_route(scene, roadmap, perception, start=_position(scene, config.start, "start"),
                     end=_position(scene, config.end, "end"), method=config.route_method, seed=seed)
    timings["route"] = time.perf_counter() - t
    t = time.perf_counter()
    sm = smooth_route(scene, rt, task, vlm, roadmap.margin, config.smooth, config.perceive, segmenter, request=request)
    timings["smooth"] = time.perf_counter() - t
    t = time.perf_counter()
    tcfg = config.trajopt
    tcfg = dataclasses.replace(
        tcfg, vehicle=choose_vehicle(scene, config.vehicle) if tcfg.vehicle is None else tcfg.vehicle,
        margin=roadmap.margin if tcfg.margin is None else tcfg.margin)
    waypoints, is_poi = sm.positions, sm.is_poi
    tres = optimize_trajectory(collider(scene), waypoints, is_poi, tcfg)
    timings["trajopt"] = time.perf_counter() - t
    traj = tres.trajectory
    # visits: time of each POI waypoint on the curve, camera toward its target
    poi_w = [w for w, s in enumerate(sm.pois) if s]
    w_times = np.asarray(tres.poi_times, float)
    visit_times, vpos, vdir = {}, np.zeros((len(task.pois), 3)), np.zeros((len(task.pois), 3))
    key_t, key_d = [], []
    by_poi = {c.poi_index: c for c in rt.visits}
    for w, tw in zip(poi_w, w_times):
        p_on = traj.position(np.array([tw]))[0]
        for k, i in enumerate(sm.pois[w]):
            # the first POI's target was re-confirmed by smoothing; a clone keeps its candidate's
            target = sm.targets[w] if k == 0 else by_poi[i].target
            if target is None:
                target = scene.object(task.pois[i].name).center if scene.find_object(task.pois[i].name) else p_on + 1
            d = poi_directions(p_on[None], np.asarray(target, float)[None])[0]
            if k == 0:
                key_t.append(tw)
                key_d.append(d)
            visit_times[task.pois[i].name] = float(tw)
            vpos[i], vdir[i] = p_on, d
    key_t, key_d = np.array(key_t), np.array(key_d)
    # the camera may not turn faster than the vehicle allows: fly the same path slower if it would
    scale = yaw_rate_scale(traj, key_t, key_d, tres.vehicle.yaw_rate_max)
    window = 5.0
    if scale > 1.0:
        traj = traj.time_scaled(scale)
        tres = dataclasses.replace(tres, trajectory=traj, poi_times=np.asarray(tres.poi_times) * scale,
                                   waypoint_times=np.asarray(tres.waypoint_times) * scale,
                                   max_speed=tres.max_speed / scale, max_acceleration=tres.max_acceleration / scale**2,
                                   notes=tuple(tres.notes) + (f"slowed x{scale:.2f} for the camera's yaw rate",))
        key_t, window = key_t * scale, window * scale
        visit_times = {k: v * scale for k, v in visit_times.items()}
    sample_t = np.linspace(0.0, traj.duration, config.trajectory_samples)
    dirs = blend_directions(traj, key_t, key_d, sample_t, window=window)
    out = Plan(scene, request, task, roadmap, perception, rt, sm, tres, dirs, sample_t, visit_times, vpos, vdir,
               vlm, config, seed, timings)
    if scene.objects:
        out.ground_truth = ground_truth_visits(scene, task, vpos, vdir, config.keyframe_size, config.keyframe_fov_deg)
    out.metrics = plan_metrics(out)
    out.metrics["vlm"]["segmenter"] = segmenter.spec
    if config.clip_model:
        from .metrics import clip_scores

        per_poi = clip_scores(out, config.clip_model)
        out.metrics["clip_per_poi"] = per_poi
        out.metrics["clip"] = float(np.nanmean(list(per_poi.values())))
    else:
        out.metrics["clip"] = None
    return out


def yaw_rate_scale(traj, key_t: np.ndarray, key_d: np.ndarray, yaw_rate_max_deg_s: float, n: int = 1500) -> float:
    """Factor (>= 1) by which to slow the whole flight so the blended camera yaw rate stays within
    the limit. Yaw is ill-defined looking straight up or down, so samples whose direction is within
    ~15 degrees of vertical are ignored. Slowing the path and the key times together divides every
    angular rate by the factor, so one scaling suffices."""
    from .orient import blend_directions, max_yaw_rate

    if len(key_t) == 0 or not yaw_rate_max_deg_s or traj.duration <= 0:
        return 1.0
    t = np.linspace(0.0, traj.duration, n)
    peak = max_yaw_rate(blend_directions(traj, key_t, key_d, t), t)
    return max(1.0, 1.02 * peak / yaw_rate_max_deg_s)


def _position(scene: Scene, value, what: str):
    """A start/end position: None, (x, y, z), or "home" (the scene's home)."""
    if value is None or not isinstance(value, str):
        return value
    if value != "home":
        raise ConfigError(f"{what} must be [x, y, z], 'home' or null, not {value!r}")
    if scene.home is None:
        raise ConfigError(f"scene {scene.name!r} has no home position (sidecar key 'home'); give {what} as [x, y, z]")
    return scene.home
