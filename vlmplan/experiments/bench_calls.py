"""`vlmplan bench calls`: judge calls per plan over the built-in requests, by judging strategy.

Every built-in request (or those of ``scenes``) is planned with the oracle judge four times, the
same roadmap and seed each time, changing only how Stage I spends judge calls:

=========  =====================================================================================
paper      one call per node and POI, every node judged (the paper's)
batched    one call per node for all POIs, every node judged
gated      batched, and only the POIs the segmenter finds salient at a node, only where the
           relation can hold w.r.t. the located box (verifier); every such node judged
lazy       gated, and only the prospects the route visits are judged, re-routing after each 'no'
           (vlmplan.verify; the default)
=========  =====================================================================================

Next to the calls (extraction, perception, smoothing) stand what a reduction could lose: the
candidates found, the route cost, POI coverage and relation satisfaction (graded with the
paper's definitions, vlmplan.relations), so a cheaper mode that loses a POI shows. Oracle runs:
ground truth, not a VLM.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

MODES = ("paper", "batched", "gated", "lazy")


def mode_config(config, mode: str):
    """``config`` with Stage I's judging strategy set to ``mode`` (one of MODES)."""
    p = config.perceive
    table = {"paper": dict(mode="per_poi", gate=False, lazy=False), "batched": dict(mode="batched", gate=False, lazy=False),
             "gated": dict(mode="batched", gate=True, verify=True, lazy=False),
             "lazy": dict(mode="batched", gate=True, verify=True, lazy=True)}
    if mode not in table:
        raise ValueError(f"unknown judging mode {mode!r}; valid: {', '.join(MODES)}")
    return dataclasses.replace(config, perceive=dataclasses.replace(p, **table[mode]))


@dataclass(frozen=True)
class CallsRow:
    scene: str
    request: int
    mode: str
    calls: int
    calls_extract: int
    calls_perceive: int
    calls_smooth: int
    rounds: int
    """Batches of calls sent together (usage.rounds): the judge's wall time is about rounds x latency."""
    candidates: int
    route_cost_m: float
    coverage: float | None
    relation: float | None
    seconds: float
    error: str = ""


def run_calls(scenes=None, modes=MODES, n_samples: int | None = None, seed: int = 0, requests=None,
              progress: bool = True, log=None) -> list[CallsRow]:
    """One plan per (built-in request, mode); see the module docstring. ``log``: a function
    given each row as it is done (a long sweep shows its progress)."""
    from tqdm.auto import tqdm

    from ..pipeline import PlanConfig, plan
    from ..scenes import load_scene, scene_names

    base = PlanConfig()
    if n_samples:
        base = dataclasses.replace(base, roadmap=dataclasses.replace(base.roadmap, n_samples=int(n_samples)))
    names = list(scenes or scene_names())
    jobs = [(n, i, m) for n in names for i in (requests if requests is not None else range(len(load_scene(n).requests)))
            for m in modes]
    rows = []
    for name, i, mode in tqdm(jobs, desc="plans", disable=not progress):
        scene = load_scene(name)
        t0 = time.perf_counter()
        try:
            p = plan(scene, scene.requests[i], vlm="oracle", config=mode_config(base, mode), seed=seed, progress=False)
        except Exception as e:  # a failed plan is a row
            rows.append(CallsRow(name, i, mode, 0, 0, 0, 0, 0, 0, float("nan"), None, None, time.perf_counter() - t0,
                                 f"{type(e).__name__}: {e}"))
            continue
        v = p.metrics["vlm"]
        rows.append(CallsRow(name, i, mode, v["calls"], v["calls"] - v["calls_perceive"] - v["calls_smooth"],
                             v["calls_perceive"], v["calls_smooth"], v["rounds"], sum(p.metrics["candidates"].values()),
                             p.metrics["route_cost_m"], p.metrics["poi_coverage"], p.metrics["relation_satisfaction"],
                             time.perf_counter() - t0))
        if log is not None:
            log(rows[-1])
    return rows


def _mean(xs):
    xs = [x for x in xs if x is not None and np.isfinite(x)]
    return float(np.mean(xs)) if xs else float("nan")


def format_table(rows: list[CallsRow]) -> str:
    """Per plan and mode, then a summary per mode with ratios to the paper mode."""
    lines = ["| scene | request | mode | calls | extract | perceive | smooth | rounds | candidates | route cost (m) | "
             "POI coverage | relation satisfaction | s |", "|" + "---|" * 13]
    for r in rows:
        lines.append(f"| {r.scene} | {r.request} | {r.mode} | {r.calls} | {r.calls_extract} | {r.calls_perceive} | "
                     f"{r.calls_smooth} | {r.rounds} | {r.candidates} | {r.route_cost_m:.1f} | {r.coverage} | {r.relation} | "
                     f"{r.seconds:.1f} |" + (f" {r.error}" if r.error else ""))
    modes = [m for m in MODES if any(r.mode == m for r in rows)]
    paper = _mean([r.calls for r in rows if r.mode == "paper" and not r.error])
    lines += ["", "| mode | plans | failed | mean calls | x paper | mean perceive | mean smooth | mean rounds | "
              "mean candidates | mean route cost (m) | mean POI coverage | mean relation satisfaction |",
              "|" + "---|" * 12]
    for m in modes:
        ok = [r for r in rows if r.mode == m and not r.error]
        calls = _mean([r.calls for r in ok])
        lines.append(f"| {m} | {len(ok)} | {sum(1 for r in rows if r.mode == m and r.error)} | {calls:.1f} | "
                     f"{calls / paper if paper == paper and paper else float('nan'):.3f} | "
                     f"{_mean([r.calls_perceive for r in ok]):.1f} | {_mean([r.calls_smooth for r in ok]):.1f} | "
                     f"{_mean([r.rounds for r in ok]):.1f} | "
                     f"{_mean([r.candidates for r in ok]):.1f} | {_mean([r.route_cost_m for r in ok]):.1f} | "
                     f"{_mean([r.coverage for r in ok]):.3f} | {_mean([r.relation for r in ok]):.3f} |")
    lines.append("(oracle judge: ground truth, not a VLM; the paper reports 89.12 calls per run)")
    return "\n".join(lines)
