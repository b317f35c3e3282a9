"""A built-in scene checked against a small committed reference, with stated tolerances.

Why not a hash of the arrays: the procedural builders compute vertices with numpy's sin, cos and
exp, whose SIMD kernels give other last bits on another CPU (AVX-512 or not) or numpy version, and
colours and textures are floats cast to uint8; one last bit changes a sha256 although the scene is
the same to 1e-15 m. Quantising before hashing does not help: a value near a rounding boundary
still flips. So each array is compared with the tolerance its construction allows:

* **exact**: the integer arrays (faces, face_object, face_part, face_texture, part_solid), the
  counts, shapes and names. They are exact by construction: built by index arithmetic, or
  derived from floats only through comparisons far from their thresholds (a face is dropped when
  its area is below 1e-12 of the scene's size squared, a real face is orders above; the parts
  merge vertices closer than 1e-9 of the size, twins are 1e-15 apart, distinct vertices
  millimetres).
* **1e-6 of the scene's diagonal** (``FLOAT_RTOL``): vertices (every k-th row, at most
  ``ROWS``, plus each axis's min, max and mean), object boxes and fronts, flight bounds, home,
  texture coordinates (every k-th face): a million times what another CPU changes, a thousandth
  of what a real change of geometry moves.
* **one level of 255** (``COLOUR_ATOL``): face colours (every k-th face and each channel's mean),
  textures as the means of an 8 x 8 grid of blocks: a float on a .5 boundary may round either way.

``python tests/scene_reference.py [NAME ...]`` rewrites the references (tests/data/scene_refs/),
after a deliberate change to a scene.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

REF_DIR = Path(__file__).parent / "data" / "scene_refs"
ROWS = 256
"""Rows of each per-vertex or per-face array kept in a reference (every k-th)."""
FLOAT_RTOL = 1e-6
"""Float arrays agree to this fraction of the scene's bounding-box diagonal (metres)."""
COLOUR_ATOL = 1.0
"""uint8 colours agree to one level."""
GRID = 8
"""Textures are compared as the means of a GRID x GRID grid of blocks."""


def _sha(a) -> str | None:
    return None if a is None else hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()


def _rows(a, n: int = ROWS):
    if a is None:
        return None
    a = np.asarray(a)
    step = max(1, len(a) // n)
    return a[::step][:n].astype(float).reshape(min(n, len(a[::step])), -1).tolist()


def _grid(tex: np.ndarray) -> list:
    h, w = tex.shape[:2]
    ys, xs = np.linspace(0, h, GRID + 1).astype(int), np.linspace(0, w, GRID + 1).astype(int)
    return [[tex[ys[i]:max(ys[i + 1], ys[i] + 1), xs[j]:max(xs[j + 1], xs[j] + 1)].reshape(-1, tex.shape[2])
             .mean(0).tolist() for j in range(GRID)] for i in range(GRID)]


def summarise(scene) -> dict:
    """The reference of ``scene``: what :func:`compare` checks."""
    v = np.asarray(scene.vertices, float)
    return {
        "name": scene.name,
        "exact": {
            "n_vertices": len(v), "n_faces": scene.n_faces,
            "objects": [[o.name, o.index, list(o.aliases), len(o.face_ids)] for o in scene.objects],
            "texture_shapes": [list(t.shape) for t in scene.textures],
            "faces": _sha(np.asarray(scene.faces, np.int64)),
            "face_object": _sha(np.asarray(scene.face_object, np.int32)),
            "face_part": _sha(None if scene.face_part is None else np.asarray(scene.face_part, np.int32)),
            "part_solid": None if scene.part_solid is None else np.asarray(scene.part_solid, bool).tolist(),
            "face_texture": _sha(None if scene.face_texture is None else np.asarray(scene.face_texture, np.int16)),
            "object_faces": [_sha(np.asarray(o.face_ids, np.int64)) for o in scene.objects],
            "text": [list(scene.requests), scene.medium, scene.water_level, scene.description,
                     Path(scene.source).name],
        },
        "float": {
            "vertices": _rows(v),
            "vertex_stats": [v.min(0).tolist(), v.max(0).tolist(), v.mean(0).tolist()],
            "object_bounds": [np.asarray(o.bounds, float).tolist() for o in scene.objects],
            "object_fronts": [None if o.front is None else np.asarray(o.front, float).tolist() for o in scene.objects],
            "flight_bounds": None if scene.flight_bounds is None else np.asarray(scene.flight_bounds, float).tolist(),
            "home": None if scene.home is None else np.asarray(scene.home, float).tolist(),
            "face_uv": _rows(scene.face_uv),
        },
        "colour": {
            "face_rgb": _rows(scene.face_rgb),
            "face_rgb_mean": np.asarray(scene.face_rgb, float).mean(0).tolist(),
            "textures": [_grid(np.asarray(t)) for t in scene.textures],
        },
    }


def _differs(a, b, atol: float) -> str | None:
    """Why the nested lists (None allowed) ``a`` and ``b`` differ beyond ``atol``, or None."""
    if a is None or b is None:
        return None if a is None and b is None else "one is missing"
    if isinstance(a, list) and any(x is None for x in a) or isinstance(b, list) and any(x is None for x in b):
        if len(a) != len(b):
            return f"{len(a)} entries against {len(b)}"
        return next((f"entry {i}: {w}" for i, (x, y) in enumerate(zip(a, b)) if (w := _differs(x, y, atol))), None)
    x, y = np.asarray(a, float), np.asarray(b, float)
    if x.shape != y.shape:
        return f"shape {x.shape} against {y.shape}"
    worst = float(np.max(np.abs(x - y))) if x.size else 0.0
    return None if worst <= atol else f"differs by {worst:.3g} (tolerance {atol:.3g})"


def compare(scene, ref: dict) -> list[str]:
    """What in ``scene`` disagrees with the reference ``ref`` (empty: it agrees)."""
    now = summarise(scene)
    bad = [f"{k}: {now['exact'][k]!r:.80} against {ref['exact'].get(k)!r:.80}"
           for k in ref["exact"] if now["exact"][k] != ref["exact"][k]]
    atol = FLOAT_RTOL * float(np.linalg.norm(np.subtract(*ref["float"]["vertex_stats"][:2][::-1])))
    bad += [f"{k}: {w}" for k in ref["float"] if (w := _differs(now["float"][k], ref["float"][k], atol))]
    bad += [f"{k}: {w}" for k in ref["colour"] if (w := _differs(now["colour"][k], ref["colour"][k], COLOUR_ATOL))]
    return bad


def perturbed(scene, rel: float, seed: int = 0):
    """``scene`` with every vertex coordinate scaled by 1 +- ``rel`` (random sign per coordinate):
    more than another CPU's last bits change."""
    import dataclasses

    rng = np.random.default_rng(seed)
    return dataclasses.replace(scene, vertices=scene.vertices * (1 + rel * rng.choice([-1.0, 1.0],
                                                                                      size=scene.vertices.shape)))


def reference_path(name: str) -> Path:
    return REF_DIR / f"{name}.json"


def load_reference(name: str) -> dict:
    return json.loads(reference_path(name).read_text())


def write_reference(scene) -> Path:
    REF_DIR.mkdir(parents=True, exist_ok=True)
    p = reference_path(scene.name)
    p.write_text(json.dumps(summarise(scene), separators=(",", ":")) + "\n")
    return p


if __name__ == "__main__":
    from vlmplan import scenes

    for n in sys.argv[1:] or scenes.scene_names():
        print(write_reference(scenes.load_scene(n)))
