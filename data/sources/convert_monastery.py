"""Convert pybullet_data's ``samurai_monastry.obj`` (zlib licence) to data/monastery.glb.

Run from the repository root::

    .venv/bin/python data/sources/convert_monastery.py [--obj PATH] [--out data/monastery.glb]

The OBJ (pybullet 3.2.7) is one object with 81 material groups, all the same grey, y-up, in
metres (124 x 30 x 121). What this script does (deterministic; see data/README.md):

* rotates to z-up the way pybullet's ``samurai.urdf`` does (x, y, z) -> (x, -z, y), and lowers it
  by 1.7 m so that the courtyard / surrounding ground is z = 0 (the sunken central court stays
  below, at -1.7);
* splits each material group into connected pieces and assigns every piece to an object from its
  material name (the modeller's names: ``pagodas:``, ``MainEntrance:``, ``MainTemple``,
  ``SideTemple``, ``Out_Temple``, ``Arena_02:`` ...) and its position (which pagoda, which side of
  the enclosure wall); corner shrines, lanterns, the sunken court, floors and banner poles stay
  unlabelled scenery;
* paints faces by what they are (roof tiles dark grey-blue, timber red-brown or vermilion, stone
  plinths and walls' base light grey, plastered walls off-white, floors and gravel beige, paper
  lanterns red), decided per face from its normal and height above the object's base;
* adds an unlabelled ground plane (earth-green, 180 x 180 m) at z = -0.02 with a hole over the
  sunken court, and a stone plinth under each pagoda (their lowest floor is 1.05 m above the
  ground in the OBJ, with nothing under it);
* annotates fronts: the gate, torii and walls face outwards (east / away from the courtyard), the
  main temple and the two halls face the courtyard, the outer temples the side of their open
  colonnade and paved apron (seen in renders).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[2]
Z_SHIFT = -1.7  # courtyard level of the OBJ -> z = 0
UP_Y_TO_Z = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])

# object -> (aliases, front); the order here is the order in the sidecar
OBJECTS = {
    "main gate": (["gate", "main entrance", "gatehouse", "east gate", "entrance gate"], (1, 0, 0)),
    "torii": (["torii gate", "inner gate", "red gate"], (1, 0, 0)),
    "main temple": (["main hall", "temple hall", "west temple", "main temple hall"], (1, 0, 0)),
    "north hall": (["north temple", "north side temple", "northern hall"], (0, -1, 0)),
    "south hall": (["south temple", "south side temple", "southern hall"], (0, 1, 0)),
    "northeast pagoda": (["north-east pagoda", "ne pagoda"], None),
    "northwest pagoda": (["north-west pagoda", "nw pagoda"], None),
    "southeast pagoda": (["south-east pagoda", "se pagoda"], None),
    "southwest pagoda": (["south-west pagoda", "sw pagoda"], None),
    "northeast temple": (["north-east temple", "ne temple", "outer temple northeast"], (0, 1, 0)),
    "southeast temple": (["south-east temple", "se temple", "outer temple southeast"], (1, 0, 0)),
    "southwest temple": (["south-west temple", "sw temple", "outer temple southwest"], (0, 1, 0)),
    "north wall": (["north outer wall", "northern wall"], (0, 1, 0)),
    "south wall": (["south outer wall", "southern wall"], (0, -1, 0)),
    "west wall": (["west outer wall", "western wall"], (-1, 0, 0)),
    "east wall": (["east outer wall", "eastern wall"], (1, 0, 0)),
}
# pagoda centres (world x, y) found by clustering the 'pagodas:' group
PAGODAS = {"northeast pagoda": (37.6, 29.0), "northwest pagoda": (-30.9, 45.9),
           "southeast pagoda": (30.0, -50.0), "southwest pagoda": (-48.5, -29.4)}
# outer enclosure wall: ring between these rectangles (x0, x1, y0, y1), plus the gate annex
WALL_OUTER = (-38.5, 31.5, -38.5, 38.5)
WALL_INNER = (-33.3, 26.2, -33.3, 33.3)
ANNEX = (26.2, 50.0, -13.2, 13.2)  # walls around the gate forecourt (part of the east wall)
ANNEX_INNER = (26.2, 45.3, -8.5, 8.5)

# colours
ROOF = np.array([66, 74, 92])
EAVE = np.array([84, 52, 40])  # undersides of roofs: dark timber
STONE = np.array([172, 168, 160])
PLASTER = np.array([226, 220, 204])
FLOOR = np.array([150, 128, 100])
GRAVEL = np.array([196, 186, 160])
LANTERN = np.array([196, 46, 34])
STONE_LANTERN = np.array([140, 140, 134])
GROUND = np.array([104, 124, 78])
TIMBER = {"pagoda": np.array([168, 58, 36]), "main gate": np.array([172, 60, 38]),
          "main temple": np.array([138, 62, 42]), "hall": np.array([128, 74, 50]),
          "temple": np.array([122, 80, 56]), "shrine": np.array([132, 70, 48])}


def _in(c, r):
    return (c[..., 0] >= r[0]) & (c[..., 0] <= r[1]) & (c[..., 1] >= r[2]) & (c[..., 1] <= r[3])


def assign(material: str, c: np.ndarray) -> str | None:
    """Object of a connected piece with material ``material`` and world centroid ``c`` (x, y, z)."""
    m = material
    if m.startswith("pagodas:"):
        return min(PAGODAS, key=lambda k: np.hypot(c[0] - PAGODAS[k][0], c[1] - PAGODAS[k][1]))
    if m.startswith("MainEntrance:"):  # the gatehouse, and a torii 11 m in front of it
        return "torii" if c[0] < 35 else "main gate"
    if m.startswith("MainTemple"):
        return "main temple"
    if m.startswith(("SideTemple:", "SideTemple04:")):
        return "north hall"
    if m.startswith("SideTemple03:"):
        return "south hall"
    if m.startswith("Out_Temple1:"):
        return "southeast temple"
    if m.startswith("Out_Temple:"):
        return "northeast temple"
    if ":" not in m and c[0] < -29 and c[1] < -36:  # the unnamed blinn*SG groups out to the SW
        return "southwest temple"
    if m.startswith("Arena_02:") and c[2] > 1.0:  # enclosure wall pieces (not the floors)
        ring = _in(c, WALL_OUTER) & ~_in(c, WALL_INNER)
        annex = _in(c, ANNEX) & ~_in(c, ANNEX_INNER) & (c[0] > WALL_INNER[1])
        if annex:
            return "east wall"
        if ring:
            d = {"west wall": abs(c[0] - WALL_OUTER[0]), "east wall": abs(c[0] - WALL_OUTER[1]),
                 "south wall": abs(c[1] - WALL_OUTER[2]), "north wall": abs(c[1] - WALL_OUTER[3])}
            return min(d, key=d.get)
    return None


def paint(obj: str | None, material: str, tri: np.ndarray, normals: np.ndarray, base: float) -> np.ndarray:
    """(F, 3) colours for faces ``tri`` (F, 3, 3) of one object (or scenery material)."""
    nz = normals[:, 2]
    h = tri[:, :, 2].mean(1) - base
    rgb = np.empty((len(tri), 3))
    if material.startswith("PaperLanterns"):
        rgb[:] = LANTERN
        rgb[np.abs(nz) > 0.9] = EAVE  # the caps
        return rgb
    if material.startswith("StoneLanterns"):
        rgb[:] = STONE_LANTERN
        return rgb
    if obj is not None and obj.endswith("wall"):
        rgb[:] = PLASTER
        rgb[h < 1.3] = STONE
        rgb[(nz > 0.3) & (h > 4.0)] = ROOF
        rgb[(nz < -0.3) & (h > 4.0)] = EAVE
        return rgb
    if obj is None and material.startswith("Arena_02:") or "floor" in material.lower() or \
            material.startswith("Floor_04:"):
        rgb[:] = GRAVEL if obj is None else FLOOR
        rgb[np.abs(nz) < 0.5] = STONE
        return rgb
    kind = ("pagoda" if obj and obj.endswith("pagoda") else "main gate" if obj in ("main gate", "torii") else
            "main temple" if obj == "main temple" else "hall" if obj and obj.endswith("hall") else
            "temple" if obj else "shrine")
    rgb[:] = TIMBER[kind]
    rgb[(nz > 0.9) & (h < 1.6)] = FLOOR
    rgb[(np.abs(nz) <= 0.9) & (h < 1.2)] = STONE
    rgb[(nz > 0.3) & (h >= 1.6)] = ROOF
    rgb[(nz < -0.3) & (h >= 1.6)] = EAVE
    return rgb


def ground_with_hole(outer, hole, z) -> trimesh.Trimesh:
    """A horizontal square ``outer`` (x0, x1, y0, y1) minus the rectangle ``hole``, as 8 triangles."""
    X0, X1, Y0, Y1 = outer
    x0, x1, y0, y1 = hole
    rects = [(X0, x0, Y0, Y1), (x1, X1, Y0, Y1), (x0, x1, Y0, y0), (x0, x1, y1, Y1)]
    v, f = [], []
    for a, b, c, d in rects:
        k = len(v)
        v += [[a, c, z], [b, c, z], [b, d, z], [a, d, z]]
        f += [[k, k + 1, k + 2], [k, k + 2, k + 3]]
    return trimesh.Trimesh(np.array(v, float), np.array(f), process=False)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--obj", type=Path, default=None, help="default: pybullet_data's samurai_monastry.obj")
    ap.add_argument("--out", type=Path, default=ROOT / "data" / "monastery.glb")
    args = ap.parse_args(argv)
    if args.obj is None:
        import pybullet_data

        args.obj = Path(pybullet_data.getDataPath()) / "samurai_monastry.obj"

    sys.path.insert(0, str(ROOT))
    from vlmplan.scenes import SceneBuilder, load_scene, save_scene

    sc = trimesh.load(args.obj, force="scene", split_object=True, group_material=False)
    groups = sorted(sc.geometry.items(), key=lambda kv: kv[1].visual.material.name)
    pieces = []  # (object, material, vertices, faces)
    for _, g in groups:
        material = g.visual.material.name
        v = np.asarray(g.vertices, float) @ UP_Y_TO_Z.T
        v[:, 2] += Z_SHIFT
        faces = np.asarray(g.faces)
        labels = trimesh.graph.connected_component_labels(g.face_adjacency, node_count=len(faces))
        by_obj: dict[str | None, list[np.ndarray]] = {}
        for i in range(labels.max() + 1):
            ids = np.flatnonzero(labels == i)
            c = v[faces[ids]].reshape(-1, 3).mean(0)
            c_obj = c - [0, 0, Z_SHIFT]  # the rules use OBJ heights
            by_obj.setdefault(assign(material, c_obj), []).append(ids)
        for obj, idl in by_obj.items():
            pieces.append((obj, material, v, faces[np.sort(np.concatenate(idl))]))

    base = {}
    for obj, _, v, f in pieces:
        if obj:
            base[obj] = min(base.get(obj, np.inf), float(v[f][:, :, 2].min()))
    b = SceneBuilder("monastery")
    for obj, material, v, f in pieces:
        tri = v[f]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        rgb = paint(obj, material, tri, n, base.get(obj, float(tri[:, :, 2].min()))).astype(np.uint8)
        # own vertices per colour (save_scene stores vertex colours)
        code = rgb.astype(np.int64) @ np.array([65536, 256, 1])
        key = np.column_stack([f.ravel(), np.repeat(code, 3)])
        uniq, inv = np.unique(key, axis=0, return_inverse=True)
        b.add(trimesh.Trimesh(v[uniq[:, 0]], inv.reshape(-1, 3), process=False), color=rgb, object=obj,
              solid=False)

    # plinths under the pagodas, from the ground to their lowest floor
    pag = {}
    for obj, _, v, f in pieces:
        if obj and obj.endswith("pagoda"):
            pts = v[f].reshape(-1, 3)
            low = pts[pts[:, 2] < pts[:, 2].min() + 0.05]
            pag.setdefault(obj, []).append(low)
    for obj, lows in pag.items():
        low = np.concatenate(lows)
        lo, hi = low.min(0), low.max(0)
        box = trimesh.creation.box(extents=(hi[0] - lo[0], hi[1] - lo[1], lo[2] + 0.02))
        box.apply_translation(((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] - 0.02) / 2))
        b.add(box, color=STONE, object=obj)

    # ground: 180 x 180 m, hole over the sunken court (x -13.9..13.9, y -12.8..12.8)
    b.add(ground_with_hole((-97.5, 82.5, -89.0, 91.0), (-13.9, 13.9, -12.8, 12.8), -0.02), color=GROUND)

    for obj, (aliases, front) in OBJECTS.items():
        b.annotate(obj, aliases=aliases, front=front)
    # objects in OBJECTS order
    order = {k: i for i, k in enumerate(OBJECTS)}
    b.parts.sort(key=lambda p: order.get(p.object, len(order)))
    scene = b.build(
        requests=(
            "first look at the main gate from the front, then fly over the main temple",
            "fly around the northeast pagoda, then inspect the north wall from the front",
            "inspect the south hall from the front and then fly over the southwest temple",
        ),
        flight_bounds=np.array([[-80.0, -72.0, 0.5], [67.0, 74.0, 45.0]]),
        description="samurai monastery (pybullet_data): walled courtyard with a main temple, two halls, "
                    "a gate and a torii; four pagodas and three temples outside the walls",
        source=f"converted from {args.obj}",
    )
    out = save_scene(scene, args.out)
    s = load_scene(out)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB): {s.n_faces:,} triangles, "
          f"{int((s.face_object < 0).sum()):,} unlabelled")
    for o in s.objects:
        fr = "" if o.front is None else f" front={np.round(o.front, 2).tolist()}"
        print(f"  {o.name:18s} {len(o.face_ids):6d} faces  bounds={np.round(o.bounds, 1).tolist()}{fr}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
