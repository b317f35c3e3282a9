"""`vlmplan bench vlm`: VLM wall time against a slow local server, by concurrency and judging mode.

A local OpenAI-compatible server (:class:`vlmplan.testing.OracleServer`, a test double that
answers like the oracle from the annotated scene) replies after ``latency_s`` +- ``jitter_s``
seconds and answers 429 with Retry-After above ``tokens_per_minute``. The planner talks to it
through the real ``openai:`` backend (HTTP, the official SDK, retries with backoff). For each
judging mode (vlmplan.experiments.bench_calls.MODES) and concurrency the table gives the wall
time spent inside the judge (extraction and judging, measured around the backend's calls), the
calls, the rounds (batches of calls sent together: no schedule can beat rounds x latency), the API
retries (429s), and wall / (calls x latency): 1.0 is one call at a time; lower is measured
concurrency. The segmenter is ``ground-truth`` (chosen by name: the twin is annotated),
so gating applies; ``vlm-box`` rows show the real-judge segmenter, which cannot gate.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

DEFAULT_CONCURRENCIES = (1, 4, 8, 16)


@dataclass(frozen=True)
class VlmRow:
    mode: str
    segmenter: str
    concurrency: int
    calls: int
    rounds: int
    """Batches of calls sent together (usage.rounds)."""
    api_retries: int
    vlm_wall_s: float
    plan_s: float
    coverage: float | None
    relation: float | None

    def ratio(self, latency_s: float) -> float:
        return self.vlm_wall_s / max(self.calls * latency_s, 1e-9)


class _Timed:
    """Adds up the wall time spent inside a judge's extract / judge / judge_many calls."""

    def __init__(self, vlm):
        self.seconds = 0.0
        self.depth = 0  # judge() calls judge_many(): count the outermost call only
        for name in ("extract", "judge", "judge_many"):
            setattr(vlm, name, self._wrap(getattr(vlm, name)))

    def _wrap(self, fn):
        def timed(*a, **kw):
            t0 = time.perf_counter()
            self.depth += 1
            try:
                return fn(*a, **kw)
            finally:
                self.depth -= 1
                if self.depth == 0:
                    self.seconds += time.perf_counter() - t0
        return timed


def run_vlm(scene_name: str = "harbor", request: int = 0, modes=("lazy", "gated", "batched"),
            concurrencies=DEFAULT_CONCURRENCIES, latency_s: float = 1.0, jitter_s: float = 0.2,
            tokens_per_minute: int | None = 600_000, n_samples: int | None = None, seed: int = 0,
            segmenters=("ground-truth",)) -> list[VlmRow]:
    """One plan per (mode, segmenter, concurrency) through ``openai:`` against the server."""
    from ..pipeline import PlanConfig, plan
    from ..scenes import load_scene
    from ..testing import OracleServer
    from ..vlm import make_vlm
    from .bench_calls import mode_config

    scene = load_scene(scene_name)
    base = PlanConfig()
    if n_samples:
        base = dataclasses.replace(base, roadmap=dataclasses.replace(base.roadmap, n_samples=int(n_samples)))
    rows = []
    with OracleServer(scene, latency_s=latency_s, jitter_s=jitter_s, tokens_per_minute=tokens_per_minute,
                      seed=seed) as server, server.watching():
        for seg in segmenters:
            for mode in modes:
                for c in concurrencies:
                    vlm = make_vlm("openai:oracle-double", cache=False, base_url=server.base_url, concurrency=c,
                                   backoff_s=0.25)
                    clock = _Timed(vlm)
                    t0 = time.perf_counter()
                    p = plan(scene, scene.requests[request], vlm=vlm, config=mode_config(base, mode), seed=seed,
                             progress=False, segmenter=seg)
                    u = vlm.usage
                    rows.append(VlmRow(mode, seg, c, u.calls, u.rounds, u.api_retries, clock.seconds, time.perf_counter() - t0,
                                       p.metrics["poi_coverage"], p.metrics["relation_satisfaction"]))
    return rows


def choose_concurrency(rows: list[VlmRow], tolerance: float = 0.1) -> int:
    """The smallest concurrency whose VLM wall time (summed over the modes measured) is within
    ``tolerance`` of the best."""
    by = {}
    for r in rows:
        by[r.concurrency] = by.get(r.concurrency, 0.0) + r.vlm_wall_s
    best = min(by.values())
    return min(c for c, s in by.items() if s <= best * (1 + tolerance))


def format_table(rows: list[VlmRow], latency_s: float) -> str:
    lines = ["| mode | segmenter | concurrency | calls | rounds | API retries (429) | VLM wall (s) | calls x latency (s) | "
             "wall / (calls x latency) | rounds x latency (s) | plan (s) | POI coverage | relation satisfaction |",
             "|" + "---|" * 13]
    for r in rows:
        lines.append(f"| {r.mode} | {r.segmenter} | {r.concurrency} | {r.calls} | {r.rounds} | {r.api_retries} | "
                     f"{r.vlm_wall_s:.1f} | {r.calls * latency_s:.1f} | {r.ratio(latency_s):.3f} | "
                     f"{r.rounds * latency_s:.1f} | {r.plan_s:.1f} | {r.coverage} | {r.relation} |")
    lines.append(f"fastest concurrency within 10% (summed over modes): {choose_concurrency(rows)} "
                 "(OracleServer: a test double answering like the oracle, not a VLM)")
    return "\n".join(lines)


def bench_vlm(scene_name: str = "harbor", n_samples: int | None = None, latency_s: float = 1.0, **kw) -> str:
    rows = run_vlm(scene_name, latency_s=latency_s, n_samples=n_samples, **kw)
    head = (f"vlm: {scene_name} request 0 through openai: against a local OracleServer, latency {latency_s:g} s "
            f"+- {kw.get('jitter_s', 0.2):g} s, {kw.get('tokens_per_minute', 600_000)} tokens/min")
    return head + "\n" + format_table(rows, latency_s)
