"""Keep-outs (a task's ``keep_out``): objects the whole flight stays away from, located like POIs
and planned around as obstacles (issue 23).

1. **Locate** (:func:`locate_keep_outs`): the segmenter looks for the object in the six views of
   up to ``max_nodes`` roadmap nodes spread over the roadmap (where no view shows it above the
   saliency threshold, the views that glimpse it); the judge is asked about it (as an
   'arbitrary' POI: is it in view) at the ``confirm`` most salient of them in one round, and at
   the next ``confirm`` in a second where it said no to all, and, where it said no to those too,
   at ``confirm`` viewpoints drawn close around the box the masks fit (a thin or small object
   the judge does not make out from afar: an anchor chain); once it says yes somewhere, the
   masks of the views it confirmed, and of every other view the segmenter finds it in whose
   mask lies mostly near theirs (:func:`_fit_anchored`), are lifted to 3-D and fitted robustly
   (vlmplan.locate), so the box covers the sides seen from all around, not only the sides the
   confirmed views saw, while a mask of another object (the house a window is on) stays out.
   Nothing is read from annotations. An object no view shows, or one the judge never
   confirms, is a one-line TaskError before any POI is judged: a keep-out that cannot be found
   cannot be kept out of.
2. **Column** (:func:`keep_out_columns`): the located box's footprint grown by ``margin_m`` on
   every side, from below the flight region to above it (what a GeoFence exclusion is: the
   vehicle keeps the margin horizontally at every height, so never flies over it either).
3. **Obstacle** (:func:`scene_with_columns`): the columns are added to the scene the stages plan
   in as closed solid boxes whose faces are ghosts (``Scene.face_ghost``): the roadmap, refinement,
   smoothing and the certified trajectory avoid them (with the vehicle's margin on top), while
   every rendered view, hence every judge answer and every cached prompt, is as without them.

The clearance a flight keeps from the object itself is therefore at least ``margin_m`` (plus the
vehicle margin) wherever the located footprint covers the object's; a located box is fitted to
the seen surface, so a side no view saw can be short, which the grade (vlmplan.limit_grades)
measures against the mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import TaskError
from .geometry import flight_region
from .locate import PointPool, free_region_points, locate, mask_points
from .relations import Box
from .scene import with_ghost_parts
from .render import six_views
from .segment import best_view
from .task import POI, KeepOut, Task
from .vlm import JudgeQuery

COLUMN_PAD_M = 5.0
"""The columns reach this far below and above the flight region."""


@dataclass(frozen=True)
class KeepOutVolume:
    """One located keep-out and the column the flight avoids."""

    name: str
    """The keep-out's object name (as the task says it)."""
    margin_m: float
    """Its margin, metres."""
    box: Box
    """The located box (from the confirmed views' masks; never from annotations)."""
    footprint: np.ndarray
    """(2, 2) metres: the column's [[x_min, y_min], [x_max, y_max]] (the box's footprint + margin)."""
    z_range: tuple[float, float]
    """The column's bottom and top, metres."""
    calls: int
    """Judge calls spent locating it."""

    def to_dict(self) -> dict:
        return {"name": self.name, "margin_m": self.margin_m, "box": np.asarray(self.box.bounds).round(3).tolist(),
                "footprint": self.footprint.round(3).tolist(), "z_range": [round(z, 3) for z in self.z_range],
                "calls": self.calls}


def _spread(n_nodes: int, max_nodes: int) -> np.ndarray:
    return np.unique(np.linspace(0, n_nodes - 1, min(n_nodes, max_nodes)).round().astype(int))


