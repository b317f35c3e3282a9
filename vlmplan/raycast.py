"""Ray-casting engines: first hits (and all hits) of batched rays on one triangle mesh.

Two engines behind one interface, picked by name:

``"embree"``
    trimesh + embreex (Embree, one thread: embreex holds the GIL). Always installed.
``"open3d"``
    Open3D's ``RaycastingScene`` (Embree 4, multi-threaded), the optional ``vlmplan[open3d]``
    extra; it also answers closest-point distances (:meth:`RayEngine.distance`), which the
    collider uses instead of trimesh's rtree search.
``"auto"``
    The fastest available, in the order of :data:`AUTO_ORDER` (measured by
    ``vlmplan bench render``: Open3D was the faster on city_block, docs/experiments.md).

The default engine is ``auto``, or the ``VLMPLAN_RAYCAST`` environment variable. Both engines
work in float32 internally: coordinates are shifted to the mesh's bounding-box centre first (as
trimesh does for embree). Hit distances are Open3D's own (float32) or, for embree (whose fast
path returns face ids only), float64 from the hit face's plane.
trimesh's pure-Python ray fallback (about 10,000x slower) is refused with one line.
Nothing here imports open3d until an Open3D engine is made (``import vlmplan`` stays light).
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass

import numpy as np

from .errors import SceneError

AUTO_ORDER = ("open3d", "embree")
"""Engines ``"auto"`` tries, fastest first."""
ENV_VAR = "VLMPLAN_RAYCAST"
"""Environment variable naming the default engine (``auto`` when unset)."""
_INVALID = np.uint32(0xFFFFFFFF)
_open3d_failure: str | None = None
_open3d_missing = False  # not installed at all (no note then)
_noted = False


@dataclass(frozen=True, eq=False)
class Hits:
    """First hits of n rays."""

    face: np.ndarray
    """(n,) int64 triangle index of the first hit; -1 = miss."""
    t: np.ndarray
    """(n,) float64 ray parameter of the hit, in units of |direction|; inf = miss."""
    uv: np.ndarray | None = None
    """(n, 2) float64 barycentric (u, v) of the hit (point = (1-u-v) v0 + u v1 + v v2), when asked."""


class RayEngine:
    """One triangle mesh (vertices (V, 3) metres, faces (F, 3)) ready for batched ray queries."""

    name = ""
    supports_distance = False
    """Whether :meth:`distance` is available (closest-point queries)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        self.vertices = np.ascontiguousarray(vertices, np.float64)
        self.faces = np.ascontiguousarray(faces, np.int64)
        lo, hi = (self.vertices.min(0), self.vertices.max(0)) if len(self.vertices) else (np.zeros(3), np.zeros(3))
        self.centre = 0.5 * (lo + hi)
        """(3,) metres: the shift applied before converting to float32."""
        self.half_extent = float(np.max(np.abs(hi - lo)) / 2) if len(self.vertices) else 0.0

    # ---- the interface ---------------------------------------------------------------------
    def first_hit(self, origins: np.ndarray, directions: np.ndarray, barycentric: bool = False) -> Hits:
        """First hits of rays origins (n, 3) (or one (3,) for all) + t directions (n, 3) (not
        necessarily unit), t >= 0."""
        d = np.ascontiguousarray(directions, np.float64).reshape(-1, 3)
        o = np.asarray(origins, np.float64)
        one = o.ndim == 1 or len(o) == 1  # one origin for every ray: broadcast, never copied
        o = np.broadcast_to(o.reshape(-1, 3)[0] if one else o, d.shape)
        o_shifted = np.broadcast_to(o[0] - self.centre, d.shape) if one else o - self.centre
        face, t, uv = self._first_faces(o_shifted, d, barycentric)
        return Hits(face, self.plane_t(o, d, face) if t is None else t, uv)

    def all_hits(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every crossing of the rays (n, 3) with the mesh: ray index (k,) and face (k,), int64."""
        raise NotImplementedError

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(n,) float64 metres: distance of points (n, 3) to the nearest triangle, within
        :meth:`distance_tolerance` of the exact value (engines with ``supports_distance`` only)."""
        raise SceneError(f"the {self.name!r} ray engine has no distance queries; use 'open3d'")

    def distance_tolerance(self, points: np.ndarray, distances: np.ndarray) -> np.ndarray:
        """(n,) metres: a bound on |distance() - exact distance| (float32 rounding, 256 ulps of the
        larger of the coordinates' magnitude after the shift and the distance: measured errors
        are about 100x smaller, see tests/test_raycast.py)."""
        mag = np.max(np.abs(np.asarray(points, float) - self.centre), axis=1)
        return 2.0 ** -15 * (np.maximum(mag, self.half_extent) + np.asarray(distances, float)) + 1e-9

    # ---- helpers -----------------------------------------------------------------------------
    def _first_faces(self, o_shifted: np.ndarray, d: np.ndarray, barycentric: bool):
        """(face (n,), t (n,) or None to compute it from the planes, uv (n, 2) or None)."""
        raise NotImplementedError

    def plane_t(self, o: np.ndarray, d: np.ndarray, face: np.ndarray) -> np.ndarray:
        """(n,) float64 ray parameter of the hit on ``face`` (n,) from its plane (inf where -1)."""
        t = np.full(len(o), np.inf)
        hit = face >= 0
        if hit.any():
            fh = face[hit]
            v0 = self.vertices[self.faces[fh, 0]]
            n = self.face_normals_raw[fh]
            with np.errstate(divide="ignore", invalid="ignore"):
                th = np.einsum("ij,ij->i", n, v0 - o[hit]) / np.einsum("ij,ij->i", n, d[hit])
            t[hit] = np.where(np.isfinite(th), np.maximum(th, 0.0), 0.0)
        return t

    @property
    def face_normals_raw(self) -> np.ndarray:
        """(F, 3) un-normalised face normals (cross product of two edges), cached."""
        n = self.__dict__.get("_normals")
        if n is None:
            tri = self.vertices[self.faces]
            n = self.__dict__["_normals"] = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        return n


class EmbreeEngine(RayEngine):
    """trimesh + embreex."""

    name = "embree"

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        import trimesh

        if not trimesh.ray.has_embree:
            raise SceneError("embree ray casting is not available: pip install embreex "
                             "(the pure-Python fallback is ~10,000x slower and is not used)")
        from trimesh.ray.ray_pyembree import RayMeshIntersector

        super().__init__(vertices, faces)
        mesh = trimesh.Trimesh(self.vertices - self.centre, self.faces, process=False, validate=False)
        self._intersector = RayMeshIntersector(mesh)

    def _first_faces(self, o_shifted, d, barycentric):
        # embree needs no unit directions: skip trimesh's normalising copy (a third of the time)
        scene = self._intersector._scene
        o_shifted = np.ascontiguousarray(o_shifted)
        if not barycentric:
            return np.asarray(scene.run(o_shifted, d), dtype=np.int64), None, None
        res = scene.run(o_shifted, d, output=1)
        face = np.asarray(res["primID"], dtype=np.int64)
        face[np.asarray(res["geomID"]) < 0] = -1
        return face, None, np.stack([np.asarray(res["u"], np.float64), np.asarray(res["v"], np.float64)], 1)

    def all_hits(self, origins, directions):
        o = np.ascontiguousarray(origins, np.float64).reshape(-1, 3) - self.centre
        d = np.ascontiguousarray(directions, np.float64).reshape(-1, 3)
        tri, ray = self._intersector.intersects_id(o, d, multiple_hits=True)[:2]
        return np.asarray(ray, np.int64), np.asarray(tri, np.int64)


class Open3DEngine(RayEngine):
    """Open3D's RaycastingScene (CPU, ``threads`` 0 = all cores)."""

    name = "open3d"
    supports_distance = True

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, threads: int = 0):
        o3d = _import_open3d()
        if o3d is None:
            raise SceneError(f"the 'open3d' ray engine is not available ({_open3d_failure}); "
                             f"pip install 'vlmplan[open3d]' (Debian also needs libusb-1.0-0), or use 'embree'")
        super().__init__(vertices, faces)
        self._o3d = o3d
        self.threads = int(threads)
        self._scene = o3d.t.geometry.RaycastingScene()
        if len(self.faces):
            self._scene.add_triangles(o3d.core.Tensor(np.ascontiguousarray(self.vertices - self.centre, np.float32)),
                                      o3d.core.Tensor(np.ascontiguousarray(self.faces, np.uint32)))

    def _rays(self, o_shifted: np.ndarray, d: np.ndarray):
        rays = np.empty((len(o_shifted), 6), np.float32)
        rays[:, :3] = o_shifted[0] if o_shifted.strides[0] == 0 else o_shifted
        rays[:, 3:] = d
        return self._o3d.core.Tensor.from_numpy(rays)

    def _first_faces(self, o_shifted, d, barycentric):
        if len(o_shifted) == 0:
            return np.zeros(0, np.int64), np.zeros(0), (np.zeros((0, 2)) if barycentric else None)
        ans = self._scene.cast_rays(self._rays(o_shifted, d), nthreads=self.threads)
        prim = ans["primitive_ids"].numpy()
        face = prim.astype(np.int64)
        face[prim == _INVALID] = -1
        t = ans["t_hit"].numpy().astype(np.float64)  # inf on a miss
        uv = ans["primitive_uvs"].numpy().astype(np.float64) if barycentric else None
        return face, t, uv

    def all_hits(self, origins, directions):
        o = np.ascontiguousarray(origins, np.float64).reshape(-1, 3) - self.centre
        d = np.ascontiguousarray(directions, np.float64).reshape(-1, 3)
        if len(o) == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        ans = self._scene.list_intersections(self._rays(o, d), nthreads=self.threads)
        return ans["ray_ids"].numpy().astype(np.int64), ans["primitive_ids"].numpy().astype(np.int64)

    def distance(self, points):
        p = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 3) - self.centre, np.float32)
        if len(p) == 0:
            return np.zeros(0)
        if len(self.faces) == 0:
            return np.full(len(p), np.inf)
        q = self._o3d.core.Tensor.from_numpy(p)
        return self._scene.compute_distance(q, nthreads=self.threads).numpy().astype(np.float64)


