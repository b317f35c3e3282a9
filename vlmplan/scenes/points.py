"""Point clouds (XYZ / PTS text, NPY, a PLY without faces): read them, and mesh them as the surface
of their occupied voxels."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from ..errors import SceneError
from .sidecar import UNITS_TO_M, UP_TO_Z


MIN_POINTS = 100
"""Fewer points than this do not describe a surface to inspect."""


def read_points(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    try:  # allow_pickle=False: a point cloud is numbers, never Python objects
        arr = np.load(path, allow_pickle=False) if path.suffix.lower() == ".npy" else np.loadtxt(path, ndmin=2)
        arr = np.asarray(arr, float)
    except Exception as e:  # numpy raises several types for broken files
        raise SceneError(f"cannot read point cloud {path}: {' '.join(str(e).split())[:200]}; it must hold "
                         "numbers, x y z (r g b) per point") from None
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise SceneError(f"point cloud {path} must be (N, 3) or (N, 6) with RGB; got {arr.shape}")
    rgb = None
    if arr.shape[1] >= 6:
        rgb = arr[:, 3:6]
        rgb = (rgb * 255 if rgb.max() <= 1.0 else rgb).clip(0, 255).astype(np.uint8)
    return arr[:, :3], rgb


def points_to_raw(points_rgb, side: dict, pitch: float | None = None) -> dict:
    points, rgb = points_rgb
    if len(points) == 0:
        raise SceneError("the point cloud is empty")
    if not np.isfinite(points).all():
        raise SceneError("the point cloud has non-finite coordinates")
    check_spread(points)
    points = points @ UP_TO_Z[side["up"]].T * UNITS_TO_M[side["units"]]
    side = {**side, "up": "z", "units": "m"}  # already converted
    mesh, face_rgb = voxelize_points(points, rgb, pitch)
    return dict(vertices=mesh.vertices, faces=mesh.faces, rgb=face_rgb, uv=None, tex=None, textures=(),
                face_node=np.zeros(len(mesh.faces), np.int32), node_names=[("points",)],
                face_part=np.zeros(len(mesh.faces), np.int32), part_solid=np.array([False]),
                converted=True)


def check_spread(points: np.ndarray) -> None:
    """SceneError when the points cannot make a scene: too few, all at one spot, or all on a line."""
    distinct = len(np.unique(np.round(points, 9), axis=0))
    if distinct < MIN_POINTS:
        raise SceneError(f"the point cloud has {distinct} distinct points; a scan needs at least {MIN_POINTS} "
                         "to mesh into a surface")
    centred = points - points.mean(axis=0)
    s = np.linalg.svd(centred[:: max(1, len(points) // 20000)], compute_uv=False)
    if s[0] <= 1e-12 or s[1] <= 1e-9 * s[0]:
        raise SceneError("the point cloud's points all lie on one line (collinear); a scan of a surface spreads "
                         "in at least two directions")


def voxelize_points(points: np.ndarray, rgb: np.ndarray | None = None, pitch: float | None = None):
    """Mesh a point cloud as the surface of its occupied voxels.

    pitch: voxel edge in metres; default twice the median nearest-neighbour spacing. Returns the
    mesh (closed box surfaces, 12 triangles per exposed voxel) and (F, 3) uint8 face colours.
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(points, float)
    if pitch is None:
        sample = pts[np.random.default_rng(0).choice(len(pts), min(len(pts), 5000), replace=False)]
        d, _ = cKDTree(pts).query(sample, k=2)
        pitch = max(2.0 * float(np.median(d[:, 1])), 1e-6)
    ijk = np.floor((pts - pts.min(0)) / pitch).astype(np.int64)
    keys, inverse = np.unique(ijk, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    colors = np.full((len(keys), 3), 170.0)
    if rgb is not None:
        colors = np.zeros((len(keys), 3))
        np.add.at(colors, inverse, np.asarray(rgb, float))
        colors /= np.bincount(inverse, minlength=len(keys))[:, None]
    occupied = {tuple(k) for k in keys}
    cube = trimesh.creation.box((pitch, pitch, pitch))
    verts, faces, frgb = [], [], []
    normals = np.round(cube.face_normals).astype(int)
    for n, (k, c) in enumerate(zip(keys, colors)):
        exposed = [tuple(k + nn) not in occupied for nn in normals]
        if not any(exposed):
            continue
        f = cube.faces[np.array(exposed)]
        verts.append(cube.vertices + pts.min(0) + (k + 0.5) * pitch)
        faces.append(f + 8 * len(verts) - 8)
        frgb.append(np.broadcast_to(c, (len(f), 3)))
    mesh = trimesh.Trimesh(np.concatenate(verts), np.concatenate(faces), process=False)
    return mesh, np.concatenate(frgb).astype(np.uint8)
