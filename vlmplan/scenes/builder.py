"""Building a :class:`~vlmplan.scene.Scene`: :class:`SceneBuilder` assembles trimesh parts (the
procedural built-in scenes), :func:`make_scene` validates flat arrays and makes the objects (every
loader ends there), and :func:`solid_components` finds the closed pieces of a triangle soup."""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import trimesh

from ..errors import SceneError, UnknownObject
from ..scene import Medium, Scene, SceneObject


@dataclass
class _Part:
    mesh: trimesh.Trimesh
    rgb: np.ndarray  # (F, 3) uint8
    object: str | None
    uv: np.ndarray | None  # (F, 3, 2)
    texture: int
    solid: bool


@dataclass
class SceneBuilder:
    """Assemble a scene from trimesh parts, then :meth:`build` a frozen :class:`Scene`.

    >>> b = SceneBuilder("toy")
    >>> b.add(trimesh.creation.box((1, 1, 1)), color=(200, 30, 30), object="crate")
    >>> b.annotate("crate", aliases=("box",), front=(1, 0, 0))
    >>> scene = b.build(requests=("fly around the crate",))
    """

    name: str
    parts: list[_Part] = field(default_factory=list)
    textures: list[np.ndarray] = field(default_factory=list)
    annotations: dict[str, dict] = field(default_factory=dict)

    def add(
        self,
        mesh: trimesh.Trimesh,
        color: Sequence[int] | np.ndarray = (180, 180, 180),
        object: str | None = None,
        texture: np.ndarray | None = None,
        uv: np.ndarray | None = None,
        solid: bool | None = None,
    ) -> SceneBuilder:
        """Add one part.

        color: (3,) uint8 for the whole part, or (F, 3) per face.
        object: name of the object this part belongs to (several parts may share a name).
        texture: (h, w, 3) uint8 image; uv: (V, 2) per-vertex texture coordinates in [0, 1].
        solid: the part is a closed solid (default: ``mesh.is_watertight``).
        """
        mesh = trimesh.Trimesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces), process=False)
        nf = len(mesh.faces)
        rgb = np.asarray(color, dtype=np.uint8)
        rgb = np.broadcast_to(rgb[..., :3], (nf, 3)).copy() if rgb.ndim == 1 else rgb[:, :3].astype(np.uint8)
        tex_id, face_uv = -1, None
        if texture is not None:
            if uv is None:
                raise SceneError(f"part of {object or self.name!r}: a texture needs uv coordinates")
            tex = np.ascontiguousarray(np.asarray(texture, dtype=np.uint8)[..., :3])
            self.textures.append(tex)
            tex_id = len(self.textures) - 1
            face_uv = np.asarray(uv, dtype=np.float32)[mesh.faces]
            rgb[:] = tex.reshape(-1, 3).mean(axis=0).astype(np.uint8)
        self.parts.append(_Part(mesh, rgb, object, face_uv, tex_id,
                                bool(mesh.is_watertight) if solid is None else bool(solid)))
        return self

    def annotate(self, object: str, aliases: Iterable[str] = (), front: Sequence[float] | None = None) -> SceneBuilder:
        """Give an object aliases and a front direction (world frame)."""
        self.annotations[object] = {"aliases": tuple(aliases), "front": front}
        return self

    def build(
        self,
        requests: Iterable[str] = (),
        medium: Medium = "air",
        flight_bounds: np.ndarray | None = None,
        water_level: float | None = None,
        home: Sequence[float] | None = None,
        description: str = "",
        source: str = "",
    ) -> Scene:
        if not self.parts:
            raise SceneError(f"scene {self.name!r} has no parts")
        names = list(dict.fromkeys(p.object for p in self.parts if p.object))
        for key in self.annotations:
            if key not in names:
                raise UnknownObject(key, names, where=f"builder {self.name!r}")
        verts, faces, rgb, fobj, fpart, uvs, ftex = [], [], [], [], [], [], []
        offset = 0
        for i, p in enumerate(self.parts):
            nf = len(p.mesh.faces)
            verts.append(p.mesh.vertices)
            faces.append(p.mesh.faces + offset)
            offset += len(p.mesh.vertices)
            rgb.append(p.rgb)
            fobj.append(np.full(nf, names.index(p.object) if p.object else -1, np.int32))
            fpart.append(np.full(nf, i, np.int32))
            uvs.append(p.uv if p.uv is not None else np.zeros((nf, 3, 2), np.float32))
            ftex.append(np.full(nf, p.texture, np.int16))
        any_tex = any(p.texture >= 0 for p in self.parts)
        return make_scene(
            name=self.name,
            vertices=np.concatenate(verts),
            faces=np.concatenate(faces),
            face_rgb=np.concatenate(rgb),
            face_object=np.concatenate(fobj),
            object_names=names,
            annotations=self.annotations,
            face_part=np.concatenate(fpart),
            part_solid=np.array([p.solid for p in self.parts]),
            face_uv=np.concatenate(uvs) if any_tex else None,
            face_texture=np.concatenate(ftex) if any_tex else None,
            textures=tuple(self.textures),
            requests=tuple(requests),
            medium=medium,
            flight_bounds=None if flight_bounds is None else np.asarray(flight_bounds, float),
            home=None if home is None else np.asarray(home, float),
            water_level=water_level,
            description=description,
            source=source or f"built by vlmplan.scenes ({self.name})",
        )


MAX_COORDINATE_M = 100_000.0
"""Largest |coordinate| (metres, after the sidecar's units) a scene may have: embree casts rays in
float32, whose resolution at 1e5 m is under a centimetre."""


