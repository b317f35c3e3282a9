"""Helpers for the scene-file tests: OBJ writing, boxes, box-surface point clouds, sidecars, and an
independent texture lookup."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import trimesh


def texture_colour_at(scene, point) -> np.ndarray:
    """Colour of the textured face containing ``point``, looked up independently of the renderer."""
    tri = scene.vertices[scene.faces]
    textured = np.flatnonzero(scene.face_texture >= 0)
    bary = trimesh.triangles.points_to_barycentric(tri[textured], np.repeat([point], len(textured), 0))
    inside = np.all(bary >= -1e-9, axis=1)
    on_plane = np.abs(np.einsum("ij,ij->i", trimesh.triangles.normals(tri[textured])[0],
                                point - tri[textured, 0])) < 1e-6
    k = np.flatnonzero(inside & on_plane)
    assert len(k), f"no textured face contains {point}"
    f = textured[k[0]]
    uv = bary[k[0]] @ scene.face_uv[f]
    img = scene.textures[scene.face_texture[f]]
    h, w = img.shape[:2]
    return img[min(int(uv[1] * h), h - 1), min(int(uv[0] * w), w - 1)]


def write_obj(path: Path, parts: dict[str, trimesh.Trimesh], keyword: str = "o") -> Path:
    lines, offset = [], 0
    for name, m in parts.items():
        lines.append(f"{keyword} {name}")
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(m.vertices, float).tolist()]
        lines += [f"f {a + 1 + offset} {b + 1 + offset} {c + 1 + offset}" for a, b, c in m.faces]
        offset += len(m.vertices)
    path.write_text("\n".join(lines) + "\n")
    return path


def box_at(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    m = trimesh.creation.box(hi - lo)
    m.apply_translation((lo + hi) / 2)
    return m


def box_surface_points(lo, hi, step: float) -> np.ndarray:
    """Points on a regular grid over the six faces of the box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    axes = [np.linspace(lo[i], hi[i], int(round((hi[i] - lo[i]) / step)) + 1) for i in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    on = np.any(np.isclose(g, lo) | np.isclose(g, hi), axis=1)
    return g[on]


def sidecar(path: Path, data: dict) -> None:
    path.with_name(path.stem + ".scene.json").write_text(json.dumps(data))