ENGINES: dict[str, type[RayEngine]] = {"embree": EmbreeEngine, "open3d": Open3DEngine}
"""Engine classes by name."""


def _import_open3d():
    """The open3d module, or None (with the reason kept in ``_open3d_failure``) when it will not import."""
    global _open3d_failure
    if _open3d_failure is not None:
        return None
    global _open3d_missing
    # Open3D starts its WebRTC visualiser when imported inside Jupyter (a banner in the notebook's
    # output and most of a second); only its ray casting is used here. A user's setting wins.
    os.environ.setdefault("OPEN3D_DISABLE_WEB_VISUALIZER", "true")
    try:
        import open3d
    except (ImportError, OSError) as exc:  # OSError: a shared library such as libusb-1.0 is missing
        _open3d_missing = isinstance(exc, ModuleNotFoundError) and exc.name == "open3d"
        _open3d_failure = f"import open3d failed: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"
        return None
    return open3d


def engine_available(name: str) -> bool:
    """Whether engine ``name`` (a key of :data:`ENGINES`) can be made here."""
    _check_name(name, allow_auto=False)
    if name == "embree":
        import trimesh

        return bool(trimesh.ray.has_embree)
    return _import_open3d() is not None


def available_engines() -> list[str]:
    """Names of the engines that can be made here, fastest first."""
    return [n for n in AUTO_ORDER if engine_available(n)]


