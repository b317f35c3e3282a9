"""Reading a scene file (GLB/GLTF node names, OBJ groups, PLY/STL/OFF, or a point cloud) plus its
optional sidecar into a :class:`~vlmplan.scene.Scene`.

Every format is first flattened into one *raw* dict of arrays in the file's frame and units
(vertices, faces, per-face colour / uv / texture, per-face node index with the chain of node
names above each node, solid parts); :func:`~vlmplan.scenes.sidecar.raw_to_scene` then applies
the sidecar.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from ..errors import SceneError
from ..scene import Scene
from .builder import solid_components
from .points import points_to_raw, read_points
from .precheck import inside, precheck_file
from .sidecar import raw_to_scene, read_sidecar

MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply", ".stl", ".off")
POINT_SUFFIXES = (".xyz", ".npy", ".pts")


def load_scene_file(path: str | Path, sidecar: str | Path | None = None) -> Scene:
    """A scene from a mesh / point-cloud file, with ``sidecar`` (default ``<stem>.scene.json``)."""
    path = Path(path)
    if not path.exists():
        raise SceneError(f"scene file not found: {path}")
    if path.is_dir():
        raise SceneError(f"{path} is a folder; give the scene's mesh or point-cloud file")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES + POINT_SUFFIXES:
        raise SceneError(f"unknown scene format {suffix!r} for {path}; use one of "
                         + ", ".join(MESH_SUFFIXES + POINT_SUFFIXES))
    precheck_file(path)  # empty, another format, truncated, too large, or pointing outside its folder
    side = read_sidecar(Path(sidecar) if sidecar else path.with_name(path.stem + ".scene.json"),
                        default_up="y" if suffix in (".glb", ".gltf") else "z")
    if suffix in POINT_SUFFIXES:
        raw = points_to_raw(read_points(path), side)
    else:
        loaded = _load_trimesh(path)
        if isinstance(loaded, trimesh.PointCloud):
            raw = points_to_raw((np.asarray(loaded.vertices), _pc_colors(loaded)), side)
        else:
            try:
                raw = _scene_to_raw(loaded)
            except SceneError as e:
                raise SceneError(f"{path}: {e}") from None
    return raw_to_scene(path.stem, raw, side, source=str(path))


class _FolderResolver(trimesh.resolvers.FilePathResolver):
    """trimesh's file resolver, confined to the scene's folder (textures, buffers, materials)."""

    def __init__(self, scene_file: Path):
        super().__init__(scene_file)
        self._scene_file = scene_file

    def get(self, name):
        inside(self._scene_file, str(name), "referenced file")
        return super().get(name)


def _load_trimesh(path: Path):
    suffix = path.suffix.lower()
    resolver = _FolderResolver(path)
    try:  # process=False: trimesh's processing silently drops non-finite vertices and their faces
        with path.open("rb") as f:
            if suffix == ".obj":
                loaded = trimesh.load(f, file_type="obj", resolver=resolver, force="scene", split_objects=True,
                                      split_groups=True, group_material=False, process=False)
            else:
                loaded = trimesh.load(f, file_type=suffix[1:], resolver=resolver,
                                      force=None if suffix == ".ply" else "scene", process=False)
    except SceneError:
        raise
    except MemoryError:
        raise SceneError(f"{path} does not fit in memory; decimate it or use a machine with more memory") from None
    except Exception as e:  # trimesh raises many types for broken files
        cause = " ".join(f"{type(e).__name__}: {e}".split())[:200]
        raise SceneError(f"cannot read {path} as {suffix[1:].upper()} ({cause}); is it a complete, valid "
                         f"{suffix[1:].upper()} file?") from None
    geoms = list(loaded.geometry.values()) if isinstance(loaded, trimesh.Scene) else [loaded]
    for g in geoms:
        v = getattr(g, "vertices", None)
        if v is not None and len(v) and not np.isfinite(np.asarray(v, float)).all():
            raise SceneError(f"{path} has non-finite vertex coordinates (NaN or inf)")
    if suffix not in (".glb", ".gltf"):  # what process=True did (trimesh's glTF loader never merges)
        for g in geoms:
            if isinstance(g, trimesh.Trimesh):
                g.process()
    if isinstance(loaded, trimesh.Trimesh):
        if len(loaded.faces) == 0:
            return trimesh.PointCloud(loaded.vertices, colors=_vertex_rgb(loaded))
        sc = trimesh.Scene()
        sc.add_geometry(loaded, node_name=path.stem, geom_name=path.stem)
        return sc
    if isinstance(loaded, trimesh.PointCloud):
        return loaded
    return loaded


def _vertex_rgb(mesh) -> np.ndarray | None:
    try:
        c = mesh.visual.vertex_colors
        return None if c is None else np.asarray(c)[:, :3]
    except Exception:
        return None


def _pc_colors(pc: trimesh.PointCloud) -> np.ndarray | None:
    c = getattr(pc, "colors", None)
    if c is None or len(c) == 0:
        return None
    return np.asarray(c)[:, :3]


def _scene_to_raw(sc: trimesh.Scene) -> dict:
    """Flatten a trimesh scene into arrays with, per face, the chain of node names above it."""
    verts, faces, rgb, uvs, ftex, fnode, fpart, solid = [], [], [], [], [], [], [], []
    textures: list[np.ndarray] = []
    tex_ids: dict[int, int] = {}
    node_names: list[tuple[str, ...]] = []
    offset = 0
    for node in sc.graph.nodes_geometry:
        T, gname = sc.graph[node]
        geom = sc.geometry[gname]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        v = trimesh.transform_points(np.asarray(geom.vertices, float), T)
        f = np.asarray(geom.faces, np.int64)
        c, uv, t = _visual_arrays(geom, textures, tex_ids)
        chain = _node_chain(sc, node) + (gname,)
        node_names.append(chain)
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
        rgb.append(c)
        uvs.append(uv)
        ftex.append(np.full(len(f), t, np.int16))
        fnode.append(np.full(len(f), len(node_names) - 1, np.int32))
        labels, closed = solid_components(v, f)
        fpart.append(labels + len(solid))
        solid.extend(closed.tolist())
    if not faces:
        raise SceneError("the file holds no triangles (a point cloud? give it as .xyz, .pts, .npy or a PLY "
                         "without faces)")
    return dict(vertices=np.concatenate(verts), faces=np.concatenate(faces), rgb=np.concatenate(rgb),
                uv=np.concatenate(uvs) if textures else None,
                tex=np.concatenate(ftex) if textures else None, textures=tuple(textures),
                face_node=np.concatenate(fnode), node_names=node_names,
                face_part=np.concatenate(fpart), part_solid=np.array(solid))


def _node_chain(sc: trimesh.Scene, node: str) -> tuple[str, ...]:
    chain = [node]
    parents = getattr(sc.graph.transforms, "parents", {})
    while node in parents and parents[node] != sc.graph.base_frame:
        node = parents[node]
        chain.append(node)
    return tuple(chain)


def _visual_arrays(geom: trimesh.Trimesh, textures: list, tex_ids: dict):
    nf = len(geom.faces)
    vis = geom.visual
    uv = np.zeros((nf, 3, 2), np.float32)
    if isinstance(vis, trimesh.visual.TextureVisuals):
        mat = vis.material
        img = getattr(mat, "baseColorTexture", None) or getattr(mat, "image", None)
        base = getattr(mat, "baseColorFactor", None)
        if base is None:
            base = getattr(mat, "main_color", None)
        if img is not None and vis.uv is not None and len(vis.uv) == len(geom.vertices):
            key = id(img)
            if key not in tex_ids:
                arr = np.asarray(img.convert("RGB"), np.uint8)[::-1]  # row 0 = v 0 (bottom)
                textures.append(np.ascontiguousarray(arr))
                tex_ids[key] = len(textures) - 1
            uv[:] = np.asarray(vis.uv, np.float32)[geom.faces]
            tex = textures[tex_ids[key]]
            mean = tex.reshape(-1, 3).mean(axis=0)
            return np.broadcast_to(mean.astype(np.uint8), (nf, 3)).copy(), uv, tex_ids[key]
        color = np.asarray(base if base is not None else (180, 180, 180, 255))[:3]
        if color.max() <= 1.0 and color.dtype.kind == "f":
            color = color * 255
        return np.broadcast_to(color.astype(np.uint8), (nf, 3)).copy(), uv, -1
    try:
        fc = np.asarray(vis.face_colors)[:, :3]
    except Exception:
        fc = np.full((nf, 3), 180, np.uint8)
    return fc.astype(np.uint8), uv, -1
