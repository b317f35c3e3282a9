"""Looking at a scene file before loading it: is it what its suffix says, is it whole, how big is
it, and does it point at files outside its folder?

:func:`precheck_file` reads only headers (and, for text formats, counts lines) and raises a
SceneError naming the file, what is wrong and what would be right:

* empty (0 bytes), or not the format its suffix names (a GLB without its ``glTF`` magic, a
  PLY without ``ply``, a binary STL whose size disagrees with its triangle count, ...);
* truncated (a GLB shorter than its header says, a binary STL or PLY shorter than its counts);
* larger than :func:`max_triangles` (``VLMPLAN_MAX_TRIANGLES``, default 5,000,000) or
  :data:`MAX_POINTS`, refused before any memory is spent on it;
* a texture, buffer or material library (glTF ``uri``, OBJ ``mtllib``, MTL ``map_*``) whose path
  leaves the scene's folder (``../``, absolute paths): scene files never make vlmplan read
  elsewhere. ``data:`` URIs (embedded) are fine.
"""

from __future__ import annotations

import json
import os
import re
import struct
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from ..errors import SceneError

DEFAULT_MAX_TRIANGLES = 5_000_000
MAX_POINTS = 20_000_000
"""Points a point-cloud file may hold."""
_CHUNK = 1 << 22


def max_triangles() -> int:
    """$VLMPLAN_MAX_TRIANGLES, else 5,000,000: the largest mesh vlmplan loads (about 1 GB per
    million triangles once ray casting and the distance field are built)."""
    env = os.environ.get("VLMPLAN_MAX_TRIANGLES", "")
    try:
        return max(1, int(env)) if env.strip() else DEFAULT_MAX_TRIANGLES
    except ValueError:
        raise SceneError(f"VLMPLAN_MAX_TRIANGLES must be a whole number, got {env!r}") from None


def precheck_file(path: Path) -> None:
    """SceneError if ``path`` is empty, not its format, truncated, too large, or refers outside its
    folder (see the module docstring)."""
    size = path.stat().st_size
    if size == 0:
        raise SceneError(f"{path} is empty (0 bytes); give a mesh (GLB, glTF, OBJ, PLY, STL, OFF) or a point "
                         "cloud (XYZ, PTS, NPY) file")
    suffix = path.suffix.lower()
    with path.open("rb") as f:
        head = f.read(4096)
    check = {".glb": _glb, ".gltf": _gltf, ".stl": _stl, ".ply": _ply, ".obj": _obj, ".off": _off,
             ".npy": _npy, ".xyz": _xyz, ".pts": _xyz}.get(suffix)
    if check is not None:
        check(path, head, size)


def _not_format(path: Path, fmt: str, head: bytes) -> SceneError:
    shown = head[:16].decode("latin-1").encode("unicode_escape").decode("ascii")
    article = "an" if fmt[0] in "AEFHILMNORSX" else "a"
    return SceneError(f"{path} is not {article} {fmt} file (it starts with '{shown}'); check the file and its suffix")


def _too_many(path: Path, n: int, what: str = "triangles") -> SceneError:
    limit = max_triangles() if what == "triangles" else MAX_POINTS
    hint = ("decimate it (e.g. Blender, MeshLab quadric edge collapse) or raise VLMPLAN_MAX_TRIANGLES"
            if what == "triangles" else "subsample it")
    return SceneError(f"{path} holds {n:,} {what}; vlmplan loads at most {limit:,} ({hint})")


def _limit(path: Path, n: int) -> None:
    if n > max_triangles():
        raise _too_many(path, n)


# ---- glTF ---------------------------------------------------------------------------------------

def _glb(path: Path, head: bytes, size: int) -> None:
    if len(head) < 20 or head[:4] != b"glTF":
        raise _not_format(path, "GLB (binary glTF)", head)
    _, declared = struct.unpack_from("<II", head, 4)
    if declared > size:
        raise SceneError(f"{path} is truncated: its header says {declared:,} bytes, the file has {size:,}; "
                         "copy or export it again")
    length, kind = struct.unpack_from("<II", head, 12)
    if kind != 0x4E4F534A or 20 + length > size:
        raise SceneError(f"{path} is truncated or damaged (no complete JSON chunk); export it again")
    with path.open("rb") as f:
        f.seek(20)
        raw = f.read(length)
    _gltf_json(path, raw)


def _gltf(path: Path, head: bytes, size: int) -> None:
    if size > 200_000_000:
        raise SceneError(f"{path} is a {size:,}-byte glTF JSON; save it as GLB with external data beside it")
    _gltf_json(path, path.read_bytes())


def _gltf_json(path: Path, raw: bytes) -> None:
    try:
        doc = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as e:
        raise SceneError(f"{path}: its glTF JSON is damaged ({type(e).__name__}); export it again") from None
    if not isinstance(doc, dict):
        raise SceneError(f"{path}: its glTF JSON is not an object; export it again")
    for kind in ("buffers", "images"):
        for item in _list(doc.get(kind)):
            uri = item.get("uri") if isinstance(item, dict) else None
            if isinstance(uri, str) and not uri.startswith("data:"):
                inside(path, unquote(uri), "glTF " + kind[:-1])
    accessors = _list(doc.get("accessors"))
    uses: dict[int, int] = {}
    for node in _list(doc.get("nodes")):
        if isinstance(node, dict) and isinstance(node.get("mesh"), int):
            uses[node["mesh"]] = uses.get(node["mesh"], 0) + 1
    total = 0
    for m, mesh in enumerate(_list(doc.get("meshes"))):
        for prim in _list(mesh.get("primitives") if isinstance(mesh, dict) else None):
            if not isinstance(prim, dict):
                continue
            ref = prim.get("indices", (prim.get("attributes") or {}).get("POSITION"))
            if isinstance(ref, int) and 0 <= ref < len(accessors) and isinstance(accessors[ref], dict):
                count = accessors[ref].get("count", 0)
                total += (int(count) if isinstance(count, int) else 0) // 3 * max(1, uses.get(m, 1))
    _limit(path, total)


