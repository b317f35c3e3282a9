"""Where an object's front can be, from the judge's answers: the verifier's test for 'in front'.

Without annotations the planner does not know which way an object faces, so the located box
(vlmplan.locate) cannot say where 'in front of it' can hold, and lazy verification would ask the
judge at every prospect around the object, one 'no' after another. Each answer about 'in front'
says something about the front direction f, given the paper's definition (vlmplan.relations: a
viewpoint p is in front when it lies beyond the face of the box along f, within 45 degrees of f
seen from the box centre c, and close enough to inspect):

* a **yes** at p means the angle between p - c and f is at most 45 degrees;
* a **no** at a p the judge saw the object from, clearly beyond the box along f and clearly in
  range, means the angle is more than 45 degrees (else p would be in front).

The belief keeps a set of candidate directions (a Fibonacci sphere, within ``max_elevation_deg``
of horizontal) and drops
one once ``votes`` answers contradict it by more than ``margin_deg`` (so a direction within the
margin of the true front is never dropped by consistent answers). A prospect stays possible
while some kept direction puts it within 45 + margin degrees and beyond the located box. Two
votes by default: one wrong answer of a real judge cannot rule out the true front. If answers
contradict every direction the belief gives up (everything possible again), never the
candidates.

The 'clearly' tests use the located box, which lies within the true one: beyond the located box
grown by ``slack`` x its size, and within the located box's inspect range (the true one's is at
least as large).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .relations import Box, RelationConfig, inspect_range


def fibonacci_directions(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _extent(dirs: np.ndarray, size: np.ndarray) -> np.ndarray:
    """(d,) half-extent of a box of ``size`` (3,) along each of ``dirs`` (d, 3)."""
    return np.abs(dirs) @ (0.5 * np.asarray(size, float))


@dataclass
class FrontBelief:
    """The front directions the judge's 'in front' answers about one object leave possible."""

    n_directions: int = 400
    """Directions of the Fibonacci sphere the candidates are drawn from (about 10 degrees apart)."""
    max_elevation_deg: float = 30.0
    """Candidate fronts lie within this many degrees of horizontal: a front is a face one looks at
    (a door, a facade, a bow); looking down on an object is 'over', not 'in front'."""
    margin_deg: float = 10.0
    """Angular slack (degrees) on every test, more than half the spacing of the directions."""
    votes: int = 2
    """Contradicting answers that rule a direction out."""
    slack: float = 0.5
    """A 'no' counts only beyond the located box grown by this fraction of its size."""
    cfg: RelationConfig = field(default_factory=RelationConfig)
    """The relations' definitions (the 45-degree half-angle)."""
    observations: list[tuple[np.ndarray, bool]] = field(default_factory=list)
    """(viewpoint (3,) m, the judge's yes/no) for every answer where the judge saw the object."""

    def directions(self) -> np.ndarray:
        """(d, 3) the candidate front directions (unit vectors, world frame)."""
        dirs = fibonacci_directions(self.n_directions)
        return dirs[np.abs(dirs[:, 2]) <= np.sin(np.radians(self.max_elevation_deg))]

    def observe(self, point, yes: bool) -> None:
        self.observations.append((np.asarray(point, float), bool(yes)))

    def alive(self, box: Box) -> np.ndarray:
        """(n_directions,) bool: directions not ruled out given the located ``box``."""
        dirs = self.directions()
        if not self.observations:
            return np.ones(len(dirs), bool)
        half = np.radians(self.cfg.front_half_angle_deg)
        margin = np.radians(self.margin_deg)
        against = np.zeros(len(dirs), int)
        grown = _extent(dirs, box.size * (1.0 + 2.0 * self.slack))
        reach = inspect_range(box, self.cfg)
        for p, yes in self.observations:
            v = p - box.center
            dist = float(np.linalg.norm(v))
            if dist < 1e-9:
                continue
            ang = np.arccos(np.clip(dirs @ v / dist, -1.0, 1.0))
            if yes:
                against += ang > half + margin
            elif dist <= reach:
                against += (ang <= half - margin) & (dirs @ v > grown)
        keep = against < self.votes
        return keep if keep.any() else np.ones(len(dirs), bool)

    def _in_front(self, points: np.ndarray, box: Box, margin_deg: float) -> np.ndarray:
        """(n, d) bool: viewpoint n is in front (half-angle + ``margin_deg``, beyond the located
        box) for kept direction d."""
        p = np.atleast_2d(np.asarray(points, float))
        dirs = self.directions()[self.alive(box)]
        v = p - box.center
        dist = np.maximum(np.linalg.norm(v, axis=1), 1e-12)
        cos = (v @ dirs.T) / dist[:, None]
        within = cos >= np.cos(np.radians(self.cfg.front_half_angle_deg + margin_deg))
        return within & (v @ dirs.T > _extent(dirs, box.size)[None])

    def possible(self, points: np.ndarray, box: Box) -> np.ndarray:
        """(n,) bool: viewpoints where 'in front' can still hold for some kept direction."""
        return np.any(self._in_front(points, box, self.margin_deg), axis=1)

    def chance(self, points: np.ndarray, box: Box) -> np.ndarray:
        """(n,) the fraction of kept directions that put each viewpoint in front: with every kept
        direction equally likely, the chance a 'yes' comes back there (how lazy verification
        ranks the prospects it asks about beside the route's choice)."""
        return self._in_front(points, box, 0.0).mean(axis=1)

    def likely_fronts(self, box: Box, k: int = 12) -> np.ndarray | None:
        """(<= k, 3) kept directions spread over what the answers leave (every ``len / k``-th of
        them), to aim new viewpoints at; None before any answer or once the answers contradict
        every direction (the belief knows nothing then)."""
        if not self.observations:
            return None
        keep = self.alive(box)
        if keep.all():
            return None
        dirs = self.directions()[keep]
        return dirs[np.linspace(0, len(dirs) - 1, min(k, len(dirs))).round().astype(int)]
