"""Plan: everything a run produced, stage by stage; plan.json (version 1) out and in."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import TMP_PREFIX, check_writable, output_error
from .errors import ConfigError
from .perceive import Perception
from .plan_config import PlanConfig, jsonable
from .prm import Roadmap
from .route import Route
from .scene import Scene
from .smooth import Smoothed
from .task import Task
from .vlm import VLM

PLAN_VERSION = 1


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
    """(k, 3) the flown camera directions at the visit times (what the camera really points at)."""
    vlm: VLM
    config: PlanConfig
    seed: int = 0
    timings: dict[str, float] = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    ground_truth: list = field(default_factory=list)
    camera: object = None
    """vlmplan.orient.CameraSchedule: key directions and visits."""
    targets: dict = field(default_factory=dict)
    """POI index -> (3,) metres: the point the camera looks at for it (from the segmenter's mask)."""
    segmenter: str = ""
    """Spec of the segmenter that ran."""
    start: np.ndarray | None = None
    """(3,) metres: take-off position, or None for a free start."""
    end: np.ndarray | None = None
    """(3,) metres: landing position, or None for a free end."""
    warnings: list = field(default_factory=list)
    """Things a user should know about this plan (one line each)."""
    flown_check: list = field(default_factory=list)
    """The judge's answers about the flown camera's keyframes (vlmplan.flown_check.FlownAnswer
    dicts, every round), empty when the check did not run."""

    @property
    def trajectory(self):
        return self.trajopt.trajectory

    def to_dict(self) -> dict:
        """The plan.json (version 1) content."""
        traj = self.trajectory
        pos = traj.position(self.sample_t)
        wps = []
        dwell = getattr(self.trajopt, "dwell_s", None)
        dwell = np.zeros(len(self.smoothed.positions)) if dwell is None else np.asarray(dwell)
        for w, (p, serves) in enumerate(zip(self.smoothed.positions, self.smoothed.pois)):
            look = [np.asarray(self.targets[i]).tolist() for i in serves if i in self.targets]
            wps.append({"position": p.tolist(), "poi": self.task.pois[serves[0]].name if serves else None,
                        "pois": [self.task.pois[i].name for i in serves],
                        "look_at": look[0] if look else None, "look_at_per_poi": look,
                        "dwell_s": float(dwell[w]) if w < len(dwell) else 0.0})
        chosen = {c.poi_index: c for c in self.route.visits}
        flown = {a["poi"]: a["yes"] for a in self.flown_check}  # the last round's answer per POI
        visits = sorted(({"poi": p.name, "t": float(self.visit_times[p.name]),
                          "position": self.visit_positions[i].tolist(),
                          "direction": self.visit_directions[i].tolist(), "relation": p.relation,
                          "confidence": getattr(chosen.get(i), "confidence", None),
                          "low_confidence": bool(getattr(chosen.get(i), "low_confidence", False)),
                          "flown_check": flown.get(p.name)}
                         for i, p in enumerate(self.task.pois)), key=lambda v: v["t"])
        metrics = {k: v for k, v in self.metrics.items() if k != "vlm"}
        return jsonable({
            "version": PLAN_VERSION,
            "scene": {"name": self.scene.name, "source": self.scene.source, "up": "z", "units": "m",
                      "triangles": self.scene.n_faces, "medium": self.scene.medium},
            "request": self.request,
            "task": self.task.to_dict(),
            "config": self.config.to_dict(),
            "seed": self.seed,
            "start": None if self.start is None else np.asarray(self.start).tolist(),
            "end": None if self.end is None else np.asarray(self.end).tolist(),
            "segmenter": self.segmenter,
            "warnings": list(self.warnings),
            "flown_check": list(self.flown_check),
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
        """Write plan.json, scene.html (static meshcat), plan.png and keyframes/ under out_dir.

        Nothing is half written (vlmplan.atomic): every file is made in a staging folder inside
        out_dir, then renamed into place, plan.json last, so a run killed while saving leaves each
        file complete or absent (and at worst a ``.vlmplan-tmp-*`` folder to delete).
        """
        out = check_writable(out_dir)
        try:
            out.mkdir(parents=True, exist_ok=True)
            stage = Path(tempfile.mkdtemp(dir=out, prefix=TMP_PREFIX + "save-"))
        except OSError as e:
            raise output_error(out, e, "write into") from None
        try:
            self._write_files(stage, html, figures)
            written = sorted(p.relative_to(stage) for p in stage.rglob("*") if p.is_file())
            written.sort(key=lambda r: r == Path("plan.json"))  # plan.json last: it marks a complete save
            for rel in written:
                (out / rel).parent.mkdir(parents=True, exist_ok=True)
                os.replace(stage / rel, out / rel)
        except OSError as e:
            raise output_error(out, e, "write into") from None
        finally:
            shutil.rmtree(stage, ignore_errors=True)
        return out

    def _write_files(self, out: Path, html: bool, figures: bool) -> None:
        from .render import save_png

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


def _slug(name: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in name.lower()).strip("_")


def load_plan(path: str | Path) -> dict:
    """Read a plan.json (a path to the file or to its directory) and check its version."""
    p = Path(path)
    if p.is_dir():
        p = p / "plan.json"
    if not p.exists():
        raise ConfigError(f"plan file not found: {p}")
    try:
        data = json.loads(p.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as e:
        raise ConfigError(f"{p} is not a readable plan.json ({type(e).__name__}: {str(e).splitlines()[0][:120]}); "
                          "it may be truncated or edited: plan again or restore it") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{p} is not a plan: it holds a JSON {type(data).__name__}, not an object")
    check_plan_version(data.get("version"), p)
    return data


def check_plan_version(version, where) -> None:
    """ConfigError unless ``version`` is the plan version this vlmplan reads (naming a newer one)."""
    if version == PLAN_VERSION and not isinstance(version, bool):
        return
    if isinstance(version, int) and not isinstance(version, bool) and version > PLAN_VERSION:
        raise ConfigError(f"{where} is plan version {version}, written by a newer vlmplan; this vlmplan reads "
                          f"version {PLAN_VERSION}: upgrade vlmplan to read it")
    raise ConfigError(f"{where} is plan version {version!r}; this vlmplan reads version {PLAN_VERSION}")
