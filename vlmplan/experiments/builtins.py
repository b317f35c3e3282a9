"""`vlmplan bench builtins`: every built-in request planned with the oracle and graded per POI.

For each built-in scene and each of its example requests: one plan with the ``oracle`` judge and
the default configuration (800 samples; ``n_samples`` to change it), then for every POI, from
the plan's own outputs and the scene's annotations (vlmplan.relations, the paper's IV-A
definitions): does the visit position satisfy the relation, and how far (degrees) is the box
centre from the flown camera axis at the visit time. The table also lists the plan's steps,
distance, judge calls and POI coverage. These are ground-truth runs: the oracle, not a VLM.
"""

from __future__ import annotations

import csv
import io
import time
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PoiCheck:
    scene: str
    request: int
    poi: str
    relation: str
    relation_ok: bool | None
    """The paper's relation at the visit position (None: undefined, in_front without a front)."""
    angle_deg: float
    """Angle between the flown camera axis at the visit and the direction to the box centre (0 when
    the visit is inside the box, where every direction looks at it)."""
    distance_m: float
    steps: int
    distance_flown_m: float
    calls: int
    coverage: float | None
    seconds: float
    error: str = ""


def _ray_hits_box(origin: np.ndarray, direction: np.ndarray, bounds: np.ndarray) -> bool:
    """Whether the ray origin + t direction (t >= 0) meets the axis-aligned box (slab test)."""
    d = np.where(np.abs(direction) < 1e-12, 1e-12, direction)
    t0, t1 = (bounds[0] - origin) / d, (bounds[1] - origin) / d
    near, far = np.minimum(t0, t1).max(), np.maximum(t0, t1).min()
    return bool(far >= max(near, 0.0))


def check_plan(plan) -> list[dict]:
    """Per POI of a finished Plan: relation at the visit and camera angle to the box centre (0
    where the object cannot be framed whole, from inside it or where its bounding sphere is wider
    than the keyframe's field of view, and the camera ray meets its box)."""
    from ..relations import Box, box_distance, relation_truth

    out = []
    for i, poi in enumerate(plan.task.pois):
        obj = plan.scene.object(poi.name)
        p, d = plan.visit_positions[i], plan.visit_directions[i]
        truth = relation_truth(p[None], Box.of(obj), poi.relation)
        c = obj.center - p
        radius = 0.5 * float(np.linalg.norm(obj.bounds[1] - obj.bounds[0]))
        too_big = radius >= np.linalg.norm(c) * np.sin(np.radians(plan.config.keyframe_fov_deg) / 2)
        if too_big and _ray_hits_box(p, d, obj.bounds):  # inside, or larger than the view: aimed at it is 0
            ang = 0.0
        else:
            ang = float(np.degrees(np.arccos(np.clip(c @ d / max(np.linalg.norm(c), 1e-12), -1, 1))))
        out.append({"poi": poi.name, "relation": poi.relation, "relation_ok": None if truth is None else bool(truth[0]),
                    "angle_deg": ang, "distance_m": float(box_distance(p[None], obj.bounds)[0])})
    return out


def run_builtins(scenes=None, n_samples: int | None = None, seed: int = 0, progress: bool = True) -> list[PoiCheck]:
    """Plan and check every request of the given built-in scenes (default: all)."""
    import dataclasses

    from ..progress import tqdm

    from ..pipeline import PlanConfig, plan
    from ..scenes import load_scene, scene_names

    names = list(scenes or scene_names())
    config = PlanConfig()
    if n_samples:
        config = dataclasses.replace(config, roadmap=dataclasses.replace(config.roadmap, n_samples=int(n_samples)))
    jobs = [(n, i) for n in names for i in range(len(load_scene(n).requests))]
    rows: list[PoiCheck] = []
    for name, i in tqdm(jobs, desc="built-in requests", disable=not progress):
        scene = load_scene(name)
        t0 = time.perf_counter()
        try:
            p = plan(scene, scene.requests[i], vlm="oracle", config=config, seed=seed, progress=False)
        except Exception as e:  # a failed plan is a row, and the sweep goes on
            rows.append(PoiCheck(name, i, "-", "-", False, float("nan"), float("nan"), 0, 0.0, 0, None,
                                 time.perf_counter() - t0, f"{type(e).__name__}: {e}"))
            continue
        dt = time.perf_counter() - t0
        m = p.metrics
        for c in check_plan(p):
            rows.append(PoiCheck(name, i, c["poi"], c["relation"], c["relation_ok"], c["angle_deg"], c["distance_m"],
                                 m["steps"], m["distance_m"], m["vlm"]["calls"], m["poi_coverage"], dt))
    return rows


def format_table(rows: list[PoiCheck]) -> str:
    """A markdown table, then a summary line."""
    lines = ["| scene | request | POI | relation | holds | camera angle (deg) | distance to box (m) | steps | "
             "flown (m) | judge calls | POI coverage | s |", "|" + "---|" * 12]
    for r in rows:
        lines.append(f"| {r.scene} | {r.request} | {r.poi} | {r.relation} | {r.relation_ok} | {r.angle_deg:.1f} | "
                     f"{r.distance_m:.1f} | {r.steps} | {r.distance_flown_m:.1f} | {r.calls} | {r.coverage} | "
                     f"{r.seconds:.1f} |" + (f" {r.error}" if r.error else ""))
    ok = [r for r in rows if not r.error]
    held = sum(1 for r in ok if r.relation_ok)
    aimed = sum(1 for r in ok if r.angle_deg <= 25.0)
    plans = {(r.scene, r.request): r for r in ok}
    lines.append("")
    lines.append(f"{len(plans)} plans, {len(ok)} POIs: relation holds at {held}/{len(ok)} visits, camera within 25 deg "
                 f"of the box centre at {aimed}/{len(ok)}; failed plans: {len({(r.scene, r.request) for r in rows if r.error})}; "
                 f"mean judge calls per plan {np.mean([r.calls for r in plans.values()]) if plans else float('nan'):.1f} "
                 "(oracle judge: ground truth, not a VLM)")
    return "\n".join(lines)


def to_csv(rows: list[PoiCheck]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf)
    fields = list(PoiCheck.__dataclass_fields__)
    w.writerow(fields)
    for r in rows:
        w.writerow([getattr(r, f) for f in fields])
    return buf.getvalue()