def locate_keep_out(scene, roadmap, keep: KeepOut, vlm, segmenter, render_size: int, saliency_threshold: float,
                    request: str | None = None, max_nodes: int = 96, confirm: int = 3, rounds: int = 2,
                    seed: int = 0) -> KeepOutVolume:
    """Locate one keep-out (module docstring, step 1) and make its column (step 2)."""
    poi = POI(keep.name, "arbitrary")
    nodes = _spread(roadmap.n, max_nodes)
    seen, glimpsed = [], []  # (saliency, node, view, segmentation, views): above the threshold, below it
    for i in nodes:
        views = six_views(scene, roadmap.nodes[i], render_size)
        vi, seg = best_view(segmenter, views, keep.name, scene, None)
        if seg.saliency > saliency_threshold:
            seen.append((float(seg.saliency), int(i), vi, seg, views))
        elif seg.saliency > 0:
            glimpsed.append((float(seg.saliency), int(i), vi, seg, views))
    seen.sort(key=lambda s: (-s[0], s[1]))
    glimpsed.sort(key=lambda s: (-s[0], s[1]))
    order = seen + glimpsed  # to ask about: the salient views first, then the glimpses
    seen = seen or glimpsed  # a small or far object only glimpsed: its glimpses locate it, once confirmed
    if not seen:
        raise TaskError(f"keep-out {keep.name!r}: the segmenter does not find it in the views of {len(nodes)} "
                        "viewpoints; check its name (a keep-out that cannot be located cannot be avoided)")
    before = vlm.usage.calls
    said_no: set[int] = set()
    said_yes: list = []  # the views the judge confirmed
    for r in range(rounds):  # the most salient views first; a round more where the judge said no
        best = order[r * confirm:(r + 1) * confirm]
        if not best:
            break
        answers = vlm.judge_many([JudgeQuery(tuple(views), (poi,), request, tuple(roadmap.nodes[i]))
                                  for _, i, _, _, views in best], scene=scene if vlm.needs_scene else None)
        said_no |= {i for (_, i, _, _, _), (jd,) in zip(best, answers) if not jd.visible}
        said_yes += [b for b, (jd,) in zip(best, answers) if jd.visible]
        if said_yes:
            break
    said_no_close = 0
    if not said_yes:  # turned down from afar: look again from close by, where the masks say it is
        rest = [v for v in order if v[1] not in said_no]  # the views the judge did not turn down
        closer = _closer_views(scene, roadmap, keep.name, rest, segmenter, render_size, confirm, seed)
        if closer:
            answers = vlm.judge_many([JudgeQuery(tuple(views), (poi,), request, tuple(x))
                                      for _, x, _, _, views in closer], scene=scene if vlm.needs_scene else None)
            said_yes = [c for c, (jd,) in zip(closer, answers) if jd.visible]
            said_no_close = len(answers) - len(said_yes)
    box = None
    if said_yes:
        asked = {i for _, i, *_ in said_yes if isinstance(i, int)} | said_no  # (close views: positions)
        others = [v for v in seen if v[1] not in asked]
        box = _fit_anchored(said_yes, others)
    if box is None:
        raise TaskError(f"keep-out {keep.name!r}: the judge does not confirm it in the {len(said_no)} views the "
                        f"segmenter finds it most in, nor in {said_no_close} from close by; check its name")
    region = flight_region(scene)
    lo, hi = np.asarray(box.bounds, float)
    footprint = np.stack([lo[:2] - keep.margin_m, hi[:2] + keep.margin_m])
    z = (float(region[0, 2]) - COLUMN_PAD_M, float(region[1, 2]) + COLUMN_PAD_M)
    return KeepOutVolume(keep.name, keep.margin_m, box, footprint, z, vlm.usage.calls - before)


def _view_points(entry) -> np.ndarray:
    """(m, 3) the lifted mask points of one (saliency, where, view index, segmentation, views)."""
    _, _, vi, seg, views = entry
    return mask_points(views[vi], seg, max_points=300)


AGREE_FRAC = 0.5
"""An unasked view's mask joins the fit when this share of its points lies near the confirmed ones."""
AGREE_GROW = 0.5
"""Near: within the confirmed views' box grown by this fraction of its size on every side."""


