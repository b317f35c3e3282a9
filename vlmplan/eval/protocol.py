"""The Table I protocol (paper IV-A): labelled viewpoints on which a judge's relation answers are graded.

The paper runs "35 samplings" per scene and reports, per relation, the rate at which a VLM
identifies whether sample points are over / inside / in front of / around key locations whose
boxes were labelled by hand. Here:

* one **sampling** is one labelled (viewpoint, object) pair for one relation: a free viewpoint in
  the scene's flight region, an annotated object, and the ground-truth label of the relation
  from :mod:`vlmplan.relations` on the object's annotated box;
* per scene and relation there are ``n_samples`` samplings (the paper's 35), **half positive**:
  ``n // 2`` of each label, and for odd ``n`` the odd one's label is a seeded coin;
* **positives** come from :func:`vlmplan.relations.sample_region` around the object (source
  'region'), and from random points of the flight region within range (and, for over, above the
  footprint) that satisfy the relation (source 'random'), for objects whose sampled region lies
  mostly outside the flight region; the object must be **visible** in at least one of the six
  views (the oracle's criterion: ``min_pixels_frac`` of a view);
* **negatives** are not trivially easy: half come from near-miss regions (over: beside the
  footprint above the top, under the top within the footprint, above but out of range; inside:
  just outside a face; in_front: the other sides, just outside the 45-degree cone, in the cone
  but out of range; around / arbitrary: inside the box, just out of range), half are random free
  points within ``random_range_factor`` inspection ranges of the object; their visibility is
  recorded, not required;
* viewpoints lie in the flight region (``scene.flight_bounds``, else the grown mesh bounds, as
  the roadmap samples them), on the vehicle's side of ``scene.water_level`` (above it in air,
  below it under water), with clearance ``margin``;
* only objects for which the relation is defined take part: in_front needs an annotated front,
  and inside needs a box a vehicle fits in (a point with ``interior_clearance`` among
  ``interior_probes`` uniform samples of the box within the flight region); an object for which no visible positive is
  found is dropped for that relation. If no object is left the relation has no items in that
  scene (with a warning); the scene average skips it;
* objects are taken round-robin in a seeded order, so each eligible object gets a fair share.

Everything is deterministic under ``seed`` (the random streams are keyed by seed, scene name and
relation, so asking for fewer relations does not change the items of the others).
"""

from __future__ import annotations

import warnings
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..geometry import collider, flight_region
from ..prm import default_margin
from ..relations import (RELATION_NAMES, Box, RelationConfig, inspect_range, relation_defined, relation_holds,
                         sample_region)
from ..render import six_views
from ..task import POI
from ..truth import require_annotated, visible_pixels

Source = Literal["region", "near_miss", "random"]


@dataclass(frozen=True)
class ProtocolConfig:
    """How the protocol's viewpoints are drawn and checked."""

    render_size: int = 256
    """Pixels per side of each of the six views rendered to check visibility (and to judge)."""
    margin: float | None = None
    """Clearance (metres) every viewpoint keeps; None = half the roadmap's default margin."""
    min_pixels_frac: float = 0.002
    """Visible: the object covers at least this fraction of some view (the oracle's default)."""
    near_miss_frac: float = 0.5
    """Fraction of the negatives drawn from near-miss regions; the rest are random points."""
    random_range_factor: float = 1.25
    """Random points lie within this many inspection ranges of the object's centre."""
    candidates: int = 64
    """Candidate points drawn per round."""
    max_rounds: int = 12
    """Rounds of candidates per item before the object is given up for it."""
    max_renders: int = 8
    """Renders spent looking for a visible positive of one object before it is dropped."""
    interior_probes: int = 256
    """Uniform samples of a box tried for a free point (inside needs one)."""
    interior_clearance: float | None = None
    """Clearance (metres) that free point needs, so that a vehicle fits in the box; None = twice
    the roadmap's default margin (the clearance roadmap nodes keep)."""
    relations: RelationConfig = RelationConfig()
    """Geometry of the relations (the paper's definitions)."""


