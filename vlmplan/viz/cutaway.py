"""Cut-away drawings of indoor scenes: the ceiling removed, so a top view shows the room.

A closed room seen from above is its ceiling. For drawing only (never for planning: the
planner's scene is untouched), :func:`cutaway_scene` gives a copy of the scene without the faces
whose centroid lies above a height ``z``; :func:`draw_top <vlmplan.viz.figures.draw_top>`, the
3-D scatter of :func:`~vlmplan.viz.figures.plan_figure` and the meshcat scenes
(:meth:`~vlmplan.viz.meshcat_scene.Viewer.show_scene`) take ``cutaway_z``:

* ``"auto"`` (the default): a cut for indoor scenes (:func:`is_indoor`: in air, bounding-box
  diagonal under :data:`INDOOR_DIAGONAL_M`, the rule that picks the indoor vehicle, and a
  ceiling), none otherwise; the height is :func:`auto_cutaway_z`;
* a number: cut there (metres, world z), e.g. to look into one storey of a house;
* ``None``: draw everything.
"""

from __future__ import annotations

import dataclasses

import numpy as np

INDOOR_DIAGONAL_M = 25.0
"""Scenes in air with a smaller bounding-box diagonal are drawn cut away (vlmplan.plan_config
picks the indoor vehicle by the same rule)."""


def is_indoor(scene) -> bool:
    """True for a room: a scene in air, bounding-box diagonal under :data:`INDOOR_DIAGONAL_M`,
    with a ceiling (:func:`ceiling_z`)."""
    return scene.medium == "air" and scene.diagonal < INDOOR_DIAGONAL_M and ceiling_z(scene) is not None


def ceiling_z(scene, min_cover: float = 0.5) -> float | None:
    """The height (metres) of the scene's ceiling: the area-weighted median height of the faces in
    the upper half of the scene whose normal points down, when together they cover at least
    ``min_cover`` of the scene's footprint; else None."""
    cache = scene.__dict__.setdefault("_ceiling_z", {})
    if min_cover in cache:
        return cache[min_cover]
    tri = scene.vertices[scene.faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        nz = np.nan_to_num(cross[:, 2] / (2.0 * area))
    zc = tri[:, :, 2].mean(axis=1)
    lo, hi = scene.bounds
    down = (nz < -0.9) & (zc > 0.5 * (lo[2] + hi[2]))
    footprint = float(np.prod(hi[:2] - lo[:2]))
    z = None
    if down.any() and (area[down] * -nz[down]).sum() >= min_cover * footprint:
        order = np.argsort(zc[down])
        w = np.cumsum(area[down][order])
        z = float(zc[down][order][np.searchsorted(w, 0.5 * w[-1])])
    cache[min_cover] = z
    return z


def auto_cutaway_z(scene) -> float:
    """A height (metres) that removes the ceiling: a tenth of the scene's height below
    :func:`ceiling_z` (the top of the scene when it has no ceiling: nothing is cut)."""
    z = ceiling_z(scene)
    lo, hi = scene.bounds[:, 2]
    return float(hi) if z is None else z - 0.1 * float(hi - lo)


def resolve_cutaway(scene, cutaway_z) -> float | None:
    """The cut height for ``cutaway_z`` ("auto", a number or None): metres, or None for no cut."""
    if cutaway_z is None:
        return None
    if isinstance(cutaway_z, str):
        if cutaway_z != "auto":
            raise ValueError(f"cutaway_z must be 'auto', a height in metres or None, not {cutaway_z!r}")
        return auto_cutaway_z(scene) if is_indoor(scene) else None
    return float(cutaway_z)


def kept_faces(scene, z: float | None) -> np.ndarray:
    """(F,) bool: the faces a cut at ``z`` keeps (centroid at or below z); all when z is None."""
    if z is None:
        return np.ones(scene.n_faces, bool)
    return scene.vertices[scene.faces][:, :, 2].mean(axis=1) <= z


def cutaway_scene(scene, cutaway_z="auto"):
    """The scene for drawing with the faces above the cut removed (the same scene when nothing
    is cut). The copy has no objects and is cached on the scene per height."""
    z = resolve_cutaway(scene, cutaway_z)
    if z is None:
        return scene
    cache = scene.__dict__.setdefault("_cutaway", {})
    key = round(z, 6)
    if key not in cache:
        keep = kept_faces(scene, z)
        if keep.all():
            cache[key] = scene
        else:
            sub = lambda a: None if a is None else a[keep]  # noqa: E731
            cache[key] = dataclasses.replace(
                scene, name=f"{scene.name} (cut at z={z:.2f} m)", faces=scene.faces[keep],
                face_rgb=scene.face_rgb[keep], face_object=np.full(int(keep.sum()), -1, np.int32), objects=(),
                face_part=sub(scene.face_part), face_uv=sub(scene.face_uv), face_texture=sub(scene.face_texture))
    return cache[key]
