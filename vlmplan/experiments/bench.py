"""`vlmplan bench`: timings printed as figures and ratios against a baseline run in the same process."""

from __future__ import annotations

import time

import numpy as np


def bench_render(scene_name: str = "city_block", size: int = 512, repeats: int = 3) -> str:
    """Six size x size views with colour, depth and ids, against trimesh's own first-hit query
    (``mesh.ray.intersects_location``) for the same rays, which gives hit points only."""
    from ..geometry import collider, flight_region
    from ..render import six_views
    from ..scenes import load_scene

    scene = load_scene(scene_name)
    col = collider(scene)
    region = flight_region(scene)
    rng = np.random.default_rng(0)
    pts = rng.uniform(region[0], region[1], size=(64, 3))
    pts = pts[~col.inside(pts)][:repeats]
    t = time.perf_counter()
    six_views(scene, pts[0], 64)  # builds the BVH, warms caches
    bvh_s = time.perf_counter() - t
    t = time.perf_counter()
    views = [six_views(scene, p, size) for p in pts]
    ours = (time.perf_counter() - t) / len(pts)
    t = time.perf_counter()
    for vs in views:
        for v in vs:
            d = v.camera.ray_directions()
            scene.mesh.ray.intersects_location(np.broadcast_to(v.camera.position, d.shape), d, multiple_hits=False)
    base = (time.perf_counter() - t) / len(pts)
    rays = 6 * size * size
    return "\n".join([
        f"render: {scene_name} ({scene.n_faces:,} triangles), six {size}x{size} views, mean of {len(pts)} positions",
        f"  BVH build + first view            {bvh_s:8.3f} s (once per scene)",
        f"  six_views (rgb + depth + ids)     {ours:8.3f} s   {rays / ours / 1e6:6.2f} Mrays/s   (target < 1 s)",
        f"  trimesh intersects_location       {base:8.3f} s   {rays / base / 1e6:6.2f} Mrays/s   (hit points only)",
        f"  ratio trimesh / six_views         {base / ours:8.2f}x",
    ])


def bench_route_text() -> str:
    from .bench_route import bench_route, format_table

    title = "route: GTSP solvers (exact, and lns with its proven gap) on random instances (k POIs x m candidates)"
    return title + "\n" + format_table(bench_route(progress=False))


def bench_trajopt_text() -> str:
    from .bench_trajopt import bench_trajopt, format_table

    return "trajopt:\n" + format_table(bench_trajopt())


def run(what: str = "all") -> str:
    parts = []
    if what in ("render", "all"):
        parts.append(bench_render())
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