@dataclass(frozen=True)
class ProtocolItem:
    """One sampling: a viewpoint, an object, a relation and its ground-truth label."""

    scene: str
    """Scene name."""
    object: str
    """Canonical name of the annotated object."""
    relation: str
    """'over', 'inside', 'in_front', 'around' or 'arbitrary'."""
    position: tuple[float, float, float]
    """Viewpoint, metres, world frame."""
    label: bool
    """Ground truth: the relation holds at the viewpoint (vlmplan.relations)."""
    visible: bool
    """Ground truth: the object covers at least min_pixels_frac of one of the six views."""
    view_pixels: tuple[int, ...]
    """The object's pixels in each of the six views (+X, -X, +Y, -Y, +Z, -Z)."""
    source: Source
    """Where the viewpoint was drawn: 'region' (positives), 'near_miss' or 'random'."""
    sampling: int
    """Index of the sampling within its (scene, relation)."""
    render_size: int
    """Pixels per view side the visibility was checked at (and judges are shown)."""

    @property
    def point(self) -> np.ndarray:
        """(3,) metres."""
        return np.asarray(self.position, float)

    @property
    def pixels(self) -> int:
        """The object's pixels in its best view."""
        return max(self.view_pixels)

    @property
    def poi(self) -> POI:
        return POI(self.object, self.relation)


def sample_protocol(scene, n_samples: int = 35, relations=("over", "inside", "in_front", "around"), seed: int = 0,
                    config: ProtocolConfig = ProtocolConfig()) -> list[ProtocolItem]:
    """The protocol's samplings for ``scene`` (see the module docstring): ``n_samples`` per
    relation (fewer, with a warning, where too few objects qualify), in relation order."""
    require_annotated(scene, "the Table I protocol")
    for r in relations:
        if r not in RELATION_NAMES:
            raise ValueError(f"unknown relation {r!r}; valid: {', '.join(RELATION_NAMES)}")
    if n_samples < 0:
        raise ValueError(f"n_samples must be >= 0, got {n_samples}")
    ctx = _Context(scene, config)
    items: list[ProtocolItem] = []
    for rel in relations:
        rng = np.random.default_rng([int(seed), zlib.crc32(scene.name.encode()), RELATION_NAMES.index(rel)])
        items += _sample_relation(ctx, rel, n_samples, rng)
    return items


class _Context:
    """The scene's collider, flight region and margin, and the render/visibility check."""

    def __init__(self, scene, config: ProtocolConfig):
        self.scene, self.config = scene, config
        self.col = collider(scene)
        self.region = flight_region(scene)
        self.margin = 0.5 * default_margin(scene) if config.margin is None else float(config.margin)
        self.interior_clearance = (2.0 * default_margin(scene) if config.interior_clearance is None
                                   else float(config.interior_clearance))

    def in_region(self, pts: np.ndarray) -> np.ndarray:
        """(n,) bool: within the flight region, and on the vehicle's side of the water surface."""
        ok = np.all((pts >= self.region[0]) & (pts <= self.region[1]), axis=1)
        wl = self.scene.water_level
        if wl is not None:
            ok &= (pts[:, 2] < wl) if self.scene.medium == "water" else (pts[:, 2] > wl)
        return ok

    def first_free(self, pts: np.ndarray, tags=None, chunk: int = 8) -> Iterator:
        """(point, tag) for the free points of ``pts`` in order, checked a chunk at a time (the
        exact checks near surfaces are slow)."""
        tags = np.zeros(len(pts), bool) if tags is None else tags
        for i in range(0, len(pts), chunk):
            ok = self.col.points_free(pts[i:i + chunk], self.margin)
            yield from zip(pts[i:i + chunk][ok], tags[i:i + chunk][ok])

    def pixels(self, obj, p: np.ndarray) -> tuple[int, ...]:
        """The object's pixels in each of the six views from ``p``."""
        views = six_views(self.scene, p, self.config.render_size)
        return tuple(int(k) for k in visible_pixels(views, obj.index))

    def visible(self, pixels: tuple[int, ...]) -> bool:
        return max(pixels) >= self.config.min_pixels_frac * self.config.render_size**2

    def has_free_interior(self, obj, rng: np.random.Generator) -> bool:
        lo = np.maximum(obj.bounds[0], self.region[0])
        hi = np.minimum(obj.bounds[1], self.region[1])
        if np.any(hi <= lo):
            return False
        pts = lo + rng.random((self.config.interior_probes, 3)) * (hi - lo)
        return bool(self.col.points_free(pts, self.interior_clearance).any())