def _list(value) -> list:
    return value if isinstance(value, list) else []


def inside(scene_file: Path, ref: str, what: str) -> Path:
    """The file ``ref`` names relative to ``scene_file``'s folder; SceneError if it lies outside it."""
    folder = scene_file.resolve().parent
    target = (folder / ref).resolve()
    if os.path.isabs(ref) or not target.is_relative_to(folder):
        raise SceneError(f"{scene_file}: {what} path {ref!r} leaves the scene's folder {folder}; keep textures "
                         "and data files beside the scene file (relative paths inside its folder)")
    return target


# ---- STL, PLY, OFF, OBJ -------------------------------------------------------------------------

def _stl(path: Path, head: bytes, size: int) -> None:
    if head[:5].lower() == b"solid" and b"facet" in head:
        _limit(path, _count_lines(path, rb"^\s*facet\b"))
        return
    if size < 84:
        raise _not_format(path, "STL", head)
    (n,) = struct.unpack_from("<I", head, 80)
    if size < 84 + 50 * n:
        if 84 + 50 * n > 100 * size:  # a count no cut-short copy of this file could have: another format
            raise _not_format(path, "STL", head)
        raise SceneError(f"{path} is truncated: its header counts {n:,} triangles ({84 + 50 * n:,} bytes), "
                         f"the file has {size:,} bytes; export it again")
    _limit(path, n)


def _ply(path: Path, head: bytes, size: int) -> None:
    if not head.startswith(b"ply"):
        raise _not_format(path, "PLY", head)
    end = head.find(b"end_header")
    if end < 0:
        raise SceneError(f"{path}: its PLY header never ends (no 'end_header' in the first 4 kB); export it again")
    header = head[:end].decode("latin-1")
    faces = re.search(r"^element\s+face\s+(\d+)", header, re.M)
    verts = re.search(r"^element\s+vertex\s+(\d+)", header, re.M)
    if faces:
        _limit(path, int(faces.group(1)))
    elif verts and int(verts.group(1)) > MAX_POINTS:
        raise _too_many(path, int(verts.group(1)), "points")


def _off(path: Path, head: bytes, size: int) -> None:
    lines = [x for x in head.decode("latin-1").splitlines() if x.strip() and not x.lstrip().startswith("#")]
    if not lines or not lines[0].strip().upper().endswith("OFF"):
        raise _not_format(path, "OFF", head)
    counts = (lines[0].split()[1:] or (lines[1].split() if len(lines) > 1 else []))[:2]
    if len(counts) == 2 and all(c.isdigit() for c in counts):
        _limit(path, int(counts[1]))


def _obj(path: Path, head: bytes, size: int) -> None:
    if b"\0" in head or (_count_lines(path, rb"^\s*v\s", stop=1) == 0):
        raise _not_format(path, "OBJ (text)", head)
    _limit(path, _count_lines(path, rb"^\s*f\s"))
    text = path.read_bytes() if size < 50_000_000 else head
    for m in re.finditer(rb"^\s*mtllib\s+(.+?)\s*$", text, re.M):
        mtl = inside(path, m.group(1).decode("utf-8", "replace"), "OBJ material library")
        if mtl.is_file():
            for t in re.finditer(rb"^\s*(?:map_\w+|bump|disp|decal|norm)\s+(?:-\S+\s+\S+\s+)*(\S.*?)\s*$",
                                 mtl.read_bytes(), re.M):
                inside(path, t.group(1).decode("utf-8", "replace"), "texture (in the .mtl)")


def _count_lines(path: Path, pattern: bytes, stop: int | None = None) -> int:
    """Lines of ``path`` that match ``pattern`` (streamed: a large file is never held in memory),
    counting up to about ``stop`` (default: just past the triangle limit)."""
    stop = max_triangles() if stop is None else stop
    rx = re.compile(pattern, re.M)
    n, tail = 0, b""
    with path.open("rb") as f:
        while chunk := f.read(_CHUNK):
            block = tail + chunk
            cut = block.rfind(b"\n") + 1
            n += len(rx.findall(block[:cut]))
            tail = block[cut:]
            if n >= stop:
                break
    return n + len(rx.findall(tail))


# ---- point clouds -------------------------------------------------------------------------------

def _npy(path: Path, head: bytes, size: int) -> None:
    if not head.startswith(b"\x93NUMPY"):
        raise _not_format(path, "NPY (numpy array)", head)
    try:
        with path.open("rb") as f:
            version = np.lib.format.read_magic(f)
            read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                    else np.lib.format.read_array_header_2_0)
            shape, _, dtype = read(f)  # the header only, no data
    except (ValueError, OSError) as e:
        raise SceneError(f"{path}: damaged NPY header ({e}); save it again with numpy.save") from None
    if dtype.hasobject:
        raise SceneError(f"{path} holds Python objects; a point cloud is a numeric (N, 3) or (N, 6) array "
                         "(vlmplan never unpickles files)")
    if shape and shape[0] > MAX_POINTS:
        raise _too_many(path, int(shape[0]), "points")


def _xyz(path: Path, head: bytes, size: int) -> None:
    if b"\0" in head:
        raise _not_format(path, "XYZ (text) point cloud", head)
    if size > 60 * MAX_POINTS:
        raise _too_many(path, size // 30, "points (about)")
