"""`vlmplan bench`: timings printed as figures and ratios against a baseline run in the same process."""

from __future__ import annotations




def bench_route_text() -> str:
    from .bench_route import bench_route, format_table

    title = "route: GTSP solvers (exact, and lns with its proven gap) on random instances (k POIs x m candidates)"
    return title + "\n" + format_table(bench_route(progress=False))


def bench_trajopt_text() -> str:
    from .bench_trajopt import bench_trajopt, format_table

    return "trajopt:\n" + format_table(bench_trajopt())


def run(what: str = "all") -> str:
    from .bench_engines import bench_render, bench_roadmap

    parts = []
    if what in ("render", "all"):
        parts.append(bench_render())
    if what == "roadmap":
        parts.append(bench_roadmap())
    if what in ("route", "all"):
        parts.append(bench_route_text())
    if what in ("trajopt", "all"):
        parts.append(bench_trajopt_text())
    return "\n\n".join(parts)


def run_named(what: str, scenes=None, n_samples: int | None = None, out: str | None = None,
              latency_s: float | None = None) -> str:
    """`vlmplan bench calls | vlm | plan` (docs/experiments.md); ``out``: also write the table there;
    ``latency_s``: the vlm benchmark's server latency (default 1 s)."""
    from pathlib import Path

    from ..errors import VlmplanError
    from ..scenes import scene_names

    for s in scenes or ():
        if s not in scene_names():
            raise VlmplanError(f"unknown built-in scene {s!r}; valid: {', '.join(scene_names())}")
    if n_samples is not None and n_samples < 1:
        raise VlmplanError(f"--samples must be >= 1, got {n_samples}")
    if latency_s is not None and not (0.0 <= latency_s <= 60.0):
        raise VlmplanError(f"--latency must be between 0 and 60 seconds, got {latency_s:g}")
    if what == "calls":
        from .bench_calls import format_table, run_calls

        text = format_table(run_calls(scenes, n_samples=n_samples))
    elif what == "vlm":
        from .bench_vlm import bench_vlm

        text = bench_vlm(scenes[0] if scenes else "harbor", n_samples=n_samples,
                         latency_s=1.0 if latency_s is None else latency_s)
    elif what == "plan":
        from .bench_plan import bench_plan

        text = bench_plan(scenes, n_samples=n_samples)
    else:
        raise VlmplanError(f"unknown benchmark {what!r}; valid: calls, vlm, plan")
    if out:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(text + "\n")
    return text