def _sample_relation(ctx: _Context, rel: str, n: int, rng: np.random.Generator) -> list[ProtocolItem]:
    cfg = ctx.config
    objs = [o for o in ctx.scene.objects if relation_defined(Box.of(o), rel)]
    if rel == "inside":
        objs = [o for o in objs if ctx.has_free_interior(o, rng)]
    n_pos = n // 2 + (int(rng.random() < 0.5) if n % 2 else 0)
    labels = rng.permutation(np.r_[np.ones(n_pos, bool), np.zeros(n - n_pos, bool)])
    live = [objs[i] for i in rng.permutation(len(objs))]
    dropped: dict[str, str] = {}
    found: list[tuple] = []  # (obj, point, pixels, source)
    turn = 0
    for label in labels:
        got = None
        while live and got is None:
            obj = live[turn % len(live)]
            got = _positive(ctx, obj, rel, rng) if label else _negative(ctx, obj, rel, rng)
            if got is None:  # this object cannot give this label: it leaves the relation
                live.remove(obj)
                dropped[obj.name] = "no visible positive" if label else "no free negative"
        if got is None:
            break
        found.append((obj, *got))
        turn += 1
    # balance: as many positives as negatives (the odd one aside) even when objects ran out
    pos = [f for f, lab in zip(found, labels) if lab]
    neg = [f for f, lab in zip(found, labels) if not lab]
    if len(pos) < n_pos or len(neg) < n - n_pos:
        k = min(len(pos), len(neg))
        pos, neg = pos[:k], neg[:k]
        why = "no object qualifies" if not objs else "; ".join(f"{k_}: {v}" for k_, v in dropped.items())
        warnings.warn(f"protocol: {ctx.scene.name!r} {rel}: {2 * k} of {n} samplings ({why})", stacklevel=3)
    found = pos + neg
    items = []
    for s, i in enumerate(rng.permutation(len(found))):
        obj, p, pix, source = found[i]
        label = bool(relation_holds(p[None], obj, rel, cfg.relations)[0])  # as drawn, by construction
        items.append(ProtocolItem(ctx.scene.name, obj.name, rel, tuple(float(x) for x in p), label,
                                  ctx.visible(pix), pix, source, s, cfg.render_size))
    return items