def make_scene(
    name: str,
    vertices: np.ndarray,
    faces: np.ndarray,
    face_rgb: np.ndarray,
    face_object: np.ndarray,
    object_names: Sequence[str],
    annotations: dict[str, dict] | None = None,
    **kwargs,
) -> Scene:
    """Validate arrays, drop degenerate/duplicate faces (with a warning) and make the objects."""
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) == 0 or len(vertices) == 0:
        raise SceneError(f"scene {name!r} is empty: no triangles")
    if not np.isfinite(vertices).all():
        raise SceneError(f"scene {name!r} has non-finite vertex coordinates")
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.min() < 0 or faces.max() >= len(vertices):
        raise SceneError(f"scene {name!r} has faces that index missing vertices")
    reach = float(np.abs(vertices).max())
    if reach > MAX_COORDINATE_M:
        raise SceneError(f"scene {name!r} has coordinates up to {reach:.3g} m; vlmplan needs them within "
                         f"+-{MAX_COORDINATE_M:,.0f} m (ray casting is single precision): move the origin into "
                         "the scene (subtract e.g. its UTM offset) or check its units (sidecar 'units')")
    keep = _valid_faces(vertices, faces)
    if not keep.all():
        warnings.warn(f"scene {name!r}: dropped {int((~keep).sum())} degenerate or duplicate faces", stacklevel=3)
        faces, face_rgb, face_object = faces[keep], face_rgb[keep], face_object[keep]
        for k in ("face_part", "face_uv", "face_texture"):
            if kwargs.get(k) is not None:
                kwargs[k] = kwargs[k][keep]
        if len(faces) == 0:
            raise SceneError(f"scene {name!r} is empty: no usable triangle, every face has zero area or repeats "
                             "another (degenerate); the mesh has no surface to inspect")
    objects = _make_objects(vertices, faces, face_object, object_names, annotations or {})
    if kwargs.get("face_part") is None:
        kwargs["face_part"] = np.zeros(len(faces), np.int32)
        kwargs["part_solid"] = np.zeros(1, bool)
    return Scene(name=name, vertices=vertices, faces=faces, face_rgb=np.asarray(face_rgb, np.uint8),
                 face_object=np.asarray(face_object, np.int32), objects=objects, **kwargs)


def _valid_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    scale = max(float(np.ptp(vertices, axis=0).max()), 1e-9)
    keep = area2 > (1e-12 * scale * scale)
    keep &= (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    unique = np.zeros(len(faces), bool)
    unique[first] = True
    return keep & unique


def _make_objects(vertices, faces, face_object, names, annotations) -> tuple[SceneObject, ...]:
    objects = []
    for i, n in enumerate(names):
        ids = np.flatnonzero(face_object == i)
        if len(ids) == 0:
            raise SceneError(f"object {n!r} has no faces left")
        pts = vertices[faces[ids].ravel()]
        ann = annotations.get(n, {})
        front = ann.get("front")
        if front is not None:
            front = np.asarray(front, float)
            if front.shape != (3,) or not np.isfinite(front).all() or np.linalg.norm(front) == 0:
                raise SceneError(f"object {n!r}: front must be a non-zero [x, y, z]")
            front = front / np.linalg.norm(front)
        box = np.asarray(ann["bounds"], float) if "bounds" in ann else np.stack([pts.min(0), pts.max(0)])
        objects.append(SceneObject(n, i, ids, box,
                                   tuple(ann.get("aliases", ())), front))
    return tuple(objects)


def merged_vertex_ids(vertices: np.ndarray, rel_tol: float = 1e-9) -> np.ndarray:
    """(V,) int: one id per group of vertices closer than ``rel_tol`` x the scene's size (the
    smallest index of each group; chains join).

    A distance test, not rounding to a grid: twins a last bit apart on either side of a grid line
    would round apart on one CPU and together on another."""
    from scipy import sparse
    from scipy.sparse import csgraph
    from scipy.spatial import cKDTree

    v = np.asarray(vertices, float)
    scale = max(float(np.ptp(v, axis=0).max()), 1e-9) if len(v) else 1.0
    pairs = cKDTree(v).query_pairs(rel_tol * scale, output_type="ndarray") if len(v) else np.zeros((0, 2), int)
    if not len(pairs):
        return np.arange(len(v))
    g = sparse.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(v), len(v)))
    _, label = csgraph.connected_components(g, directed=False)
    first = np.full(label.max() + 1, len(v))
    np.minimum.at(first, label, np.arange(len(v)))
    return first[label]


def solid_components(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Connected pieces of a triangle soup (vertices merged by position) and whether each is closed.

    Returns (F,) int component labels and (C,) bool: every edge of the piece has exactly two faces.
    """
    f = merged_vertex_ids(vertices)[faces]
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    edge_face = np.tile(np.arange(len(f)), 3)
    uniq, inv, counts = np.unique(edges, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    from scipy import sparse
    from scipy.sparse import csgraph

    # faces sharing an edge are connected: join each face to its edges' first face
    order = np.argsort(inv, kind="stable")
    first = np.full(len(uniq), -1)
    first[inv[order[::-1]]] = edge_face[order[::-1]]
    g = sparse.csr_matrix((np.ones(len(edge_face)), (edge_face, first[inv])), shape=(len(f), len(f)))
    n, labels = csgraph.connected_components(g, directed=False)
    bad = np.zeros(n, bool)
    np.logical_or.at(bad, labels[edge_face], (counts[inv] != 2))
    return labels.astype(np.int32), ~bad
