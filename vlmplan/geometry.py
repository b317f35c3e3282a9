"""Collision queries against a scene: inside tests, clearance, segment checks, a distance field.

Everything is batched numpy. Rays go through embree (trimesh + embreex); the pure-Python ray
fallback is about 10,000x slower, so :func:`collider` refuses to run without embree.

Free space
    A point is *free with margin m* when it is outside every closed (watertight) part of the scene
    and its distance to every triangle is at least m. Parts that are not closed are thin surfaces:
    only their distance counts.

Distance field (:class:`DistanceField`)
    A voxel grid of signed distance built in well under a second: the surface is sampled at
    spacing ``s = h/2`` (h = voxel edge), sample voxels and voxel centres inside solids are
    marked occupied, and two Euclidean distance transforms give the distance of each free voxel
    centre to the nearest marked centre. Because every surface point is within ``s`` of a sample
    and every sample within ``sqrt(3)/2 h`` of its voxel centre, the true distance at a free
    centre c is at least ``grid(c) - (s + sqrt(3)/2 h)`` (``DistanceField.error_bound``). For any
    point p, ``DistanceField.lower_bound(p) = max over the 8 surrounding centres of
    grid(c) - error_bound - |p - c|`` is then a guaranteed lower bound of the clearance (distance
    is 1-Lipschitz), and a positive value also certifies that p is not inside a solid (a segment
    from an outside centre to an inside point crosses the surface). Tests check both claims
    against exact queries.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import trimesh
from scipy import ndimage

from .errors import SceneError
from .scene import Scene

_RAY_DIRS_INSIDE = np.array([[0.01234, 0.04567, 1.0], [0.93, -0.0571, -0.3619], [-0.4133, 0.8914, -0.1862]])
_RAY_DIRS_INSIDE /= np.linalg.norm(_RAY_DIRS_INSIDE, axis=1, keepdims=True)


@dataclass(frozen=True, eq=False)
class DistanceField:
    """Signed distance on a regular grid (positive in free space), metres, world frame."""

    origin: np.ndarray
    """(3,) metres: world position of voxel centre (0, 0, 0)."""
    voxel: float
    """Voxel edge h, metres."""
    values: np.ndarray
    """(nx, ny, nz) float32: grid distance at voxel centres (negative inside solids)."""
    error_bound: float
    """Metres: true distance at a free centre >= values - error_bound."""

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.values.shape)

    @property
    def upper(self) -> np.ndarray:
        """(3,) metres: world position of the last voxel centre."""
        return self.origin + (np.array(self.values.shape) - 1) * self.voxel

    def _corners(self, points: np.ndarray):
        g = (np.asarray(points, float) - self.origin) / self.voxel
        hi = np.array(self.values.shape) - 1
        base = np.clip(np.floor(g), 0, hi - 1).astype(np.int64)
        frac = g - base
        return g, base, frac

    def interpolate(self, points: np.ndarray) -> np.ndarray:
        """(n,) trilinear interpolation of the grid at points (n, 3); clamped outside the grid."""
        g, base, frac = self._corners(points)
        frac = np.clip(frac, 0.0, 1.0)
        out = np.zeros(len(g))
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    w = ((frac[:, 0] if dx else 1 - frac[:, 0]) * (frac[:, 1] if dy else 1 - frac[:, 1])
                         * (frac[:, 2] if dz else 1 - frac[:, 2]))
                    out += w * self.values[base[:, 0] + dx, base[:, 1] + dy, base[:, 2] + dz]
        return out

    def lower_bound(self, points: np.ndarray) -> np.ndarray:
        """(n,) metres: guaranteed lower bound of the clearance at points (n, 3).

        Positive means the point is free with at least that clearance; <= 0 means unknown.
        Points outside the grid get -inf.
        """
        pts = np.asarray(points, float)
        g, base, _ = self._corners(pts)
        best = np.full(len(pts), -np.inf)
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    idx = base + (dx, dy, dz)
                    c = self.origin + idx * self.voxel
                    val = self.values[idx[:, 0], idx[:, 1], idx[:, 2]] - self.error_bound
                    best = np.maximum(best, val - np.linalg.norm(pts - c, axis=1))
        outside = np.any((g < -1e-9) | (g > np.array(self.values.shape) - 1 + 1e-9), axis=1)
        best[outside] = -np.inf
        return best


class Collider:
    """Batched collision queries on one scene (use :func:`collider` to get the cached one)."""

    def __init__(self, scene: Scene):
        if not trimesh.ray.has_embree:
            raise SceneError("embree ray casting is not available: pip install embreex "
                             "(the pure-Python fallback is ~10,000x slower and is not used)")
        from trimesh.ray.ray_pyembree import RayMeshIntersector

        self.scene = scene
        self.mesh = scene.mesh
        self.intersector = RayMeshIntersector(self.mesh)
        part = scene.face_part if scene.face_part is not None else np.zeros(scene.n_faces, np.int32)
        solid = scene.part_solid if scene.part_solid is not None else np.zeros(int(part.max()) + 1, bool)
        self._face_part = part
        self._part_solid = np.asarray(solid, bool)

    # ---- rays ------------------------------------------------------------------------------
    def first_hit(self, origins: np.ndarray, directions: np.ndarray, barycentric: bool = False):
        """Face id (n,) int (-1 = miss) and ray parameter t (n,) (inf = miss) of the first hit;
        with ``barycentric``, also embree's (u, v) (n,) each: the hit is (1-u-v) v0 + u v1 + v v2.

        directions need not be unit; t is in units of |direction|.
        """
        o = np.ascontiguousarray(origins, dtype=np.float64)
        d = np.ascontiguousarray(directions, dtype=np.float64)
        # embree needs no unit directions: skip trimesh's normalising copy (a third of the time)
        if barycentric:
            res = self.intersector._scene.run(o, d, output=1)
            tri = np.asarray(res["primID"], dtype=np.int64)
            tri[np.asarray(res["geomID"]) < 0] = -1
            uv = (np.asarray(res["u"], np.float64), np.asarray(res["v"], np.float64))
        else:
            tri = np.asarray(self.intersector._scene.run(o, d), dtype=np.int64)
        t = np.full(len(o), np.inf)
        hit = tri >= 0
        if hit.any():
            fh = tri[hit]
            v0 = self.scene.vertices[self.scene.faces[fh, 0]]
            n = self.face_normals_raw[fh]
            denom = np.einsum("ij,ij->i", n, d[hit])
            with np.errstate(divide="ignore", invalid="ignore"):
                th = np.einsum("ij,ij->i", n, v0 - o[hit]) / denom
            t[hit] = np.where(np.isfinite(th), np.maximum(th, 0.0), 0.0)
        return (tri, t, uv) if barycentric else (tri, t)

    @cached_property
    def face_normals_raw(self) -> np.ndarray:
        """(F, 3) un-normalised face normals (cross product of two edges), cached."""
        tri = self.mesh.vertices[self.mesh.faces]
        return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])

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
        touch or overlap are cast on separate intersectors (see ``_solid_layers``), so a face
        shared by two touching parts (where embree reports one hit for two faces) is seen by both.
        """
        pts = np.atleast_2d(np.asarray(points, float))
        if not self._part_solid.any() or len(pts) == 0:
            return np.zeros(len(pts), bool)
        lo, hi, parts = self._solid_boxes
        idx, part = [], []
        for j in range(len(parts)):  # a point can only be inside a part within the part's box
            k = np.flatnonzero(np.all((pts >= lo[j]) & (pts <= hi[j]), axis=1))
            idx.append(k)
            part.append(np.full(len(k), parts[j]))
        idx, part = np.concatenate(idx), np.concatenate(part)
        out = np.zeros(len(pts), bool)
        out[idx[self._inside_part(pts[idx], part)]] = True
        return out

    @cached_property
    def _solid_boxes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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
        """Solid parts in layers whose boxes are pairwise disjoint, each layer on its own intersector.

        Solids that touch or overlap can have coincident faces (a shared top, a box on a box); a
        multi-hit ray steps past all but one of the faces it meets at one point, which breaks the
        crossing parity. Within a layer no two parts share a point, so that cannot happen.
        Returns the layer of each part (P,) (-1: not solid) and, per layer, (intersector, face_part).
        """
        from trimesh.ray.ray_pyembree import RayMeshIntersector

        lo, hi, parts = self._solid_boxes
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
            sub = trimesh.Trimesh(self.mesh.vertices, self.mesh.faces[faces], process=False, validate=False)
            layers.append((RayMeshIntersector(sub), self._face_part[faces]))
        return layer_of, layers

    def _inside_part(self, points: np.ndarray, parts: np.ndarray) -> np.ndarray:
        """(n,) bool: points[i] is inside the solid part parts[i] (majority of three parities)."""
        votes = np.zeros(len(points), np.int8)
        layer_of, layers = self._solid_layers
        for k, (intersector, face_part) in enumerate(layers):
            sel = np.flatnonzero(layer_of[parts] == k)
            if len(sel) == 0:
                continue
            for d in _RAY_DIRS_INSIDE:
                dirs = np.broadcast_to(d, (len(sel), 3))
                tri, ray = intersector.intersects_id(points[sel], dirs, multiple_hits=True)[:2]
                tri, ray = np.asarray(tri, np.int64), np.asarray(ray, np.int64)
                own = face_part[tri] == parts[sel][ray]
                votes[sel] += (np.bincount(ray[own], minlength=len(sel)) % 2).astype(np.int8)
        return votes >= 2

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """(n,) metres: exact distance to the nearest triangle (slow: ~1000 points/s)."""
        pts = np.atleast_2d(np.asarray(points, float))
        if len(pts) == 0:
            return np.zeros(0)
        out = np.empty(len(pts))
        for i in range(0, len(pts), 2048):
            _, d, _ = trimesh.proximity.closest_point(self.mesh, pts[i:i + 2048])
            out[i:i + 2048] = d
        return out

    def points_free(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(n,) bool: outside every solid and clearance >= margin (exact where the field is unsure)."""
        pts = np.atleast_2d(np.asarray(points, float))
        lb = self.field.lower_bound(pts)
        free = lb >= margin
        unsure = ~free
        if unsure.any():
            idx = np.flatnonzero(unsure)
            ok = ~self.inside(pts[idx])
            if margin > 0 and ok.any():
                near = idx[ok]
                ok[ok] = self.clearance(pts[near]) >= margin
            free[idx] = ok
        return free

    def segments_free(self, a: np.ndarray, b: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(m,) bool: the straight segments a[i]->b[i] (m, 3) keep clearance >= margin throughout.

        A segment passes when it crosses no triangle (one ray each), its ends are free, and samples
        at spacing s along it have clearance >= margin + s/2 (distance is 1-Lipschitz), checked on
        the distance field's lower bound first and exactly only where that is not enough.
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
        step = 0.5 * margin
        for i in np.flatnonzero(ok):
            n = max(int(np.ceil(length[i] / step)), 1)
            s = np.linspace(0.0, 1.0, n + 1)
            pts = a[i] + s[:, None] * d[i]
            need = margin + 0.5 * length[i] / n
            lb = self.field.lower_bound(pts)
            unsure = lb < need
            if unsure.any():
                ok[i] = bool(np.all(self.clearance(pts[unsure]) >= need))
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


def collider(scene: Scene) -> Collider:
    """The scene's collider, built once and cached on the scene object."""
    cached = scene.__dict__.get("_collider")
    if cached is None:
        cached = Collider(scene)
        scene.__dict__["_collider"] = cached
    return cached


def flight_region(scene: Scene, margin_frac: float = 0.08) -> np.ndarray:
    """(2, 3) metres: the scene's flight bounds, else the mesh bounds grown by margin_frac of the diagonal."""
    if scene.flight_bounds is not None:
        return np.asarray(scene.flight_bounds, float)
    b = scene.bounds
    pad = margin_frac * scene.diagonal
    return np.stack([b[0] - pad, b[1] + pad])


def build_distance_field(col: Collider, region: np.ndarray, voxel: float | None = None,
                         max_voxels: int = 2_000_000) -> DistanceField:
    """Distance field over ``region`` (2, 3) grown by 3 voxels; see the module docstring."""
    lo, hi = np.asarray(region[0], float), np.asarray(region[1], float)
    if voxel is None:
        voxel = float(np.cbrt(np.prod(hi - lo) / max_voxels))
    voxel = float(voxel)
    lo = lo - 3 * voxel
    hi = hi + 3 * voxel
    shape = np.maximum(np.ceil((hi - lo) / voxel).astype(int) + 1, 2)
    occ = np.zeros(tuple(shape), bool)
    spacing = 0.5 * voxel
    samples = sample_surface_covering(col.mesh.vertices, col.mesh.faces, spacing, lo, hi)
    ijk = np.rint((samples - lo) / voxel).astype(np.int64)
    keep = np.all((ijk >= 0) & (ijk < shape), axis=1)
    occ[tuple(ijk[keep].T)] = True
    # voxel centres inside solids (only where solids are: scan their bounding boxes)
    centres_inside = _inside_centres(col, lo, voxel, shape)
    occ |= centres_inside
    if not occ.any():
        d_out = np.full(tuple(shape), np.inf, np.float32)
        return DistanceField(lo, voxel, d_out, spacing + np.sqrt(3) / 2 * voxel)
    d_out = ndimage.distance_transform_edt(~occ) * voxel
    d_in = ndimage.distance_transform_edt(centres_inside) * voxel
    values = np.where(centres_inside, -d_in, d_out).astype(np.float32)
    return DistanceField(lo, voxel, values, spacing + np.sqrt(3) / 2 * voxel)


def _inside_centres(col: Collider, lo: np.ndarray, voxel: float, shape) -> np.ndarray:
    out = np.zeros(tuple(shape), bool)
    if not col._part_solid.any():
        return out
    # candidate cells of each solid part: the voxel centres inside its bounding box
    plo, phi, parts = col._solid_boxes
    idx, part = [], []
    for j in range(len(parts)):
        a = np.clip(np.ceil((plo[j] - lo) / voxel).astype(int), 0, np.array(shape) - 1)
        b = np.clip(np.floor((phi[j] - lo) / voxel).astype(int), 0, np.array(shape) - 1)
        if np.all(b >= a):
            g = np.stack(np.meshgrid(*[np.arange(a[i], b[i] + 1) for i in range(3)], indexing="ij"), -1)
            idx.append(g.reshape(-1, 3))
            part.append(np.full(len(idx[-1]), parts[j]))
    if not idx:
        return out
    idx, part = np.concatenate(idx), np.concatenate(part)
    for i in range(0, len(idx), 500_000):
        chunk = idx[i:i + 500_000]
        inside = col._inside_part(lo + chunk * voxel, part[i:i + 500_000])
        out[tuple(chunk[inside].T)] = True
    return out


def sample_surface_covering(vertices: np.ndarray, faces: np.ndarray, spacing: float,
                            lo: np.ndarray | None = None, hi: np.ndarray | None = None) -> np.ndarray:
    """(k, 3) points on the triangles such that every surface point is within ``spacing`` of one.

    Each triangle with longest edge L gets a barycentric grid of n = ceil(L / spacing) steps;
    triangles entirely outside [lo, hi] (grown by spacing) are skipped.
    """
    tri = vertices[faces]
    if lo is not None:
        tmin, tmax = tri.min(1), tri.max(1)
        keep = np.all((tmax >= lo - spacing) & (tmin <= hi + spacing), axis=1)
        tri = tri[keep]
    if len(tri) == 0:
        return np.zeros((0, 3))
    edges = np.stack([np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1), np.linalg.norm(tri[:, 2] - tri[:, 1], axis=1),
                      np.linalg.norm(tri[:, 0] - tri[:, 2], axis=1)], 1).max(1)
    n_steps = np.maximum(np.ceil(edges / spacing).astype(np.int64), 1)
    out = [tri.reshape(-1, 3)]
    for n in np.unique(n_steps):
        if n == 1:
            continue
        sel = tri[n_steps == n]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        m = (i + j) <= n
        u, v = (i[m] / n), (j[m] / n)
        w = 1 - u - v
        bary = np.stack([w, u, v], 1)  # (q, 3)
        chunk = max(1, 2_000_000 // len(bary))
        for k in range(0, len(sel), chunk):
            out.append(np.einsum("qk,tkd->tqd", bary, sel[k:k + chunk]).reshape(-1, 3))
    return np.concatenate(out)