def _positive(ctx: _Context, obj, rel: str, rng: np.random.Generator):
    """(point, view pixels, source) of a free, in-region, visible viewpoint where ``rel`` holds,
    or None: candidates from sample_region ('region'), and random points of the flight region
    within range or (over) above the footprint ('random'), for objects whose sampled region
    lies mostly outside the flight region (sample_region's distances ignore it)."""
    cfg, box = ctx.config, Box.of(obj)
    renders = 0
    for _ in range(cfg.max_rounds):
        region = sample_region(box, rel, cfg.candidates, rng, cfg.relations)
        extra = [_random_in_range(ctx, box, cfg.candidates // 2, rng)]
        if rel == "over":
            extra.append(_over_column(ctx, box, cfg.candidates // 2, rng))
        cands = np.concatenate([region, *extra])
        source = np.r_[np.zeros(len(region), bool), np.ones(len(cands) - len(region), bool)]
        keep = rng.permutation(len(cands))
        cands, source = cands[keep], source[keep]
        ok = ctx.in_region(cands) & relation_holds(cands, box, rel, cfg.relations)
        cands, source = cands[ok], source[ok]
        for p, is_random in ctx.first_free(cands, source):
            pix = ctx.pixels(obj, p)
            renders += 1
            if ctx.visible(pix):
                return p, pix, "random" if is_random else "region"
            if renders >= cfg.max_renders:
                return None
    return None


def _negative(ctx: _Context, obj, rel: str, rng: np.random.Generator):
    """(point, view pixels, source) of a free, in-region viewpoint where ``rel`` fails, or None."""
    cfg, box = ctx.config, Box.of(obj)
    source: Source = "near_miss" if rng.random() < cfg.near_miss_frac else "random"
    for attempt in range(2 * cfg.max_rounds):
        if attempt == cfg.max_rounds:
            source = "random" if source == "near_miss" else "near_miss"  # the other kind, then give up
        if source == "near_miss":
            cands = _near_miss(box, rel, cfg.candidates, rng, cfg.relations)
        else:
            cands = _random_in_range(ctx, box, cfg.candidates, rng)
        cands = cands[ctx.in_region(cands) & ~relation_holds(cands, box, rel, cfg.relations)]
        for p, _ in ctx.first_free(cands):
            return p, ctx.pixels(obj, p), source
    return None


def _random_in_range(ctx: _Context, box: Box, n: int, rng: np.random.Generator) -> np.ndarray:
    """(<= n, 3) uniform points of the flight region within random_range_factor inspection ranges."""
    reach = ctx.config.random_range_factor * inspect_range(box, ctx.config.relations)
    lo = np.maximum(box.center - reach, ctx.region[0])
    hi = np.minimum(box.center + reach, ctx.region[1])
    if np.any(hi <= lo):
        return np.zeros((0, 3))
    pts = lo + rng.random((n, 3)) * (hi - lo)
    return pts[np.linalg.norm(pts - box.center, axis=1) <= reach]


def _over_column(ctx: _Context, box: Box, n: int, rng: np.random.Generator) -> np.ndarray:
    """(<= n, 3) uniform points of the flight region above the box top within the grown footprint
    and the inspection range."""
    lo, hi = box.bounds
    grow = ctx.config.relations.footprint_growth * (hi[:2] - lo[:2])
    top = min(ctx.region[1, 2], box.center[2] + inspect_range(box, ctx.config.relations))
    if top <= hi[2]:
        return np.zeros((0, 3))
    a, b = np.r_[lo[:2] - grow, hi[2]], np.r_[hi[:2] + grow, top]
    return a + rng.random((n, 3)) * (b - a)


def _near_miss(box: Box, rel: str, n: int, rng: np.random.Generator, cfg: RelationConfig) -> np.ndarray:
    """(n, 3) points just outside the relation's region (most fail it; the caller filters)."""
    lo, hi = box.bounds
    size = np.maximum(box.size, 1e-3)
    c, r, far = box.center, max(box.radius, 1e-6), inspect_range(box, cfg)
    kind = rng.integers(0, 3, n)
    out = np.zeros((n, 3))
    if rel == "inside":
        axis, side = rng.integers(0, 3, n), rng.integers(0, 2, n)
        out = lo + rng.random((n, 3)) * (hi - lo)
        delta = rng.uniform(0.02, 0.3, n) * size[axis]
        out[np.arange(n), axis] = np.where(side == 1, hi[axis] + delta, lo[axis] - delta)
        return out
    if rel == "over":
        grow = cfg.footprint_growth * size[:2]
        flo, fhi = lo[:2] - grow, hi[:2] + grow
        xy = flo + rng.random((n, 2)) * (fhi - flo)
        axis, side = rng.integers(0, 2, n), rng.integers(0, 2, n)
        delta = rng.uniform(0.02, 0.4, n) * size[axis]
        beside = xy.copy()
        beside[np.arange(n), axis] = np.where(side == 1, fhi[axis] + delta, flo[axis] - delta)
        z_above = hi[2] + rng.uniform(0.02, 1.0, n) * max(size[2], r)
        z_under = hi[2] - rng.uniform(0.01, 0.3, n) * size[2]
        z_far = c[2] + np.sqrt(np.maximum((rng.uniform(1.0, 1.3, n) * far) ** 2 - np.sum((xy - c[:2]) ** 2, 1), 0))
        out[:, :2] = np.where((kind == 0)[:, None], beside, xy)
        out[:, 2] = np.select([kind == 0, kind == 1], [z_above, z_under], z_far)
        return out
    if rel == "in_front":
        f = box.front / np.linalg.norm(box.front)
        u = np.cross([0.0, 0.0, 1.0], f) if abs(f[2]) < 0.9 else np.cross([1.0, 0.0, 0.0], f)
        u /= np.linalg.norm(u)
        w = np.cross(f, u)
        sides = sample_region(Box(box.bounds, None), "in_front", n, rng, cfg, sides=np.array([-f, u, -u]))
        theta = np.radians(rng.uniform(1.05 * cfg.front_half_angle_deg, 75.0, n))
        phi = rng.uniform(0, 2 * np.pi, n)
        d = np.cos(theta)[:, None] * f + np.sin(theta)[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)
        dist = np.clip(r / np.sin(np.radians(rng.uniform(cfg.min_subtended_deg, 60.0, n)) / 2), 1.05 * r, far)
        edge = c + dist[:, None] * d
        cone = sample_region(box, "in_front", n, rng, cfg)
        beyond = c + _unit(cone - c) * (rng.uniform(1.0, 1.3, n) * far)[:, None]
        return np.select([(kind == 0)[:, None], (kind == 1)[:, None]], [sides, edge], beyond)
    # around / arbitrary: inside the box, or just out of range (arbitrary: out of range only)
    inside = lo + rng.random((n, 3)) * (hi - lo)
    ring = sample_region(box, "around", n, rng, cfg)
    v = ring - c
    beyond = c + _unit(v) * (rng.uniform(1.0, 1.3, n) * far)[:, None]
    if rel == "arbitrary":
        return beyond
    return np.where((kind == 0)[:, None], inside, beyond)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-12)
