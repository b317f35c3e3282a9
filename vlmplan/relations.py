"""The spatial relations of paper section IV-A: the one definition every part of vlmplan uses.

A relation is a predicate on a viewpoint ``p`` (metres, world frame, z up) and an axis-aligned
box ``[lo, hi]`` with centre ``c``, size ``s`` and an optional annotated front direction ``f``:

* **over**: ``p`` is above the box top (``p_z > hi_z``) and its horizontal position lies within
  the box footprint, grown on each side by ``footprint_growth`` (5%) of the box size along that
  axis, i.e. by 10% of the size in total;
* **inside**: ``p`` lies within the box;
* **in_front**: ``p`` is outside the box, beyond the box's face on the front side (the offset
  ``(p - c) . f`` exceeds the box's half-extent along ``f``), and the angle between ``p - c`` and
  ``f`` is at most ``front_half_angle_deg`` (45 degrees). Without an annotated front the
  relation is *undefined*: :func:`relation_defined` says so, the judge decides it alone, and
  every metric reports it as unknown (it never silently becomes "around");
* **around**: ``p`` is outside the box;
* **arbitrary**: no constraint on the side.

Every relation, *arbitrary* and *inside* included, also needs the object **close enough to
inspect**: seen from ``p`` the box's bounding sphere (radius ``r = |s| / 2``) subtends at least
``min_subtended_deg`` (15 degrees, a sixth of a 90-degree view), i.e.
``|p - c| <= r / sin(min_subtended_deg / 2)`` (:func:`inspect_range`, about 7.7 r). The range
is set by the camera, never by the size of the scene or the density of the roadmap.

The same definitions are used by the ground-truth judges (``oracle``, ``sim:``), by every
metric that grades a plan, by the judge prompt's wording (:data:`RELATION_TEXT`), by the SFT
labels, and -- applied to a box the planner *located* from its segmenter's masks, never to an
annotation -- by the planner's search for new viewpoints (:func:`sample_region`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RELATION_NAMES = ("over", "inside", "in_front", "around", "arbitrary")

RELATION_TEXT: dict[str, str] = {
    "over": "the drone is above the POI's top and within its footprint (the POI is straight below, "
            "seen from above in the -Z photo)",
    "inside": "the drone is within the POI's bounding box (the POI surrounds it)",
    "in_front": "the drone is outside the POI, on its front side (its door, face or printed side), "
                "within 45 degrees of the direction the front faces",
    "around": "the drone is outside the POI (any side, above or below)",
    "arbitrary": "any position; only visibility counts",
}
"""One sentence per relation, the wording the judge prompt uses for the definitions above."""

CLOSE_ENOUGH_TEXT = ("For every relation the POI must also be close enough to inspect: it spans at "
                     "least a sixth of a photo's width (15 degrees of the 90-degree view).")
CLOSE_ENOUGH_PHOTO_TEXT = ("For every relation the POI must also be close enough to inspect: it spans at "
                           "least 15 degrees as seen from the drone.")
"""The same rule for one photo of the flown camera, whose field of view is not the six views' 90 degrees."""


@dataclass(frozen=True)
class RelationConfig:
    """Geometry of the relations (the defaults are the documented definition; change them only
    to study sensitivity, and report that you did)."""

    footprint_growth: float = 0.05
    """over: the footprint grows on each side by this fraction of the box size along that axis
    (0.05 = 10% of the size in total)."""
    front_half_angle_deg: float = 45.0
    """in_front: largest angle (degrees) between ``p - c`` and the front direction."""
    min_subtended_deg: float = 15.0
    """Close enough to inspect: smallest angle (degrees) the box's bounding sphere subtends."""


@dataclass(frozen=True)
class Box:
    """An axis-aligned box with an optional front: an annotated object's or a located one."""

    bounds: np.ndarray
    """(2, 3) float, metres, world frame: [min, max]."""
    front: np.ndarray | None = None
    """(3,) unit vector, world frame, or None when no front is known."""

    @staticmethod
    def of(obj) -> Box:
        """The box of anything with ``bounds`` and ``front`` (a SceneObject, a Box)."""
        if isinstance(obj, Box):
            return obj
        front = getattr(obj, "front", None)
        return Box(np.asarray(obj.bounds, float), None if front is None else np.asarray(front, float))

    @property
    def center(self) -> np.ndarray:
        """(3,) metres."""
        return self.bounds.mean(axis=0)

    @property
    def size(self) -> np.ndarray:
        """(3,) metres."""
        return self.bounds[1] - self.bounds[0]

    @property
    def radius(self) -> float:
        """Metres: radius of the bounding sphere (half the diagonal)."""
        return 0.5 * float(np.linalg.norm(self.size))


