"""Collision queries against a scene: inside tests, clearance, segment checks, a distance field.

Everything is batched numpy. Rays go through a ray engine (vlmplan.raycast: embree via
trimesh + embreex, or Open3D's RaycastingScene); trimesh's pure-Python ray fallback is about
10,000x slower, so no collider is made without one of them.

Free space
    A point is *free with margin m* when it is outside every closed (watertight) part of the scene
    and its distance to every triangle is at least m. Parts that are not closed are thin surfaces:
    only their distance counts.

Clearance
    With an engine that answers distance queries (Open3D), :meth:`Collider.clearance` is its
    float32 distance less a rounding tolerance (RayEngine.distance_tolerance: 3e-5 of the scene's
    half extent plus the distance, under 4 mm on city_block): never above the exact distance, at
    most twice the tolerance below it, so decisions made on it (points_free, segments_free, the
    trajectory certificate) are conservative. Without one it is exact (trimesh's closest points
    through an rtree: slow, hundreds to a thousand points/s on big scenes).

The distance field (vlmplan.distance_field) bounds the clearance from below on a voxel grid;
queries use it first and fall back to the inside test and the clearance only where it is unsure.
"""

from __future__ import annotations

import os
from functools import cached_property

import numpy as np
import trimesh

from .distance_field import DistanceField, build_distance_field, sample_surface_covering
from .raycast import ENV_VAR, make_engine, resolve_engine
from .scene import Scene

__all__ = ["Collider", "DistanceField", "build_distance_field", "collider", "flight_region",
           "sample_surface_covering"]

_RAY_DIRS_INSIDE = np.array([[0.01234, 0.04567, 1.0], [0.93, -0.0571, -0.3619], [-0.4133, 0.8914, -0.1862]])
_RAY_DIRS_INSIDE /= np.linalg.norm(_RAY_DIRS_INSIDE, axis=1, keepdims=True)


