"""`vlmplan bench plan`: per built-in scene, stage times, judge calls and images of one plan.

Each scene's first request is planned with the oracle and the default configuration (800
samples unless ``n_samples``). Printed: triangles, roadmap nodes, the wall time of each stage
(perceive includes routing with lazy verification, see vlmplan.verify), the non-VLM total, the
judge calls and images, with ratios to the paper's figures (89.12 judge calls per run; its
stage times are "negligible" on an RTX 3080, so only our own total is shown). The oracle counts
no tokens; a prompted backend's tokens are in plan.json's ``vlm`` block. Ground truth, not a VLM.
"""

from __future__ import annotations

import dataclasses
import time

PAPER_CALLS = 89.12
"""Mean judge calls per run reported by the paper."""
STAGES = ("extract", "roadmap", "perceive", "route", "smooth", "trajopt", "camera", "metrics")


def run_plans(scenes=None, n_samples: int | None = None, seed: int = 0, request: int = 0) -> list[dict]:
    from ..pipeline import PlanConfig, plan
    from ..scenes import load_scene, scene_names

    config = PlanConfig()
    if n_samples:
        config = dataclasses.replace(config, roadmap=dataclasses.replace(config.roadmap, n_samples=int(n_samples)))
    rows = []
    for name in scenes or scene_names():
        scene = load_scene(name)
        t0 = time.perf_counter()
        p = plan(scene, scene.requests[request], vlm="oracle", config=config, seed=seed, progress=False)
        total = time.perf_counter() - t0
        v = p.metrics["vlm"]
        rows.append({"scene": name, "triangles": scene.n_faces, "nodes": p.roadmap.n, "total_s": total,
                     **{s: p.timings.get(s, 0.0) for s in STAGES}, "calls": v["calls"], "images": v["images"],
                     "tokens": v["prompt_tokens"] + v["completion_tokens"], "coverage": p.metrics["poi_coverage"],
                     "relation": p.metrics["relation_satisfaction"]})
    return rows


def format_table(rows: list[dict]) -> str:
    head = ("| scene | triangles | nodes | " + " | ".join(f"{s} (s)" for s in STAGES)
            + " | total (s) | calls | x paper calls | images | tokens | POI coverage | relation satisfaction |")
    lines = [head, "|" + "---|" * (len(STAGES) + 10)]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['triangles']:,} | {r['nodes']} | "
                     + " | ".join(f"{r[s]:.2f}" for s in STAGES)
                     + f" | {r['total_s']:.1f} | {r['calls']} | {r['calls'] / PAPER_CALLS:.3f} | {r['images']} | "
                     f"{r['tokens'] or '-'} | {r['coverage']} | {r['relation']} |")
    lines.append("(oracle judge: no VLM time and no tokens; the judge's wall time against a slow server is "
                 "`vlmplan bench vlm`)")
    return "\n".join(lines)


def bench_plan(scenes=None, n_samples: int | None = None) -> str:
    return "plan: the first request of each built-in scene, oracle judge\n" + format_table(run_plans(scenes, n_samples))