def inspect_range(box, cfg: RelationConfig = RelationConfig()) -> float:
    """Metres from the box centre within which the box is close enough to inspect."""
    b = Box.of(box)
    return max(b.radius, 1e-9) / np.sin(np.radians(cfg.min_subtended_deg) / 2.0)


def relation_defined(box, relation: str) -> bool:
    """False when the relation cannot be decided from the box (in_front without a front)."""
    _check(relation)
    return not (relation == "in_front" and Box.of(box).front is None)


def box_distance(points: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """(n,) metres from points (n, 3) to an axis-aligned box (2, 3); 0 inside."""
    p = np.atleast_2d(points)
    d = np.maximum(np.maximum(bounds[0] - p, p - bounds[1]), 0.0)
    return np.linalg.norm(d, axis=1)


def close_enough(points: np.ndarray, box, cfg: RelationConfig = RelationConfig()) -> np.ndarray:
    """(n,) bool: the box is close enough to inspect from each point (n, 3)."""
    b = Box.of(box)
    p = np.atleast_2d(np.asarray(points, float))
    return np.linalg.norm(p - b.center, axis=1) <= inspect_range(b, cfg)


def relation_holds(points: np.ndarray, box, relation: str, cfg: RelationConfig = RelationConfig()) -> np.ndarray:
    """(n,) bool: each viewpoint (n, 3) satisfies ``relation`` with respect to ``box`` (a Box or a
    SceneObject). Raises ValueError for an unknown relation or an undefined one (in_front
    without a front: check :func:`relation_defined` first)."""
    _check(relation)
    b = Box.of(box)
    if not relation_defined(b, relation):
        raise ValueError("in_front is undefined for a box without a front direction")
    p = np.atleast_2d(np.asarray(points, float))
    lo, hi = b.bounds
    inside = np.all((p >= lo) & (p <= hi), axis=1)
    near = close_enough(p, b, cfg)
    if relation == "arbitrary":
        return near
    if relation == "inside":
        return inside & near
    if relation == "around":
        return ~inside & near
    if relation == "over":
        grow = cfg.footprint_growth * (hi[:2] - lo[:2])
        within = np.all((p[:, :2] >= lo[:2] - grow) & (p[:, :2] <= hi[:2] + grow), axis=1)
        return (p[:, 2] > hi[2]) & within & near
    f = b.front / np.linalg.norm(b.front)
    v = p - b.center
    along = v @ f
    ext = float(np.abs(f) @ (0.5 * b.size))  # the box's half-extent along the front direction
    cosang = along / np.maximum(np.linalg.norm(v, axis=1), 1e-12)
    ok_angle = cosang >= np.cos(np.radians(cfg.front_half_angle_deg)) - 1e-12
    return (along > ext) & ok_angle & ~inside & near


def relation_truth(points: np.ndarray, box, relation: str, cfg: RelationConfig = RelationConfig()) -> np.ndarray | None:
    """:func:`relation_holds`, or None where the relation is undefined for the box (unknown)."""
    if not relation_defined(box, relation):
        return None
    return relation_holds(points, box, relation, cfg)


def sample_region(box, relation: str, n: int, rng: np.random.Generator, cfg: RelationConfig = RelationConfig(),
                  sides: np.ndarray | None = None) -> np.ndarray:
    """(n, 3) viewpoints where ``relation`` holds for ``box``, spread from close to the box out to
    ``inspect_range`` (biased toward close: the offset from the box grows with the square of a
    uniform draw).

    over: above the top within the grown footprint; inside: within the box; in_front: in the
    45-degree cone of the front, or, when the box has no front, of each of ``sides`` (default
    the four horizontal axis directions: the judge decides which side is the front); around /
    arbitrary: around the box, from its bottom to above its top. Every sample satisfies the
    relation (in_front without a front: for one of the sides).
    """
    _check(relation)
    b = Box.of(box)
    lo, hi = b.bounds
    c, half = b.center, 0.5 * b.size
    far = inspect_range(b, cfg) * 0.999
    u2 = rng.random(n) ** 2
    if relation == "inside":
        return lo + rng.random((n, 3)) * (hi - lo)
    if relation == "over":
        grow = cfg.footprint_growth * (hi[:2] - lo[:2])
        xy = (lo[:2] - grow) + rng.random((n, 2)) * (hi[:2] - lo[:2] + 2 * grow)
        z_max = c[2] + np.sqrt(np.maximum(far**2 - np.sum((xy - c[:2]) ** 2, axis=1), 0.0))
        z_min = hi[2] + 0.02 * max(b.radius, 1e-3)
        z = z_min + u2 * np.maximum(z_max - z_min, 0.0)
        return np.column_stack([xy, z])
    if relation == "in_front":
        axes = [b.front / np.linalg.norm(b.front)] if b.front is not None else list(
            np.asarray(sides, float) if sides is not None else np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0.0]]))
        out = np.zeros((n, 3))
        half_angle = np.radians(cfg.front_half_angle_deg) * 0.95
        for i in range(n):
            f = axes[i % len(axes)]
            ext = float(np.abs(f) @ half)
            u = _perpendicular(f)
            w = np.cross(f, u)
            theta, phi = half_angle * np.sqrt(rng.random()), rng.uniform(0, 2 * np.pi)
            d = np.cos(theta) * f + np.sin(theta) * (np.cos(phi) * u + np.sin(phi) * w)
            near = 1.02 * ext / max(np.cos(theta), 1e-3) + 0.02 * b.radius
            out[i] = c + (near + u2[i] * max(far - near, 0.0)) * d
        return out
    # around / arbitrary: leave the box along a random direction, then go a little or a lot further
    az = rng.uniform(0, 2 * np.pi, n)
    el = np.arcsin(rng.uniform(-0.3, 0.8, n))
    d = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    with np.errstate(divide="ignore"):
        exit_t = np.min(np.where(np.abs(d) > 1e-12, half / np.abs(d), np.inf), axis=1)
    near = exit_t * 1.02 + 0.02 * b.radius
    return c + (near + u2 * np.maximum(far - near, 0.0))[:, None] * d


