"""`vlmplan bench render` and `vlmplan bench roadmap`: the ray engines (vlmplan.raycast) side by side
on one scene in one process, as figures and ratios to embree.

render: per engine, the BVH build, first hits of the same 10^6 random rays (Mrays/s), and six
512x512 views (colour with textures, depth, object and face ids: the colour is forced) from the
same free positions, best of ``repeats``; the face ids each engine's views agree on with embree's.
roadmap: ``build_roadmap`` and its distance field on each engine, each on a fresh
copy of the scene (nothing cached between them).
"""

from __future__ import annotations

import os
import time
from contextlib import contextmanager

import numpy as np


def _best(fn, repeats: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def _positions(scene, n: int, seed: int = 0) -> np.ndarray:
    """n free points of the flight region (clearance >= 2 m or 1% of the diagonal), seeded."""
    from ..geometry import collider, flight_region

    region = flight_region(scene)
    rng = np.random.default_rng(seed)
    pts = rng.uniform(region[0], region[1], size=(64 * n, 3))
    return pts[collider(scene, "embree").points_free(pts, max(2.0, 0.01 * scene.diagonal))][:n]


def _coloured(views: list) -> list:
    """The views with their colour shaded (views shade on first use of ``rgb``)."""
    for v in views:
        v.rgb  # noqa: B018
    return views


def render_rows(scene_name: str = "city_block", size: int = 512, n_positions: int = 3, repeats: int = 3,
                n_rays: int = 1_000_000) -> list[dict]:
    """One row per engine: timings and agreement with embree."""
    from .. import render
    from ..geometry import collider
    from ..raycast import available_engines
    from ..scenes import load_scene

    scene = load_scene(scene_name)
    pts = _positions(scene, n_positions)
    rng = np.random.default_rng(1)
    lo, hi = scene.bounds
    origins = rng.uniform(lo, hi, size=(n_rays, 3))
    dirs = rng.normal(size=(n_rays, 3))
    engines = available_engines()[::-1]  # embree first: the baseline
    rows, ref_views, ref_faces = [], None, None
    for name in engines:
        t = time.perf_counter()
        col = collider(scene, name)
        col.first_hit(origins[:1], dirs[:1])
        build = time.perf_counter() - t
        ray_s, (faces, _) = _best(lambda: col.first_hit(origins, dirs), repeats)
        render.six_views(scene, pts[0], 64, engine=name)  # warms the caches
        view_s, views = _best(lambda: [_coloured(render.six_views(scene, p, size, engine=name)) for p in pts],
                              repeats)
        ids = np.concatenate([v.face_id.ravel() for vs in views for v in vs])
        if ref_views is None:
            ref_views, ref_faces = ids, faces
        rows.append({"engine": name, "triangles": scene.n_faces, "build_s": build,
                     "rays_mrays_s": n_rays / ray_s / 1e6, "six_views_s": view_s / len(pts),
                     "views_mrays_s": 6 * size * size * len(pts) / view_s / 1e6,
                     "ray_agree": float(np.mean(faces == ref_faces)),
                     "hit_agree": float(np.mean((faces >= 0) == (ref_faces >= 0))),
                     "view_agree": float(np.mean(ids == ref_views))})
    return rows


def format_render(rows: list[dict], scene_name: str = "city_block", size: int = 512) -> str:
    base = rows[0]
    lines = [f"render: {scene_name} ({base['triangles']:,} triangles); first hits of the same 10^6 random rays and "
             f"six {size}x{size} views (colour with textures, depth, object and face ids) from the same positions, "
             "best of 3",
             "| engine | BVH build (s) | random rays (Mrays/s) | x embree | six views (s) | views (Mrays/s) | x embree "
             "| same face as embree: rays | hit/miss: rays | same face: view pixels |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['engine']} | {r['build_s']:.2f} | {r['rays_mrays_s']:.2f} | "
                     f"{r['rays_mrays_s'] / base['rays_mrays_s']:.2f} | {r['six_views_s']:.3f} | "
                     f"{r['views_mrays_s']:.2f} | {base['six_views_s'] / r['six_views_s']:.2f} | "
                     f"{100 * r['ray_agree']:.3f}% | {100 * r['hit_agree']:.3f}% | {100 * r['view_agree']:.3f}% |")
    return "\n".join(lines)


def bench_render(scene_name: str = "city_block", size: int = 512) -> str:
    return format_render(render_rows(scene_name, size), scene_name, size)


@contextmanager
def default_engine(name: str):
    """Make ``name`` the default ray engine ($VLMPLAN_RAYCAST) for the block."""
    from ..raycast import ENV_VAR

    saved = os.environ.get(ENV_VAR)
    os.environ[ENV_VAR] = name
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop(ENV_VAR, None)
        else:
            os.environ[ENV_VAR] = saved


def roadmap_rows(scene_name: str = "city_block", n_samples: int = 800) -> list[dict]:
    """build_roadmap on each engine, on a fresh load of the scene each (the field is timed apart)."""
    from dataclasses import replace

    from ..geometry import collider
    from ..prm import RoadmapConfig, build_roadmap
    from ..raycast import available_engines
    from ..scenes import load_scene

    rows = []
    for name in available_engines()[::-1]:
        with default_engine(name):
            scene = load_scene(scene_name)
            t = time.perf_counter()
            col = collider(scene)
            col.first_hit(np.zeros((1, 3)), np.ones((1, 3)))
            build = time.perf_counter() - t
            t = time.perf_counter()
            field = col.field
            field_s = time.perf_counter() - t
            t = time.perf_counter()
            rm = build_roadmap(scene, replace(RoadmapConfig(), n_samples=n_samples))
            roadmap_s = time.perf_counter() - t
        rows.append({"engine": name, "build_s": build, "field_s": field_s, "roadmap_s": roadmap_s,
                     "nodes": rm.n, "edges": len(rm.edges), "error_bound": field.error_bound, "voxel": field.voxel})
    return rows


def format_roadmap(rows: list[dict], scene_name: str = "city_block", n_samples: int = 800) -> str:
    base = rows[0]
    lines = [f"roadmap: {scene_name}, {n_samples} samples, each engine on a fresh load of the scene",
             "| engine | BVH build (s) | distance field (s) | field error bound (m) | roadmap after the field (s) "
             "| field + roadmap (s) | x embree | nodes | edges |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        tot = r["field_s"] + r["roadmap_s"]
        lines.append(f"| {r['engine']} | {r['build_s']:.2f} | {r['field_s']:.2f} | {r['error_bound']:.3f} | "
                     f"{r['roadmap_s']:.2f} | {tot:.2f} | {(base['field_s'] + base['roadmap_s']) / tot:.2f} | "
                     f"{r['nodes']} | {r['edges']} |")
    return "\n".join(lines)


def bench_roadmap(scene_name: str = "city_block", n_samples: int = 800) -> str:
    return format_roadmap(roadmap_rows(scene_name, n_samples), scene_name, n_samples)