def _fit_anchored(said_yes: list, others: list) -> Box | None:
    """The keep-out's box, anchored on the views the judge confirmed (``said_yes``): their masks,
    and those of the other views the segmenter found it in (``others``, never asked) whose points
    mostly (``AGREE_FRAC``) lie near the confirmed ones, fitted robustly (vlmplan.locate). A
    view's mask of another object (the house a window is on: the sim segmenter grounds the
    largest object in view at a stated rate) lies elsewhere and stays out; without the anchor it
    swamped the fit (window 7 of fzk_haus had located as the whole house, 18 x 12 m)."""
    yes_pts = [_view_points(e) for e in said_yes]
    anchor = locate(np.concatenate(yes_pts), min_points=1)
    pool = PointPool(1)
    for pts in yes_pts:
        pool.add(0, pts)
    if anchor is not None:
        lo, hi = np.asarray(anchor.bounds, float)
        grow = AGREE_GROW * (hi - lo) + 1e-3
        for e in others:
            pts = _view_points(e)
            near = np.all((pts >= lo - grow) & (pts <= hi + grow), axis=1) if len(pts) else np.zeros(0, bool)
            if len(pts) and near.mean() >= AGREE_FRAC:
                pool.add(0, pts)
    return pool.boxes()[0]


CLOSER_DRAWS = 4
"""Close viewpoints drawn per view the judge is then asked about (the most salient of them)."""


def _closer_views(scene, roadmap, name: str, seen: list, segmenter, render_size: int, n: int, seed: int) -> list:
    """Up to ``n`` (saliency, position, view, segmentation, views) from free viewpoints drawn close
    around the box the masks of ``seen`` fit (views the judge did not turn down: the keep-out was
    only glimpsed, from afar, or is thin): the most salient of ``CLOSER_DRAWS`` x ``n`` draws.
    Empty where the masks fit no box."""
    pool = PointPool(1, seed=seed)
    for e in seen:
        pool.add(0, _view_points(e))
    box = pool.boxes()[0]
    if box is None:
        return []
    rng = np.random.default_rng(seed + 7919)
    pts = free_region_points(scene, box, "arbitrary", 30 * CLOSER_DRAWS * n, 2.0 * roadmap.margin, rng)
    pts = pts[: CLOSER_DRAWS * n]
    out = []
    for x in pts:
        views = six_views(scene, x, render_size)
        vi, seg = best_view(segmenter, views, name, scene, None)
        if seg.saliency > 0:
            out.append((float(seg.saliency), x, vi, seg, views))
    out.sort(key=lambda s: -s[0])
    return out[:n]


def locate_keep_outs(scene, roadmap, task: Task, vlm, segmenter, render_size: int, saliency_threshold: float,
                     request: str | None = None, seed: int = 0) -> list[KeepOutVolume]:
    """Every keep-out of ``task`` located (:func:`locate_keep_out`); empty without any."""
    return [locate_keep_out(scene, roadmap, k, vlm, segmenter, render_size, saliency_threshold, request, seed=seed)
            for k in task.keep_out]


def _box_mesh(lo: np.ndarray, hi: np.ndarray, offset: int) -> tuple[np.ndarray, np.ndarray]:
    """(8, 3) corners and (12, 3) outward-wound faces of an axis-aligned box."""
    x = np.array([[lo[0], lo[1], lo[2]], [hi[0], lo[1], lo[2]], [hi[0], hi[1], lo[2]], [lo[0], hi[1], lo[2]],
                  [lo[0], lo[1], hi[2]], [hi[0], lo[1], hi[2]], [hi[0], hi[1], hi[2]], [lo[0], hi[1], hi[2]]])
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]])
    return x, f + offset


def scene_with_columns(scene, volumes: list[KeepOutVolume]):
    """``scene`` with each keep-out's column as a closed solid box of ghost faces (module
    docstring, step 3); ``scene`` itself without any."""
    if not volumes:
        return scene
    boxes = []
    for v in volumes:
        lo = np.array([v.footprint[0, 0], v.footprint[0, 1], v.z_range[0]])
        hi = np.array([v.footprint[1, 0], v.footprint[1, 1], v.z_range[1]])
        boxes.append((*_box_mesh(lo, hi, 0), True))
    return with_ghost_parts(scene, boxes)


def check_ends_outside(volumes: list[KeepOutVolume], points) -> None:
    """A one-line TaskError when take-off or landing lies in a keep-out's column."""
    for p in points:
        if p is None:
            continue
        p = np.asarray(p, float)
        for v in volumes:
            if np.all(p[:2] >= v.footprint[0]) and np.all(p[:2] <= v.footprint[1]):
                raise TaskError(f"take-off or landing at {p.round(2).tolist()} lies within keep-out {v.name!r} "
                                f"(its footprint grown by {v.margin_m:g} m); move it or lower the margin")