def resolve_engine(name: str | None = None) -> str:
    """The engine a name stands for: ``None`` = ``$VLMPLAN_RAYCAST`` or ``auto``; ``auto`` = the
    first available of :data:`AUTO_ORDER` (one note when open3d is installed but will not import)."""
    global _noted
    name = (name or os.environ.get(ENV_VAR) or "auto").strip().lower()
    _check_name(name, allow_auto=True)
    if name != "auto":
        return name
    found = available_engines()
    if not found:
        raise SceneError("no ray-casting engine is available: pip install embreex (or 'vlmplan[open3d]'); "
                         "trimesh's pure-Python fallback is ~10,000x slower and is not used")
    if found[0] != AUTO_ORDER[0] and _open3d_failure and not _open3d_missing and not _noted:
        _noted = True
        warnings.warn(f"open3d is installed but unusable ({_open3d_failure}); ray casting falls back to embree",
                      RuntimeWarning, stacklevel=2)
    return found[0]


def make_engine(name: str | None, vertices: np.ndarray, faces: np.ndarray) -> RayEngine:
    """A new engine ``name`` (see :func:`resolve_engine`) on vertices (V, 3) and faces (F, 3)."""
    return ENGINES[resolve_engine(name)](vertices, faces)


def _check_name(name: str, allow_auto: bool) -> None:
    valid = (("auto",) if allow_auto else ()) + tuple(ENGINES)
    if name not in valid:
        raise SceneError(f"unknown ray engine {name!r}; valid: {', '.join(valid)}")