def _perpendicular(f: np.ndarray) -> np.ndarray:
    a = np.array([0.0, 0.0, 1.0]) if abs(f[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(f, a)
    return u / np.linalg.norm(u)


def _check(relation: str) -> None:
    if relation not in RELATION_NAMES:
        raise ValueError(f"unknown relation {relation!r}; valid: {', '.join(RELATION_NAMES)}")


def relation_margin(points: np.ndarray, box, relation: str, cfg: RelationConfig = RelationConfig()) -> np.ndarray:
    """(n,) metres: signed distance-like margin to the relation's decision boundary, > 0 where
    the relation holds and < 0 where it fails (vlmplan.relations.relation_holds), small near the
    boundary: the minimum of the slacks of the constraints that make up the relation."""
    b = Box.of(box)
    p = np.atleast_2d(np.asarray(points, float))
    lo, hi = b.bounds
    v = p - b.center
    dist = np.linalg.norm(v, axis=1)
    s_range = inspect_range(b, cfg) - dist
    depth = np.minimum(p - lo, hi - p).min(axis=1)  # > 0 inside the box
    if relation == "arbitrary":
        return s_range
    if relation == "inside":
        return np.minimum(depth, s_range)
    if relation == "around":
        out = np.where(depth > 0, -depth, box_distance(p, b.bounds))
        return np.minimum(out, s_range)
    if relation == "over":
        grow = cfg.footprint_growth * (hi[:2] - lo[:2])
        fp = np.minimum(p[:, :2] - (lo[:2] - grow), (hi[:2] + grow) - p[:, :2]).min(axis=1)
        return np.minimum(np.minimum(p[:, 2] - hi[2], fp), s_range)
    if relation == "in_front":
        if b.front is None:
            raise ValueError("in_front is undefined for a box without a front direction")
        f = b.front / np.linalg.norm(b.front)
        along = v @ f
        ext = float(np.abs(f) @ (0.5 * b.size))
        ang = np.arccos(np.clip(along / np.maximum(dist, 1e-12), -1.0, 1.0))
        cone = dist * np.sin(np.clip(np.radians(cfg.front_half_angle_deg) - ang, -np.pi / 2, np.pi / 2))
        return np.minimum(np.minimum(along - ext, cone), s_range)
    raise ValueError(f"unknown relation {relation!r}; valid: over, inside, in_front, around, arbitrary")
