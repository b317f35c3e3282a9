"""Convert the KIT FZK-Haus IFC model (Debian package ``assimp-testmodels``) to data/fzk_haus.glb.

Run from the repository root::

    apt-get install -y assimp-testmodels
    .venv/bin/python data/sources/convert_fzk_haus.py [--ifc PATH] [--out data/fzk_haus.glb]

What it does (deterministic; see data/README.md):

* triangulates every IFC product with ifcopenshell's geometry iterator in world coordinates
  (the IFC is already z-up, metres, +y = project north), one part per IFC element;
* skips IfcOpeningElement / IfcVirtualElement / IfcAnnotation, and IfcSpace volumes (rooms are
  air: their geometry would block the interior);
* names objects in English: doors ("front door" for Haustuer, ...), windows "window 1".."window 11"
  (aliases by room and side, e.g. "kitchen south window", and the IFC name), "roof" (the two roof
  slabs plus rafters, purlins and ridge beam), "stair", "exterior walls" (alias "house"),
  "interior walls"; slabs, site, beams, furniture and railings stay unlabelled;
* rooms (IfcSpace LongName, translated, German kept as alias) become sidecar ``bounds`` objects,
  listed last. So that each room owns faces whose box is the room, a floor covering (and a ceiling
  lining) 2-3 cm inside each space is added; furniture inside a room also becomes part of it;
* colours: each face takes the SurfaceColour of its IFC surface style (glass, which the IFC
  gives as pale green at 88 % transparency, is drawn as a dark blue-grey: the renderer is opaque
  and a window shows the dark interior);
* adds a 40 x 40 m lawn (unlabelled) 3 cm below the site surface;
* doors and windows get ``front`` = their outward normal (interior doors: towards the hallway).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import subprocess
import sys
from pathlib import Path

import numpy as np
import trimesh

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_IFC = Path("/usr/share/assimp/models/IFC/AC14-FZK-Haus.ifc")

SKIP_TYPES = {"IfcOpeningElement", "IfcVirtualElement", "IfcAnnotation", "IfcSpace"}

# IfcSpace LongName -> (object name, aliases)
ROOMS = {
    "Küche": ("kitchen", ["küche", "kueche"]),
    "Wohnen": ("living room", ["wohnen", "wohnzimmer", "lounge"]),
    "Flur": ("hallway", ["flur", "corridor", "hall"]),
    "Buero": ("office", ["buero", "büro", "study"]),
    "Bad": ("bathroom", ["bad"]),
    "Schlafzimmer": ("bedroom", ["schlafzimmer"]),
    "Galerie": ("gallery", ["galerie", "attic", "upper floor"]),
}
# IfcDoor Name -> (object name, extra aliases)
DOORS = {
    "Haustuer": ("front door", ["haustür", "main door", "entrance door"]),
    "Terrassentuer": ("terrace door", ["terrassentür", "patio door"]),
    "Innentuer-1": ("bedroom door", ["interior door 1"]),
    "Innentuer-2": ("bathroom door", ["interior door 2"]),
    "Innentuer-3": ("office door", ["interior door 3"]),
}
GLASS_RGB = (62, 82, 100)  # IFC 'Glas' is (148, 192, 172) at 88 % transparency; opaque renderer
GRASS_RGB = (92, 138, 58)
FLOOR_RGB = {"kitchen": (200, 196, 186), "bathroom": (205, 210, 212), "hallway": (160, 120, 82),
             "living room": (168, 124, 80), "office": (168, 124, 80), "bedroom": (168, 124, 80),
             "gallery": (176, 134, 90)}
CEILING_RGB = (236, 234, 228)
SIDES = {(0, -1): "west", (0, 1): "east", (1, -1): "south", (1, 1): "north"}


def iterate_ifc(path: Path):
    """Yield (element, vertices (V,3), faces (F,3), face rgb (F,3) uint8, material names)."""
    import ifcopenshell
    import ifcopenshell.geom

    f = ifcopenshell.open(str(path))
    settings = ifcopenshell.geom.settings()
    settings.set(settings.USE_WORLD_COORDS, True)
    it = ifcopenshell.geom.iterator(settings, f, multiprocessing.cpu_count())
    if not it.initialize():
        raise SystemExit(f"ifcopenshell could not iterate {path}")
    out = []
    while True:
        shape = it.get()
        el = f.by_id(shape.id)
        g = shape.geometry
        v = np.asarray(g.verts, float).reshape(-1, 3)
        fa = np.asarray(g.faces, np.int64).reshape(-1, 3)
        mids = np.asarray(g.material_ids, np.int64)
        mats = list(g.materials)
        cols = []
        for m in mats:
            if "Glas" in _style_name(f, m.name) or (m.transparency == m.transparency and m.transparency > 0.5
                                                     and m.name != "IfcSpace"):
                cols.append(GLASS_RGB)
            else:
                cols.append(_surface_colour(f, m.name, m.diffuse.components))
        cols = np.asarray(cols or [(180, 180, 180)], np.uint8)
        rgb = cols[np.clip(mids, 0, len(cols) - 1)] if len(mids) == len(fa) else np.broadcast_to(cols[0], fa.shape)
        out.append((el, v, fa, np.ascontiguousarray(rgb), [m.name for m in mats]))
        if not it.next():
            break
    out.sort(key=lambda t: (t[0].is_a(), t[0].Name or "", t[0].GlobalId))  # deterministic order
    return f, out


def _surface_colour(f, mat_name: str, fallback) -> tuple[int, int, int]:
    """The SurfaceColour of the IfcSurfaceStyleRendering behind ``mat_name``, as 0-255 RGB.

    (ifcopenshell's ``diffuse`` is SurfaceColour times the style's DiffuseColour factor, which
    makes the white wall paint 81 % grey; the base colour is what a viewer shows.)
    """
    try:
        c = f.by_id(int(mat_name.rsplit("-", 1)[1])).SurfaceColour
        return tuple(int(round(255 * x)) for x in (c.Red, c.Green, c.Blue))
    except (IndexError, ValueError, RuntimeError, AttributeError):
        return tuple(int(round(255 * x)) for x in fallback)


def _style_name(f, mat_name: str) -> str:
    """'IfcSurfaceStyleRendering-7914' -> the name of the IfcSurfaceStyle using it ('Glas')."""
    try:
        rid = int(mat_name.rsplit("-", 1)[1])
    except (IndexError, ValueError):
        return ""
    for inv in f.get_inverse(f.by_id(rid)):
        if inv.is_a("IfcSurfaceStyle") and inv.Name:
            return inv.Name
    return ""


def unshare_by_colour(v: np.ndarray, fa: np.ndarray, rgb: np.ndarray) -> trimesh.Trimesh:
    """Give faces of different colours their own vertices.

    save_scene writes colours as glTF vertex colours; a vertex shared by faces of two colours
    would blend them on reload. Single-colour elements are left as they are (stay watertight).
    """
    code = rgb.astype(np.int64) @ np.array([65536, 256, 1])
    if len(np.unique(code)) == 1:
        return trimesh.Trimesh(v, fa, process=False)
    key = np.column_stack([fa.ravel(), np.repeat(code, 3)])
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    return trimesh.Trimesh(v[uniq[:, 0]], inv.reshape(-1, 3), process=False)


def quad(x0, x1, y0, y1, z) -> trimesh.Trimesh:
    """A horizontal rectangle (2 triangles, both windings so it shows from above and below)."""
    v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], float)
    return trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False)


def slope(x0, x1, y_eave, z_eave, y_ridge, z_ridge) -> trimesh.Trimesh:
    v = np.array([[x0, y_eave, z_eave], [x1, y_eave, z_eave], [x1, y_ridge, z_ridge], [x0, y_ridge, z_ridge]])
    return trimesh.Trimesh(v, [[0, 1, 2], [0, 2, 3]], process=False)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ifc", type=Path, default=DEFAULT_IFC)
    ap.add_argument("--out", type=Path, default=ROOT / "data" / "fzk_haus.glb")
    args = ap.parse_args(argv)
    if not args.ifc.exists():
        found = subprocess.run("dpkg -L assimp-testmodels 2>/dev/null | grep -i 'FZK-Haus.ifc$'",
                               shell=True, capture_output=True, text=True).stdout.split()
        if not found:
            raise SystemExit(f"{args.ifc} not found: apt-get install -y assimp-testmodels")
        args.ifc = Path(found[0])

    sys.path.insert(0, str(ROOT))
    from vlmplan.scenes import SceneBuilder, load_scene, save_scene

    f, elements = iterate_ifc(args.ifc)
    spaces = {}
    for el, v, fa, rgb, _ in elements:
        if el.is_a("IfcSpace"):
            spaces[el.LongName] = np.stack([v.min(0), v.max(0)])
    house = np.stack([v.min(0) for el, v, *_ in elements if el.is_a("IfcWallStandardCase")]).min(0), \
        np.stack([v.max(0) for el, v, *_ in elements if el.is_a("IfcWallStandardCase")]).max(0)
    house_c = (house[0] + house[1]) / 2
    hall = spaces["Flur"]

    b = SceneBuilder("fzk_haus")
    annotations: dict[str, dict] = {}
    window_no = 0
    windows = sorted([e for e in elements if e[0].is_a("IfcWindow")],
                     key=lambda e: (not e[0].Name.startswith("EG"), int(e[0].Name.rsplit("-", 1)[1])))
    others = [e for e in elements if not e[0].is_a("IfcWindow")]
    for el, v, fa, rgb, _ in others + windows:
        t = el.is_a()
        if t in SKIP_TYPES or len(fa) == 0:
            continue
        lo, hi = v.min(0), v.max(0)
        centre = (lo + hi) / 2
        mesh = unshare_by_colour(v, fa, rgb)
        obj, front, aliases = None, None, []
        if t in ("IfcDoor", "IfcWindow"):
            axis = int(np.argmin((hi - lo)[:2]))  # thin horizontal axis = wall normal
            n = np.zeros(3)
            if t == "IfcDoor" and el.Name.startswith("Innentuer"):
                n[axis] = np.sign((hall[0] + hall[1])[axis] / 2 - centre[axis])  # towards the hallway
            else:
                n[axis] = np.sign(centre[axis] - house_c[axis])  # outward
            front = n.tolist()
            side = SIDES[(axis, int(n[axis]))]
            if t == "IfcDoor":
                obj, extra = DOORS[el.Name]
                aliases = [el.Name.lower(), *extra]
            else:
                window_no += 1
                obj = f"window {window_no}"
                room = _room_of(centre, spaces)
                rname = ROOMS[room][0]
                aliases = [el.Name.lower(), f"{rname} {side} window", f"{side} {rname} window"]
                if el.Name.startswith("OG"):
                    aliases += [f"{side} gable window", f"{side} attic window"]
                annotations.setdefault("_windows", []).append((obj, room, side))
        elif t == "IfcSlab" and el.Name.startswith("Dach") or (t == "IfcBeam" and el.Name.split("-")[0]
                                                                in ("Sparren", "Pfette", "First")):
            obj, aliases = "roof", ["dach", "roof slopes", "gable roof"]
        elif t == "IfcStair":
            obj, aliases = "stair", ["stairs", "staircase", "spiral staircase", el.Name.lower()]
        elif t == "IfcWallStandardCase" and "-Ext-" in el.Name:
            obj, aliases = "exterior walls", ["facade", "outer walls", "walls", "house", "building"]
        elif t == "IfcWallStandardCase":  # labelled so their big triangles don't leak into rooms
            obj, aliases = "interior walls", ["partition walls", "inner walls"]
        b.add(mesh, color=rgb, object=obj)
        if obj and obj not in annotations:
            annotations[obj] = {"aliases": aliases, "front": front}

    # rooms: floor covering + ceiling lining just inside each space (unlabelled here; the sidecar
    # bounds below turn them, and the furniture inside, into the room objects)
    opening = [e for e in elements if e[0].is_a("IfcSlab") and e[0].Name == "Slab-033"][0][1]
    for long_name, (lo, hi) in spaces.items():
        name = ROOMS[long_name][0]
        x0, y0, x1, y1 = lo[0] + 0.02, lo[1] + 0.02, hi[0] - 0.02, hi[1] - 0.02
        if name == "gallery":  # L-shaped floor around the double-height part of the living room
            ox0, oy1 = 7.44, 4.01
            b.add(quad(x0, x1, oy1 + 0.02, y1, lo[2] + 0.02), color=FLOOR_RGB[name])
            b.add(quad(x0, ox0 - 0.02, y0, oy1 + 0.02, lo[2] + 0.02), color=FLOOR_RGB[name])
            # sloped lining 3 cm under the roof, from the knee walls (z 3.37) to the ridge (y 5)
            ridge_y, ridge_z, knee_z = 5.0, hi[2] - 0.03, 3.37 - 0.03
            b.add(slope(x0, x1, y0, knee_z, ridge_y, ridge_z), color=CEILING_RGB)
            b.add(slope(x0, x1, y1, knee_z, ridge_y, ridge_z), color=CEILING_RGB)
            continue
        b.add(quad(x0, x1, y0, y1, lo[2] + 0.02), color=FLOOR_RGB[name])
        if name == "living room":  # ceiling only where slab 033 closes it (its east part is open)
            ox0 = float(opening[:, 0][np.isclose(opening[:, 1], 4.01)].min())
            b.add(quad(x0, ox0 - 0.02, y0, y1, hi[2] - 0.02), color=CEILING_RGB)
        else:
            b.add(quad(x0, x1, y0, y1, hi[2] - 0.02), color=CEILING_RGB)

    # lawn: 40 x 40 m centred on the house, 3 cm below the site surface (z = 0)
    cx, cy = house_c[0], house_c[1]
    b.add(quad(cx - 20, cx + 20, cy - 20, cy + 20, -0.03), color=GRASS_RGB)

    wins = annotations.pop("_windows")
    for obj, ann in annotations.items():
        b.annotate(obj, aliases=ann["aliases"], front=ann["front"])
    scene = b.build(
        requests=(
            "first look at the front door from the front, then fly over the roof",
            "fly around the house and look at the terrace door from the front",
            "look at the kitchen west window from the front, then at the office west window from the front, then fly over the roof",
        ),
        flight_bounds=np.array([[house[0][0] - 10, house[0][1] - 10, 0.5], [house[1][0] + 10, house[1][1] + 10, 15.0]]),
        description="KIT FZK-Haus (IFC demo house, 12 x 10 m, two storeys, gable roof) on a lawn: "
                    "named doors, 11 windows, roof, stair and rooms",
        source=f"converted from {args.ifc}",
    )
    out = save_scene(scene, args.out)

    # sidecar: rooms as bounds objects, LAST (earlier keys win faces)
    side_path = out.with_name(out.stem + ".scene.json")
    side = json.loads(side_path.read_text())
    for long_name, (lo, hi) in spaces.items():
        name, aliases = ROOMS[long_name]
        side["objects"][name] = {"aliases": aliases,
                                 "bounds": [np.round(lo + 0.01, 3).tolist(), np.round(hi - 0.01, 3).tolist()]}
    side_path.write_text(json.dumps(side, indent=2, ensure_ascii=False) + "\n")

    # check what the loader makes of it
    s = load_scene(out)
    for long_name, (lo, hi) in spaces.items():
        o = s.object(ROOMS[long_name][0])
        assert np.all(o.bounds[0] >= lo - 0.3) and np.all(o.bounds[1] <= hi + 0.3), (o.name, o.bounds, lo, hi)
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB) and {side_path.name}: {s.n_faces:,} triangles")
    for o in s.objects:
        fr = "" if o.front is None else f" front={np.round(o.front, 2).tolist()}"
        print(f"  {o.name:16s} {len(o.face_ids):6d} faces  bounds={np.round(o.bounds, 2).tolist()}{fr}  "
              f"aliases={list(o.aliases)}")
    return 0


def _room_of(p: np.ndarray, spaces: dict) -> str:
    """The space whose box, grown by 0.35 m (a wall), contains point p; nearest otherwise."""
    best, dist = None, np.inf
    for name, (lo, hi) in spaces.items():
        d = np.linalg.norm(np.maximum(0, np.maximum(lo - 0.35 - p, p - hi - 0.35)))
        if d < dist:
            best, dist = name, d
    return best


if __name__ == "__main__":
    raise SystemExit(main())