class Collider:
    """Batched collision queries on one scene (use :func:`collider` to get the cached one).

    ``engine``: the ray engine's name (vlmplan.raycast: ``auto``, ``embree``, ``open3d``;
    None = ``$VLMPLAN_RAYCAST`` or ``auto``).
    """

    def __init__(self, scene: Scene, engine: str | None = None):
        self.scene = scene
        self.mesh = scene.mesh
        self.engine = make_engine(engine, scene.vertices, scene.faces)
        part = scene.face_part if scene.face_part is not None else np.zeros(scene.n_faces, np.int32)
        solid = scene.part_solid if scene.part_solid is not None else np.zeros(int(part.max()) + 1, bool)
        self._face_part = part
        self._part_solid = np.asarray(solid, bool)

    @property
    def has_distance(self) -> bool:
        """Whether clearance comes from the engine's distance queries (else trimesh's exact ones)."""
        return bool(self.engine.supports_distance)

    @property
    def has_solids(self) -> bool:
        return bool(self._part_solid.any())

    # ---- rays ------------------------------------------------------------------------------
    def first_hit(self, origins: np.ndarray, directions: np.ndarray, barycentric: bool = False):
        """Face id (n,) int (-1 = miss) and ray parameter t (n,) (inf = miss) of the first hit;
        with ``barycentric``, also the engine's (u, v) (n,) each: the hit is (1-u-v) v0 + u v1 + v v2.

        directions need not be unit; t is in units of |direction| (float64, from the face's plane).
        """
        hits = self.engine.first_hit(origins, directions, barycentric)
        if barycentric:
            return hits.face, hits.t, (hits.uv[:, 0], hits.uv[:, 1])
        return hits.face, hits.t

    def first_visible_hit(self, origins: np.ndarray, directions: np.ndarray, barycentric: bool = False,
                          max_ghosts: int = 16):
        """:meth:`first_hit` looking through the scene's ghost faces (``Scene.face_ghost``: obstacles
        that are never seen); t stays in units of |direction| from the original origin."""
        ghost = self.scene.face_ghost
        if ghost is None:
            return self.first_hit(origins, directions, barycentric)
        d = np.asarray(directions, float)
        o = np.broadcast_to(np.asarray(origins, float), d.shape).copy()
        out = self.first_hit(o, d, barycentric)
        face, t = out[0].copy(), out[1].copy()
        uv = (out[2][0].copy(), out[2][1].copy()) if barycentric else None
        for _ in range(max_ghosts):
            again = np.flatnonzero((face >= 0) & ghost[np.maximum(face, 0)])
            if not len(again):
                break
            step = t[again] + 1e-6 * (1.0 + t[again])  # just past the ghost face
            res = self.first_hit(o[again] + step[:, None] * d[again], d[again], barycentric)
            face[again] = res[0]
            t[again] = np.where(res[0] >= 0, step + res[1], np.inf)
            if barycentric:
                uv[0][again], uv[1][again] = res[2]
        else:
            face[(face >= 0) & ghost[np.maximum(face, 0)]] = -1
        return (face, t, uv) if barycentric else (face, t)

    @property
    def face_normals_raw(self) -> np.ndarray:
        """(F, 3) un-normalised face normals (cross product of two edges), cached."""
        return self.engine.face_normals_raw

    @cached_property
    def face_normals_unit(self) -> np.ndarray:
        """(F, 3) float32 unit face normals, cached."""
        n = self.face_normals_raw
        return (n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)).astype(np.float32)

    # ---- points ----------------------------------------------------------------------------
    def inside(self, points: np.ndarray) -> np.ndarray:
        """(n,) bool: point lies inside a closed solid part.

        Parity of the crossings of each solid part along three fixed, unrelated directions; the
        majority decides, so a ray grazing an edge does not flip the answer. Parts whose boxes
        touch or overlap are cast on separate engines (see ``_solid_layers``), so a face shared
        by two touching parts (where a multi-hit ray can report one hit for two faces) is seen by both.
        """
        pts = np.atleast_2d(np.asarray(points, float))
        if not self.has_solids or len(pts) == 0:
            return np.zeros(len(pts), bool)
        idx, part = self._box_candidates(pts)
        out = np.zeros(len(pts), bool)
        out[idx[self._inside_part(pts[idx], part)]] = True
        return out

    def _box_candidates(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(point index (k,), solid part (k,)) of every point within a solid part's box (a point
        can only be inside a part within the part's box): a sweep over the points sorted by x."""
        lo, hi, parts = self.solid_boxes
        order = np.argsort(pts[:, 0], kind="stable")
        xs = pts[order, 0]
        first = np.searchsorted(xs, lo[:, 0], "left")
        last = np.searchsorted(xs, hi[:, 0], "right")
        idx, part = [], []
        for j in np.flatnonzero(last > first):
            k = order[first[j]:last[j]]
            q = pts[k, 1:]
            k = k[np.all((q >= lo[j, 1:]) & (q <= hi[j, 1:]), axis=1)]
            idx.append(k)
            part.append(np.full(len(k), parts[j]))
        if not idx:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        return np.concatenate(idx), np.concatenate(part)

    @cached_property
    def solid_boxes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bounding boxes lo (S, 3), hi (S, 3) of the solid parts, and their part indices (S,)."""
        parts = np.flatnonzero(self._part_solid)
        lo = np.full((len(self._part_solid), 3), np.inf)
        hi = np.full((len(self._part_solid), 3), -np.inf)
        tri = self.mesh.vertices[self.mesh.faces]
        np.minimum.at(lo, self._face_part, tri.min(1))
        np.maximum.at(hi, self._face_part, tri.max(1))
        return lo[parts], hi[parts], parts

    @cached_property
    def _solid_layers(self) -> tuple[np.ndarray, list]:
        """Solid parts in layers whose boxes are pairwise disjoint, each layer on its own engine.

        Solids that touch or overlap can have coincident faces (a shared top, a box on a box); a
        multi-hit ray steps past all but one of the faces it meets at one point, which breaks the
        crossing parity. Within a layer no two parts share a point, so that cannot happen.
        Returns the layer of each part (P,) (-1: not solid) and, per layer, (engine, face_part).
        """
        lo, hi, parts = self.solid_boxes
        eps = 1e-6 * max(self.scene.diagonal, 1e-9)
        layer_of = np.full(len(self._part_solid), -1)
        boxes: list[tuple[list, list]] = []
        for j in np.argsort(-np.prod(hi - lo, axis=1), kind="stable"):  # big parts first
            for k, (blo, bhi) in enumerate(boxes):
                if not np.any(np.all((np.array(blo) <= hi[j] + eps) & (np.array(bhi) >= lo[j] - eps), axis=1)):
                    break
            else:
                k = len(boxes)
                boxes.append(([], []))
            boxes[k][0].append(lo[j])
            boxes[k][1].append(hi[j])
            layer_of[parts[j]] = k
        layers = []
        for k in range(len(boxes)):
            faces = np.flatnonzero(layer_of[self._face_part] == k)
            layers.append((make_engine(self.engine.name, self.mesh.vertices, self.mesh.faces[faces]),
                           self._face_part[faces]))
        return layer_of, layers

    def _inside_part(self, points: np.ndarray, parts: np.ndarray) -> np.ndarray:
        """(n,) bool: points[i] is inside the solid part parts[i] (majority of three parities)."""
        votes = np.zeros(len(points), np.int8)
        layer_of, layers = self._solid_layers
        for k, (engine, face_part) in enumerate(layers):
            sel = np.flatnonzero(layer_of[parts] == k)
            if len(sel) == 0:
                continue
            for d in _RAY_DIRS_INSIDE:
                ray, tri = engine.all_hits(points[sel], np.broadcast_to(d, (len(sel), 3)))
                own = face_part[tri] == parts[sel][ray]
                votes[sel] += (np.bincount(ray[own], minlength=len(sel)) % 2).astype(np.int8)
        return votes >= 2

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """(n,) metres: distance to the nearest triangle, never above the exact one (see the module
        docstring: the engine's distance less its tolerance, or trimesh's exact closest points)."""
        pts = np.atleast_2d(np.asarray(points, float))
        if len(pts) == 0:
            return np.zeros(0)
        if self.has_distance:
            d = self.engine.distance(pts)
            return np.maximum(d - self.engine.distance_tolerance(pts, d), 0.0)
        return self.clearance_exact(pts)

    def clearance_exact(self, points: np.ndarray) -> np.ndarray:
        """(n,) metres: exact distance to the nearest triangle (trimesh, float64; slow: ~1000 points/s)."""
        pts = np.atleast_2d(np.asarray(points, float))
        out = np.empty(len(pts))
        for i in range(0, len(pts), 2048):
            _, d, _ = trimesh.proximity.closest_point(self.mesh, pts[i:i + 2048])
            out[i:i + 2048] = d
        return out

    def points_free(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(n,) bool: outside every solid and clearance >= margin (the field first, then the
        inside test and the clearance where the field is unsure)."""
        pts = np.atleast_2d(np.asarray(points, float))
        need = np.full(len(pts), float(margin))
        return self._free_with(pts, need)

    def _free_with(self, pts: np.ndarray, need: np.ndarray) -> np.ndarray:
        """(n,) bool: pts (n, 3) are outside every solid with clearance >= need (n,)."""
        free = self.field.lower_bound(pts) >= need
        idx = np.flatnonzero(~free)
        if len(idx):
            ok = ~self.inside(pts[idx])
            pos = ok & (need[idx] > 0)
            if pos.any():
                near = idx[pos]
                ok[pos] = self.clearance(pts[near]) >= need[near]
            free[idx] = ok
        return free

    def segments_free(self, a: np.ndarray, b: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(m,) bool: the straight segments a[i]->b[i] (m, 3) keep clearance >= margin throughout.

        A segment passes when it crosses no triangle (one ray each), its ends are free, and samples
        at spacing s <= margin / 2 along it have clearance >= margin + s/2 (distance is
        1-Lipschitz), checked for all segments' samples at once: the distance field's lower bound
        first, the clearance only where that is not enough.
        """
        a = np.atleast_2d(np.asarray(a, float))
        b = np.atleast_2d(np.asarray(b, float))
        d = b - a
        length = np.linalg.norm(d, axis=1)
        ok = np.ones(len(a), bool)
        moving = length > 1e-12
        if moving.any():
            _, t = self.first_hit(a[moving], d[moving])
            ok[moving] = t > 1.0
        ok &= self.points_free(a, 0.0) & self.points_free(b, 0.0)
        if margin <= 0 or not ok.any():
            return ok
        seg = np.flatnonzero(ok)
        n = np.maximum(np.ceil(length[seg] / (0.5 * margin)).astype(np.int64), 1)
        owner = np.repeat(np.arange(len(seg)), n + 1)
        start = np.r_[0, np.cumsum(n + 1)[:-1]]
        s = (np.arange(len(owner)) - start[owner]) / n[owner]  # 0, 1/n, ..., 1 per segment
        pts = a[seg][owner] + s[:, None] * d[seg][owner]
        need = (margin + 0.5 * length[seg] / n)[owner]
        lb = self.field.lower_bound(pts)
        unsure = np.flatnonzero(lb < need)
        if len(unsure):
            bad = unsure[self.clearance(pts[unsure]) < need[unsure]]
            ok[seg[np.unique(owner[bad])]] = False
        return ok

    # ---- the field -------------------------------------------------------------------------
    @cached_property
    def field(self) -> DistanceField:
        """The default distance field (about 2M voxels over the flight region and the mesh)."""
        return build_distance_field(self, flight_region(self.scene))

    def field_at(self, voxel: float) -> DistanceField:
        """A distance field with the given voxel edge (metres), cached per size."""
        cache = self.__dict__.setdefault("_fields", {})
        if voxel not in cache:
            cache[voxel] = build_distance_field(self, flight_region(self.scene), voxel=voxel)
        return cache[voxel]


def collider(scene: Scene, engine: str | None = None) -> Collider:
    """The scene's collider on ray engine ``engine`` (None = the default, see vlmplan.raycast),
    built once per engine and cached on the scene object."""
    cache = scene.__dict__.setdefault("_colliders", {})
    asked = engine or os.environ.get(ENV_VAR) or "auto"
    col = cache.get(asked)
    if col is None:
        name = resolve_engine(asked)
        col = cache.get(name) or Collider(scene, name)
        cache[asked] = cache[name] = col
    return col


def flight_region(scene: Scene, margin_frac: float = 0.08) -> np.ndarray:
    """(2, 3) metres: the scene's flight bounds, else the mesh bounds grown by margin_frac of the diagonal."""
    if scene.flight_bounds is not None:
        return np.asarray(scene.flight_bounds, float)
    b = scene.bounds
    pad = margin_frac * scene.diagonal
    return np.stack([b[0] - pad, b[1] + pad])


def point_triangle_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(m,) exact distance from points p[i] to triangles (a[i], b[i], c[i]); all (m, 3)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        face = a + ab * v[:, None] + ac * w[:, None]  # NaN on a degenerate triangle: a vertex or edge wins
    conds = [
        (d1 <= 0) & (d2 <= 0),  # vertex a
        (d3 >= 0) & (d4 <= d3),  # vertex b
        (vc <= 0) & (d1 >= 0) & (d3 <= 0),  # edge ab
        (d6 >= 0) & (d5 <= d6),  # vertex c
        (vb <= 0) & (d2 >= 0) & (d6 <= 0),  # edge ac
        (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),  # edge bc
    ]
    points = [a, b, a + ab * t_ab[:, None], c, a + ac * t_ac[:, None], b + (c - b) * t_bc[:, None]]
    closest = face.copy()
    done = np.zeros(len(p), bool)
    for cond, q in zip(conds, points):  # the first region that holds wins (Ericson's order)
        take = cond & ~done
        closest[take] = q[take]
        done |= take
    return np.linalg.norm(p - closest, axis=1)
