"""City block: four quarters around a crossroads, about 210 x 210 m and over 500,000 triangles of
real detail: a glass skyscraper with a curtain wall, a stone town hall with a clock tower, brick
and concrete apartment and office blocks with framed windows, balconies, shopfronts and rooftop
plant, a wooden water tank on a roof, a construction site with a concrete frame, scaffolding
and a tower crane, a plaza with a fountain, trees, street lamps, traffic lights and cars
(one of them red). The ground is at z = 0."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from ..scene import Scene
from . import _shapes as S
from . import _textures as T
from .builder import SceneBuilder

HALF = 105.0  # plots end here; the ground runs to 112
AVENUE = 8.0  # half width of the avenue along x (y = 0)
STREET = 7.0  # half width of the street along y (x = 0)
CURB = 0.15
YELLOW = (240, 190, 20)

REQUESTS = (
    "first check the water tank, then go around the crane, and finally look at the clock tower from the front",
    "fly over the red car, then inspect the skyscraper",
    "go around the clock tower, then fly over the fountain and check the construction site",
)


def build() -> Scene:
    b = SceneBuilder("city_block")
    rng = np.random.default_rng(51)
    _ground(b)
    _skyscraper(b, (22.0, 56.0, 22.0, 56.0), floors=25)
    _building(b, (66.0, 100.0, 20.0, 48.0), 10, 3.6, (200, 200, 195), rng, win=(2.2, 1.8), spacing=2.8,
              frame=(60, 60, 65), shop="-y")
    _building(b, (20.0, 60.0, 66.0, 100.0), 8, 3.0, (165, 80, 60), rng, balconies="-y")
    _building(b, (70.0, 100.0, 60.0, 100.0), 6, 3.1, (215, 195, 160), rng, shop="-x")
    _town_hall(b, (-72.0, -36.0, 18.0, 42.0))
    _clock_tower(b, (-29.0, 27.0))
    _building(b, (-100.0, -78.0, 18.0, 60.0), 9, 3.0, (150, 75, 55), rng, balconies="+x")
    _building(b, (-70.0, -20.0, 58.0, 100.0), 7, 3.1, (190, 170, 140), rng, shop="-y")
    _building(b, (-100.0, -78.0, 68.0, 100.0), 5, 3.2, (120, 125, 135), rng)
    tank_roof = _building(b, (-95.0, -62.0, -52.0, -18.0), 7, 3.0, (160, 70, 50), rng, shop="+y")
    _water_tank(b, (-80.0, -38.0, tank_roof))
    _fountain(b, (-34.0, -34.0))
    _building(b, (-100.0, -55.0, -100.0, -62.0), 8, 3.0, (175, 95, 70), rng, balconies="+y")
    _building(b, (-48.0, -15.0, -100.0, -62.0), 10, 3.0, (205, 205, 200), rng, win=(1.6, 1.6), frame=(40, 40, 45))
    _construction_site(b, (20.0, 58.0, -60.0, -22.0), rng)
    _crane(b, (66.0, -36.0))
    _building(b, (76.0, 100.0, -100.0, -20.0), 12, 3.5, (95, 110, 130), rng, win=(2.0, 2.2), spacing=2.5,
              frame=(200, 200, 205), shop="-x")
    _building(b, (18.0, 66.0, -100.0, -72.0), 6, 3.0, (185, 110, 80), rng, balconies="+y")
    _street_furniture(b, rng)
    _cars(b, rng)
    b.annotate("skyscraper", aliases=("glass tower", "office tower", "tall building", "glass skyscraper",
                                      "tallest building", "high-rise"), front=(0, -1, 0))
    b.annotate("clock tower", aliases=("clock", "tower clock", "clocktower", "old tower", "bell tower",
                                       "tower with the clock"), front=(0, -1, 0))
    b.annotate("water tank", aliases=("rooftop water tank", "wooden water tank", "tank", "water tower",
                                      "roof tank"))
    b.annotate("crane", aliases=("construction crane", "tower crane", "yellow crane"))
    b.annotate("red car", aliases=("red sedan", "red vehicle", "parked red car"), front=(-1, 0, 0))
    b.annotate("construction site", aliases=("building site", "unfinished building", "concrete frame",
                                             "scaffolding", "site"))
    b.annotate("fountain", aliases=("plaza fountain", "water fountain", "plaza", "square"))
    return b.build(
        requests=REQUESTS,
        flight_bounds=np.array([[-110.0, -110.0, 2.0], [110.0, 110.0, 140.0]]),
        description="large city block (>500k triangles) with towers, a water tank and a crane",
    )


# ---------------------------------------------------------------------------------------------
# ground


def _ground(b: SceneBuilder) -> None:
    G = HALF + 7.0
    ppm = 4
    n = int(2 * G * ppm)
    img = np.asarray(Image.fromarray(T.noisy(n, n, (72, 72, 75), 0.08, seed=52, cells=80)[::-1]))
    im = Image.fromarray(img.copy())
    d = ImageDraw.Draw(im)
    px = lambda v: int(round((v + G) * ppm))
    white, yellow = (235, 235, 235), (230, 190, 40)
    for t in range(0, n, 12 * ppm):  # dashed centre lines, stop lines, zebra crossings
        if abs(t / ppm - G) > STREET + 4:
            d.rectangle([t, px(0) - 1, t + 5 * ppm, px(0) + 1], fill=yellow)
        if abs(t / ppm - G) > AVENUE + 4:
            d.rectangle([px(0) - 1, t, px(0) + 1, t + 5 * ppm], fill=yellow)
    for k in range(-3, 4):
        for sgn in (-1, 1):
            d.rectangle([px(sgn * (STREET + 2.5)) - 6, px(k * 2.0) - 3, px(sgn * (STREET + 2.5)) + 6, px(k * 2.0) + 3],
                        fill=white)
            d.rectangle([px(k * 2.0) - 3, px(sgn * (AVENUE + 2.5)) - 6, px(k * 2.0) + 3, px(sgn * (AVENUE + 2.5)) + 6],
                        fill=white)
    m, uv = S.textured_box((2 * G, 2 * G, 0.3), (0.0, 0.0, -0.15))
    b.add(m, texture=T.as_texture(im), uv=uv, solid=True)
    # raised pavements / plots of the four quarters, with curbs
    pave = T.noisy(256, 256, (168, 165, 158), 0.1, seed=53)
    for sx in (-1, 1):
        for sy in (-1, 1):
            x0, x1 = sorted((sx * STREET, sx * (HALF + 3.0)))
            y0, y1 = sorted((sy * AVENUE, sy * (HALF + 3.0)))
            m, uv = S.textured_box((x1 - x0, y1 - y0, CURB), (0.5 * (x0 + x1), 0.5 * (y0 + y1), CURB / 2))
            b.add(m, texture=pave, uv=uv, solid=True)


# ---------------------------------------------------------------------------------------------
# buildings


def _facades(x0, x1, y0, y1):
    """(start corner, along, outward normal, length, side name) of the four facades, each
    running left to right as seen from outside."""
    return [((x0, y0), (1.0, 0.0), (0.0, -1.0), x1 - x0, "-y"), ((x1, y0), (0.0, 1.0), (1.0, 0.0), y1 - y0, "+x"),
            ((x1, y1), (-1.0, 0.0), (0.0, 1.0), x1 - x0, "+y"), ((x0, y1), (0.0, -1.0), (-1.0, 0.0), y1 - y0, "-x")]


def _pane_colors(n: int, rng, lit: float = 0.12) -> np.ndarray:
    base = np.array([55, 70, 90]) + rng.integers(-12, 13, (n, 1))
    warm = rng.random(n) < lit
    base[warm] = (235, 215, 150)
    return np.repeat(np.clip(base, 0, 255).astype(np.uint8), 12, axis=0)


def _building(b: SceneBuilder, rect, floors: int, floor_h: float, wall, rng, win=(1.3, 1.6), spacing=2.6,
              frame=(235, 235, 230), shop: str | None = None, balconies: str | None = None,
              name: str | None = None) -> float:
    """A rectangular block: walls, framed windows on every floor and facade, string courses, a
    cornice, a parapet and rooftop plant; optional ground-floor shopfronts and balconies on one
    side. Returns the roof height."""
    x0, x1, y0, y1 = rect
    H = floors * floor_h
    z0 = CURB
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    b.add(S.box((x1 - x0, y1 - y0, H), (cx, cy, z0 + H / 2)), color=wall, object=name, solid=True)
    darker = tuple(int(v * 0.8) for v in wall)
    # string course every floor, cornice, parapet
    bands = [S.box((x1 - x0 + 0.3, y1 - y0 + 0.3, 0.18), (cx, cy, z0 + k * floor_h)) for k in range(1, floors)]
    b.add(S.combine(bands), color=darker, object=name, solid=True)
    cornice = S.box((x1 - x0 + 0.8, y1 - y0 + 0.8, 0.5), (cx, cy, z0 + H + 0.05))
    roof = np.array([95, 95, 100]) + rng.integers(-12, 13)
    col = np.where((cornice.face_normals[:, 2] > 0.5)[:, None], roof, np.array(darker)).astype(np.uint8)
    b.add(cornice, color=col, object=name)
    par = [((x1 - x0, 0.3, 1.0), (cx, y0 + 0.15, z0 + H + 0.8)), ((x1 - x0, 0.3, 1.0), (cx, y1 - 0.15, z0 + H + 0.8)),
           ((0.3, y1 - y0 - 0.6, 1.0), (x0 + 0.15, cy, z0 + H + 0.8)), ((0.3, y1 - y0 - 0.6, 1.0), (x1 - 0.15, cy, z0 + H + 0.8))]
    b.add(S.combine([S.box(e, c) for e, c in par]), color=darker, object=name, solid=True)
    frames, panes = [], []
    balc = []
    for (sx, sy), a, nrm, length, side in _facades(x0, x1, y0, y1):
        n_cols = max(1, int((length - 3.0) // spacing) + 1)
        first = (length - (n_cols - 1) * spacing) / 2
        a3, n3 = np.array([a[0], a[1], 0.0]), np.array([nrm[0], nrm[1], 0.0])
        start_row = 1 if side == shop else 0
        origin = np.array([sx, sy, z0 + floor_h * (start_row + 0.55)]) + a3 * first
        fr, pa = S.window_grid(origin, a3, n3, n_cols, floors - start_row, (spacing, floor_h), win)
        frames.append(fr), panes.append(pa)
        if side == shop:
            _shopfront(b, np.array([sx, sy, z0]), a3, n3, length, floor_h, rng, name)
        if side == balconies:
            for r in range(1, floors):
                for c in range(0, n_cols, 2):
                    p = np.array([sx, sy, z0 + r * floor_h]) + a3 * (first + c * spacing) + n3 * 0.7
                    balc.append(p)
    fr, pa = S.combine(frames), S.combine(panes)
    b.add(fr, color=frame, object=name, solid=True)
    b.add(pa, color=_pane_colors(len(pa.faces) // 12, rng), object=name, solid=True)
    if balc:
        side = [f for f in _facades(x0, x1, y0, y1) if f[4] == balconies][0]
        a3, n3 = np.array([*side[1], 0.0]), np.array([*side[2], 0.0])
        yaw = float(np.arctan2(a3[1], a3[0]))
        P = np.array(balc)
        slabs = S.boxes(P + [0, 0, 0.08], (spacing * 0.9, 1.4, 0.16), yaw)
        front = S.boxes(P + n3 * 0.65 + [0, 0, 0.6], (spacing * 0.9, 0.06, 0.9), yaw)
        sides = S.combine([S.boxes(P + a3 * (s_ * spacing * 0.43) + [0, 0, 0.6], (0.06, 1.2, 0.9), yaw) for s_ in (-1, 1)])
        b.add(slabs, color=(200, 200, 195), object=name, solid=True)
        b.add(front, color=(60, 60, 60), object=name, solid=True)
        b.add(sides, color=(60, 60, 60), object=name, solid=True)
    _roof_plant(b, rect, z0 + H + 0.3, rng, name)
    return z0 + H + 0.3


def _shopfront(b, start, a3, n3, length, floor_h, rng, name) -> None:
    """Ground floor shop windows with mullions, doors and coloured awnings along one facade."""
    yaw = float(np.arctan2(a3[1], a3[0]))
    n = max(1, int((length - 2) // 6.0))
    w = (length - 2) / n
    colors = [(180, 30, 40), (30, 90, 160), (30, 130, 70), (220, 150, 30), (110, 50, 120)]
    glass, mull, awn = [], [], []
    for k in range(n):
        c = start + a3 * (1 + (k + 0.5) * w)
        glass.append(c + n3 * 0.05 + [0, 0, 1.5])
        for t in (-0.5, -0.17, 0.17, 0.5):
            mull.append(c + a3 * (t * (w - 0.4)) + n3 * 0.12 + [0, 0, 1.5])
        awn.append(c + n3 * 0.9 + [0, 0, floor_h - 0.35])
    b.add(S.boxes(np.array(glass), (w - 0.4, 0.1, 2.6), yaw), color=_pane_colors(n, rng, 0.5), object=name, solid=True)
    b.add(S.boxes(np.array(mull), (0.15, 0.14, 2.7), yaw), color=(50, 50, 55), object=name, solid=True)
    cols = np.repeat(np.array([colors[int(rng.integers(len(colors)))] for _ in range(n)], np.uint8), 12, axis=0)
    b.add(S.boxes(np.array(awn), (w - 0.6, 1.8, 0.12), yaw), color=cols, object=name, solid=True)


def _roof_plant(b, rect, z, rng, name) -> None:
    """Air-conditioning units with fans, a stair bulkhead and vent pipes on a flat roof."""
    x0, x1, y0, y1 = rect
    units, fans, pipes0, pipes1 = [], [], [], []
    nx, ny = int((x1 - x0 - 4) // 4.5), int((y1 - y0 - 4) // 3.0)  # a grid of 4.5 x 3 m cells, one unit each
    cells = rng.choice(nx * ny, size=min(nx * ny, int(rng.integers(3, 7))), replace=False)
    for cell in cells:
        x, y = x0 + 2 + 4.5 * (cell % nx + 0.5) - 0.75, y0 + 2 + 3.0 * (cell // nx + 0.5)
        units.append((x, y, z + 0.6))
        fans.append(S.cylinder(0.45, (x, y, z + 1.2), (x, y, z + 1.3), 16))
        pipes0.append((x + 1.5, y, z)), pipes1.append((x + 1.5, y, z + 1.8))
    b.add(S.boxes(np.array(units), (2.0, 1.5, 1.2)), color=(175, 178, 180), object=name, solid=True)
    b.add(S.combine(fans), color=(50, 50, 55), object=name, solid=True)
    b.add(S.cylinders(0.15, np.array(pipes0), np.array(pipes1), 10), color=(120, 120, 125), object=name, solid=True)
    bx, by = x0 + 0.3 * (x1 - x0), y0 + 0.7 * (y1 - y0)
    b.add(S.box((4.0, 3.0, 2.8), (bx, by, z + 1.4)), color=(150, 150, 150), object=name)


def _skyscraper(b: SceneBuilder, rect, floors: int, floor_h: float = 4.0) -> None:
    """Glass tower: a core, a curtain wall (glass panes, spandrels, full-height mullions), a lobby
    with an entrance canopy on the avenue side, a setback crown and an antenna spire."""
    x0, x1, y0, y1 = rect
    name = "skyscraper"
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    H = floors * floor_h
    z0 = CURB
    b.add(S.box((x1 - x0 - 0.4, y1 - y0 - 0.4, H), (cx, cy, z0 + H / 2)), color=(40, 55, 70), object=name)
    rng = np.random.default_rng(54)
    bay = 2.0
    panes, spand, mull = [], [], []
    for (sx, sy), a, nrm, length, side in _facades(x0, x1, y0, y1):
        a3, n3 = np.array([a[0], a[1], 0.0]), np.array([nrm[0], nrm[1], 0.0])
        yaw = float(np.arctan2(a3[1], a3[0]))
        nb = int(round(length / bay))
        u = (np.arange(nb) + 0.5) * length / nb
        zs = z0 + floor_h * (np.arange(1, floors) + 0.0)
        U, Z = np.meshgrid(u, zs)
        base = np.array([sx, sy, 0.0])
        pc = base + U.reshape(-1, 1) * a3 + n3 * 0.05 + np.stack([0 * U.ravel(), 0 * U.ravel(), Z.ravel() + 0.5 + 1.4], 1)
        panes.append(S.boxes(pc, (length / nb - 0.12, 0.1, floor_h - 1.1), yaw))
        sc = base + U.reshape(-1, 1) * a3 + n3 * 0.08 + np.stack([0 * U.ravel(), 0 * U.ravel(), Z.ravel() + 0.05], 1)
        spand.append(S.boxes(sc, (length / nb - 0.12, 0.16, 1.0), yaw))
        um = np.arange(nb + 1) * length / nb
        p0 = base + um[:, None] * a3 + n3 * 0.15 + [0, 0, z0 + floor_h]
        p1 = base + um[:, None] * a3 + n3 * 0.15 + [0, 0, z0 + H]
        mull.append(S.beams(p0, p1, 0.22, 0.3))
        if side == "-y":
            _lobby(b, base + [0, 0, z0], a3, n3, length, floor_h, name)
    pa = S.combine(panes)
    tint = np.array([70, 110, 140]) + rng.integers(-10, 11, (len(pa.faces) // 12, 1))
    b.add(pa, color=np.repeat(np.clip(tint, 0, 255).astype(np.uint8), 12, axis=0), object=name, solid=True)
    b.add(S.combine(spand), color=(110, 120, 130), object=name, solid=True)
    b.add(S.combine(mull), color=(185, 190, 195), object=name, solid=True)
    # crown: two setbacks, plant screen, spire with a red beacon
    z = z0 + H
    b.add(S.box((x1 - x0 + 0.6, y1 - y0 + 0.6, 1.0), (cx, cy, z + 0.5)), color=(185, 190, 195), object=name)
    b.add(S.box((x1 - x0 - 8, y1 - y0 - 8, 5.0), (cx, cy, z + 3.5)), color=(60, 80, 100), object=name)
    b.add(S.box((x1 - x0 - 16, y1 - y0 - 16, 3.0), (cx, cy, z + 7.5)), color=(185, 190, 195), object=name)
    b.add(S.frustum(0.6, 0.15, z + 9.0, z + 24.0, (cx, cy), 12), color=(200, 200, 205), object=name)
    b.add(S.sphere(0.35, (cx, cy, z + 24.2), 1), color=(230, 30, 30), object=name)


def _lobby(b, base, a3, n3, length, floor_h, name) -> None:
    yaw = float(np.arctan2(a3[1], a3[0]))
    mid = base + a3 * (length / 2)
    b.add(S.box((length - 0.4, 0.3, floor_h - 0.4), mid + n3 * 0.1 + [0, 0, floor_h / 2], yaw), color=(120, 160, 180),
          object=name)
    cols = np.array([mid + a3 * t + n3 * 3.5 + [0, 0, (floor_h - 0.3) / 2] for t in (-5.0, 5.0)])
    b.add(S.boxes(cols, (0.4, 0.4, floor_h - 0.3), yaw), color=(190, 190, 195), object=name)
    b.add(S.box((12.0, 4.2, 0.35), mid + n3 * 2.0 + [0, 0, floor_h - 0.1], yaw), color=(190, 190, 195), object=name)
    b.add(S.box((3.0, 0.1, 2.6), mid + n3 * 0.3 + [0, 0, 1.3], yaw), color=(30, 35, 40), object=name)  # doors
    m, uv = S.quad(mid + n3 * 0.27 + [0, 0, floor_h - 0.9], a3 * 9.0, (0.0, 0.0, 0.8))
    b.add(m, texture=T.sign("ONE VLM PLAZA", 520, 48, fg=(240, 240, 240), bg=(40, 55, 70)), uv=uv, object=name,
          solid=False)


def _town_hall(b: SceneBuilder, rect) -> None:
    """A three-storey stone hall with tall windows, a portico of columns and a pediment."""
    x0, x1, y0, y1 = rect
    stone = (205, 195, 170)
    rng = np.random.default_rng(55)
    top = _building(b, rect, 3, 5.0, stone, rng, win=(1.5, 3.0), spacing=3.0, frame=(90, 70, 50))
    b.add(S.gable_roof(x0, x1, y0, y1, top - 0.3, top + 5.0, overhang=0.3), color=(90, 100, 110))
    cx = 0.5 * (x0 + x1)
    cols = [S.cylinder(0.55, (cx + dx, y0 - 4.0, CURB + 0.6), (cx + dx, y0 - 4.0, CURB + 9.6), 20)
            for dx in np.linspace(-8.0, 8.0, 6)]
    b.add(S.combine(cols), color=(235, 230, 215))
    b.add(S.box((20.0, 5.0, 0.6), (cx, y0 - 2.5, CURB + 0.3)), color=(190, 185, 170))  # steps
    b.add(S.box((19.0, 5.0, 1.0), (cx, y0 - 2.5, CURB + 10.1)), color=(225, 220, 205))  # entablature
    ped = np.array([[-9.5, 0.0, 0.0], [9.5, 0.0, 0.0], [0.0, 0.0, 3.2]]) + (cx, 0.0, CURB + 10.6)
    b.add(S.loft([ped + (0, y0 - 5.0, 0), ped + (0, y0, 0)]), color=(225, 220, 205))


def _clock_tower(b: SceneBuilder, xy) -> None:
    """A square stone clock tower (about 55 m): corner pilasters, string courses, slit windows,
    four clock faces, an open belfry with columns and a slate pyramid roof with a finial."""
    x, y = xy
    name = "clock tower"
    w, h = 9.0, 40.0
    stone, trim = (190, 175, 145), (230, 222, 200)
    b.add(S.box((w, w, h), (x, y, CURB + h / 2)), color=stone, object=name)
    pil = [(x + sx * (w / 2 - 0.3), y + sy * (w / 2 - 0.3), CURB + h / 2) for sx in (-1, 1) for sy in (-1, 1)]
    b.add(S.boxes(np.array(pil), (1.2, 1.2, h)), color=trim, object=name)
    b.add(S.combine([S.box((w + 0.5, w + 0.5, 0.5), (x, y, CURB + z)) for z in (8.0, 18.0, 28.0, h)]), color=trim,
          object=name)
    frames, panes = [], []
    for (sx, sy), a, nrm, length, _ in _facades(x - w / 2, x + w / 2, y - w / 2, y + w / 2):
        a3, n3 = np.array([*a, 0.0]), np.array([*nrm, 0.0])
        o = np.array([sx, sy, CURB + 11.0]) + a3 * (length / 2)
        fr, pa = S.window_grid(o, a3, n3, 1, 3, (1.0, 7.0), (1.0, 2.8), frame=0.12, mullion=False)
        frames.append(fr), panes.append(pa)
        # clock face with a raised ring and the door at the bottom of the front
        c = np.array([sx, sy, CURB + 34.0]) + a3 * (length / 2) + n3 * 0.06
        m, uv = S.quad(c, a3 * 5.0, (0.0, 0.0, 5.0))
        b.add(m, texture=T.clock_face(256), uv=uv, object=name, solid=False)
        R = np.stack([a3, np.array([0.0, 0.0, 1.0]), n3], 1)
        b.add(S.torus(2.45, 0.18, c, R, sections=(40, 8)), color=(200, 170, 60), object=name)
    b.add(S.combine(frames), color=(110, 90, 60), object=name, solid=True)
    b.add(S.combine(panes), color=(40, 45, 55), object=name, solid=True)
    b.add(S.box((2.2, 0.3, 3.6), (x, y - w / 2 - 0.1, CURB + 1.8)), color=(80, 50, 30), object=name)
    # belfry: corner columns and arches open to the sky under the roof, a floor and a bell
    zb = CURB + h
    e = w / 2 - 0.5
    cols = [S.cylinder(0.35, (x + px, y + py, zb), (x + px, y + py, zb + 6.0), 12)
            for px in (-e, 0.0, e) for py in (-e, 0.0, e) if (px, py) != (0.0, 0.0)]
    b.add(S.combine(cols), color=trim, object=name)
    b.add(S.box((w + 0.8, w + 0.8, 0.8), (x, y, zb + 6.4)), color=trim, object=name)
    b.add(S.frustum(1.2, 0.7, zb + 2.0, zb + 4.5, (x, y), 20), color=(170, 130, 50), object=name)  # bell
    roof = S.moved(S.cone(w * 0.78, 10.0, (0, 0, 0), 4), S.rot_z(np.pi / 4), (x, y, zb + 6.8))
    b.add(roof, color=(70, 80, 95), object=name)
    b.add(S.cylinder(0.12, (x, y, zb + 16.5), (x, y, zb + 19.5), 8), color=(200, 170, 60), object=name)
    b.add(S.sphere(0.4, (x, y, zb + 17.0), 1), color=(200, 170, 60), object=name)


def _water_tank(b: SceneBuilder, at) -> None:
    """A classic wooden rooftop water tank: steel legs and platform, a stave barrel with iron
    hoops, a conical roof with a hatch, and a ladder."""
    x, y, z = at
    name = "water tank"
    r, hb, legs_h = 3.2, 6.0, 4.0
    steel, wood = (70, 60, 55), (130, 88, 55)
    legs = [(x + r * 0.8 * np.cos(a), y + r * 0.8 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 6, endpoint=False)]
    p0 = np.array([(lx, ly, z) for lx, ly in legs])
    p1 = np.array([(lx, ly, z + legs_h) for lx, ly in legs])
    b.add(S.beams(p0, p1, 0.3), color=steel, object=name)
    br0 = np.concatenate([p0, p0])
    br1 = np.concatenate([np.roll(p1, 1, 0), np.roll(p1, -1, 0)])
    b.add(S.beams(br0, br1, 0.1), color=steel, object=name)
    b.add(S.frustum(r + 0.3, r + 0.3, z + legs_h, z + legs_h + 0.4, (x, y), 24), color=steel, object=name)
    n = 48
    barrel = S.frustum(r, r * 0.95, z + legs_h + 0.4, z + legs_h + 0.4 + hb, (x, y), n)
    k = np.arange(len(barrel.faces))
    stave = (k % n) % 2 == 0
    col = np.where(stave[:, None], np.array(wood), np.array(wood) * 0.82).astype(np.uint8)
    rng = np.random.default_rng(56)
    col = np.clip(col.astype(int) + rng.integers(-10, 11, (len(col), 1)), 0, 255).astype(np.uint8)
    b.add(barrel, color=col, object=name)
    hoops = [S.torus(r * (1 - 0.05 * t) + 0.04, 0.06, (x, y, z + legs_h + 0.4 + hb * t), sections=(48, 6))
             for t in np.linspace(0.08, 0.92, 6)]
    b.add(S.combine(hoops), color=(40, 40, 42), object=name)
    zt = z + legs_h + 0.4 + hb
    b.add(S.cone(r * 1.08, 2.2, (x, y, zt), 48), color=(95, 70, 50), object=name)
    b.add(S.box((0.8, 0.8, 0.3), (x + 1.2, y, zt + 1.0)), color=(80, 60, 45), object=name)
    b.add(S.sphere(0.2, (x, y, zt + 2.25), 1), color=(60, 60, 60), object=name)
    rails = np.array([[x + r + 0.35, y - 0.25, z], [x + r + 0.35, y + 0.25, z]])
    b.add(S.beams(rails, rails + [0, 0, legs_h + hb + 0.6], 0.05), color=steel, object=name)
    rungs = np.array([[x + r + 0.35, y - 0.25, z + t] for t in np.arange(0.3, legs_h + hb + 0.4, 0.35)])
    b.add(S.beams(rungs, rungs + [0, 0.5, 0], 0.03), color=steel, object=name)


def _fountain(b: SceneBuilder, xy) -> None:
    """A plaza with paving, benches and trees around a round fountain (basin, water, tiers, jets)."""
    x, y = xy
    name = "fountain"
    b.add(S.frustum(16.0, 16.0, CURB, CURB + 0.05, (x, y), 48), color=(200, 190, 170))
    path = np.array([[x + 6 * np.cos(a), y + 6 * np.sin(a)] for a in np.linspace(0, 2 * np.pi, 64, endpoint=False)])
    prof = np.array([[0.0, CURB], [0.6, CURB], [0.6, CURB + 0.7], [0.0, CURB + 0.7]])
    rim = S.sweep_ring(path - (x, y), prof)
    b.add(S.moved(rim, t=(x, y, 0.0)), color=(215, 210, 200), object=name)
    b.add(S.frustum(6.0, 6.0, CURB, CURB + 0.5, (x, y), 64), color=(70, 150, 190), object=name)
    b.add(S.frustum(0.6, 0.4, CURB + 0.5, CURB + 2.6, (x, y), 20), color=(215, 210, 200), object=name)
    b.add(S.frustum(2.4, 1.6, CURB + 2.2, CURB + 2.7, (x, y), 32), color=(215, 210, 200), object=name)
    b.add(S.frustum(0.3, 0.25, CURB + 2.7, CURB + 3.8, (x, y), 16), color=(215, 210, 200), object=name)
    b.add(S.frustum(1.0, 0.7, CURB + 3.7, CURB + 4.0, (x, y), 24), color=(215, 210, 200), object=name)
    jets0 = np.array([[x + 2.0 * np.cos(a), y + 2.0 * np.sin(a), CURB + 2.7] for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)])
    jets1 = np.array([[x + 4.2 * np.cos(a), y + 4.2 * np.sin(a), CURB + 0.5] for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)])
    b.add(S.beams(jets0, jets1, 0.15), color=(170, 215, 235), object=name)
    b.add(S.cylinder(0.12, (x, y, CURB + 4.0), (x, y, CURB + 6.0), 10), color=(170, 215, 235), object=name)
    benches = [S.box((3.0, 0.6, 0.45), (x + 10 * np.cos(a), y + 10 * np.sin(a), CURB + 0.45), yaw=a + np.pi / 2)
               for a in np.linspace(0, 2 * np.pi, 6, endpoint=False) + 0.5]
    b.add(S.combine(benches), color=(120, 85, 55))


def _construction_site(b: SceneBuilder, rect, rng) -> None:
    """A concrete frame under construction: column grid, four slabs and a partial fifth, rebar
    starters, scaffolding on one face, a site fence with a gate and site cabins."""
    x0, x1, y0, y1 = rect
    name = "construction site"
    fh, levels = 3.6, 5
    concrete = (175, 172, 165)
    xs = np.linspace(x0 + 3, x1 - 3, 7)
    ys = np.linspace(y0 + 3, y1 - 3, 6)
    cols = []
    for k in range(levels):
        for cx in xs:
            for cy in ys:
                if k == levels - 1 and cx > xs[3]:
                    continue  # the top level is only half built
                cols.append((cx, cy, CURB + k * fh + fh / 2))
    b.add(S.boxes(np.array(cols), (0.55, 0.55, fh - 0.3)), color=concrete, object=name)
    slabs = [S.box((xs[-1] - xs[0] + 2, ys[-1] - ys[0] + 2, 0.3), (0.5 * (xs[0] + xs[-1]), 0.5 * (ys[0] + ys[-1]), CURB + k * fh))
             for k in range(1, levels)]
    half = xs[3] - xs[0] + 1
    slabs.append(S.box((half, ys[-1] - ys[0] + 2, 0.3), (xs[0] - 1 + half / 2, 0.5 * (ys[0] + ys[-1]), CURB + levels * fh)))
    b.add(S.combine(slabs), color=(190, 188, 180), object=name)
    # rebar starters on the unfinished columns
    r0, r1 = [], []
    for cx in xs[4:]:
        for cy in ys:
            for dx, dy in ((-0.2, -0.2), (0.2, -0.2), (-0.2, 0.2), (0.2, 0.2)):
                p = (cx + dx, cy + dy, CURB + (levels - 1) * fh)
                r0.append(p), r1.append((p[0], p[1], p[2] + 1.6))
    b.add(S.beams(np.array(r0), np.array(r1), 0.04), color=(120, 70, 40), object=name)
    # scaffolding along the south face: standards, ledgers, braces and boards
    ys_ = y0 + 1.2
    st = np.arange(x0 + 1.5, x1 - 1.0, 2.5)
    p0, p1 = [], []
    for sx in st:
        for dy in (0.0, 1.2):
            p0.append((sx, ys_ - dy, CURB)), p1.append((sx, ys_ - dy, CURB + levels * fh + 1.0))
    for k in range(1, 2 * levels + 1):
        z = CURB + k * fh / 2
        for dy in (0.0, 1.2):
            p0.append((st[0], ys_ - dy, z)), p1.append((st[-1], ys_ - dy, z))
    for i in range(len(st) - 1):
        for k in range(levels):
            z = CURB + k * fh
            p0.append((st[i], ys_ - 1.2, z)), p1.append((st[i + 1], ys_ - 1.2, z + fh))
    b.add(S.beams(np.array(p0), np.array(p1), 0.06), color=(150, 155, 160), object=name)
    boards = [(0.5 * (st[0] + st[-1]), ys_ - 0.6, CURB + k * fh + 0.05) for k in range(1, levels + 1)]
    b.add(S.boxes(np.array(boards), (st[-1] - st[0], 1.2, 0.06)), color=(170, 130, 80), object=name)
    # fence (green mesh panels on posts), gate gap on the west side, cabins
    fx0, fx1, fy0, fy1 = x0 - 1.0, x1 + 1.0, y0 - 2.5, y1 + 1.0
    panels, posts = [], []
    for (ax, ay), (bx, by) in (((fx0, fy0), (fx1, fy0)), ((fx1, fy0), (fx1, fy1)), ((fx1, fy1), (fx0, fy1)), ((fx0, fy1), (fx0, fy0))):
        L = np.hypot(bx - ax, by - ay)
        n = int(L // 3.0)
        for k in range(n):
            t0, t1 = k / n, (k + 1) / n
            if ax == fx0 and bx == fx0 and 0.4 < t0 < 0.6:
                continue  # gate
            p = (ax + (bx - ax) * (t0 + t1) / 2, ay + (by - ay) * (t0 + t1) / 2)
            yaw = np.arctan2(by - ay, bx - ax)
            panels.append((p, yaw, L / n))
            posts.append((ax + (bx - ax) * t0, ay + (by - ay) * t0, CURB + 1.0))
    b.add(S.combine([S.box((ln - 0.1, 0.05, 1.9), (p[0], p[1], CURB + 1.0), yaw) for p, yaw, ln in panels]),
          color=(40, 110, 60), object=name)
    b.add(S.boxes(np.array(posts), (0.1, 0.1, 2.1)), color=(90, 90, 90), object=name)
    for k in range(2):
        b.add(S.box((6.0, 2.4, 2.6), (x0 + 4.0, y1 - 3.0 - k * 3.0, CURB + 1.3)), color=(235, 235, 230), object=name)
        b.add(S.boxes(np.array([[x0 + 4.0 + t, y1 - 3.0 - k * 3.0 - 1.21, CURB + 1.6] for t in (-1.5, 1.5)]),
                      (1.0, 0.04, 0.8)), color=(40, 50, 60), object=name)
    b.add(S.box((2.0, 2.0, 1.2), (x1 - 4.0, y1 - 4.0, CURB + 0.6)), color=(200, 90, 30), object=name)  # a skip
    sand = S.sphere(1.0, (x1 - 8.0, y1 - 4.0, CURB + 0.2), 2, scale=(2.5, 2.0, 0.6))
    b.add(sand, color=(190, 170, 120), object=name)


def _lattice(p_base: np.ndarray, axis: np.ndarray, u: np.ndarray, v: np.ndarray, length: float, width: float,
             step: float, chord: float, brace: float) -> tuple[S.Mesh, S.Mesh]:
    """A square lattice (crane mast or jib): 4 chords, horizontal struts and zig-zag diagonals
    on the four faces. Returns (chords, bracing)."""
    corners = [p_base + (su * u + sv * v) * width / 2 for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    ch0 = np.array(corners)
    chords = S.beams(ch0, ch0 + axis * length, chord)
    n = int(round(length / step))
    q0, q1 = [], []
    for k in range(n + 1):
        t = k * length / n
        for i in range(4):
            q0.append(corners[i] + axis * t), q1.append(corners[(i + 1) % 4] + axis * t)
        if k < n:
            for i in range(4):
                a, c = (i, (i + 1) % 4) if k % 2 == 0 else ((i + 1) % 4, i)
                q0.append(corners[a] + axis * t), q1.append(corners[c] + axis * (t + length / n))
    return chords, S.beams(np.array(q0), np.array(q1), brace)


def _crane(b: SceneBuilder, xy) -> None:
    """A yellow tower crane: concrete base, lattice mast, slewing unit with the operator's cab, a
    50 m lattice jib with trolley, hook and cable, a counter-jib with counterweights, and the
    apex with its pendant ties."""
    x, y = xy
    name = "crane"
    hm = 58.0
    ex, ey, ez = np.eye(3)
    b.add(S.box((6.0, 6.0, 1.5), (x, y, CURB + 0.75)), color=(160, 160, 155), object=name)
    ch, br = _lattice(np.array([x, y, CURB + 1.5]), ez, ex, ey, hm, 2.0, 2.5, 0.22, 0.09)
    b.add(ch, color=YELLOW, object=name), b.add(br, color=YELLOW, object=name)
    zt = CURB + 1.5 + hm
    b.add(S.box((3.2, 3.2, 1.6), (x, y, zt + 0.8)), color=(60, 60, 60), object=name)  # slewing ring
    b.add(S.box((2.4, 2.2, 2.4), (x - 1.0, y - 2.4, zt + 1.0)), color=YELLOW, object=name)  # cab
    b.add(S.box((0.05, 1.9, 1.4), (x - 2.22, y - 2.4, zt + 1.4)), color=(40, 60, 80), object=name)
    b.add(S.box((2.0, 0.05, 1.4), (x - 1.0, y - 3.52, zt + 1.4)), color=(40, 60, 80), object=name)
    # jib along -x, counter-jib along +x (triangular jib approximated by a square lattice)
    zj = zt + 1.6
    jl, cl = 50.0, 16.0
    ch, br = _lattice(np.array([x - 1.0, y, zj + 0.9]), -ex, ey, ez, jl, 1.6, 2.5, 0.16, 0.07)
    b.add(ch, color=YELLOW, object=name), b.add(br, color=YELLOW, object=name)
    ch, br = _lattice(np.array([x + 1.0, y, zj + 0.6]), ex, ey, ez, cl, 1.2, 2.0, 0.16, 0.07)
    b.add(ch, color=YELLOW, object=name), b.add(br, color=YELLOW, object=name)
    b.add(S.boxes(np.array([[x + cl - 1.5 - k * 1.3, y, zj - 0.4] for k in range(4)]), (1.2, 2.4, 2.2)),
          color=(150, 150, 145), object=name)
    b.add(S.box((2.5, 1.8, 1.4), (x + 6.0, y, zj + 1.8)), color=(80, 80, 85), object=name)  # winch house
    # apex (tower head) and pendant ties
    apex = np.array([x, y, zj + 9.0])
    legs0 = np.array([[x - 0.8, y - 0.8, zj], [x + 0.8, y - 0.8, zj], [x + 0.8, y + 0.8, zj], [x - 0.8, y + 0.8, zj]])
    b.add(S.beams(legs0, np.repeat(apex[None], 4, 0), 0.25), color=YELLOW, object=name)
    ties0 = np.array([apex, apex, apex])
    ties1 = np.array([[x - 1.0 - jl * 0.6, y, zj + 1.7], [x - 1.0 - jl * 0.98, y, zj + 1.7], [x + cl - 0.5, y, zj + 1.2]])
    b.add(S.beams(ties0, ties1, 0.06), color=(50, 50, 50), object=name)
    # trolley, hoist cables and the hook block with a load of pallets
    tx = x - 1.0 - 34.0
    b.add(S.box((1.4, 1.8, 0.5), (tx, y, zj - 0.1)), color=(60, 60, 60), object=name)
    zh = CURB + 24.0
    cab = np.array([[tx, y - 0.3, zj - 0.3], [tx, y + 0.3, zj - 0.3]])
    b.add(S.beams(cab, cab * [1, 1, 0] + [0, 0, zh + 1.2], 0.04), color=(30, 30, 30), object=name)
    b.add(S.box((0.9, 1.0, 1.2), (tx, y, zh + 0.6)), color=(230, 120, 30), object=name)
    b.add(S.torus(0.3, 0.08, (tx, y, zh - 0.2), S.rot_x(np.pi / 2), sections=(16, 6)), color=(40, 40, 40), object=name)
    slings0 = np.array([[tx, y, zh - 0.4]] * 4)
    slings1 = np.array([[tx + sx * 1.0, y + sy * 0.8, zh - 3.0] for sx in (-1, 1) for sy in (-1, 1)])
    b.add(S.beams(slings0, slings1, 0.03), color=(30, 30, 30), object=name)
    b.add(S.box((2.4, 2.0, 1.2), (tx, y, zh - 3.6)), color=(150, 110, 60), object=name)


# ---------------------------------------------------------------------------------------------
# street furniture and traffic


def _street_furniture(b: SceneBuilder, rng) -> None:
    """Trees, street lamps and traffic lights along the pavements."""
    trunks, crowns, tops, poles, heads = [], [], [], [], []
    spots = []
    for s in np.arange(-98.0, 99.0, 11.0):
        if abs(s) < 16:
            continue
        for sgn in (-1, 1):
            spots.append((s, sgn * (AVENUE + 2.2)))
            spots.append((sgn * (STREET + 2.2), s))
    for k, (x, y) in enumerate(spots):
        if k % 3 == 2:  # street lamp
            poles.append(S.cylinder(0.12, (x, y, CURB), (x, y, CURB + 7.5), 8))
            toward = -np.sign([x if abs(y) > abs(x) else 0.0, y if abs(x) > abs(y) else 0.0])
            hx, hy = x + toward[0] * 1.2, y + toward[1] * 1.2
            poles.append(S.beams(np.array([[x, y, CURB + 7.4]]), np.array([[hx, hy, CURB + 7.6]]), 0.1))
            heads.append((hx, hy, CURB + 7.5))
        else:
            h = 6.0 + 2.5 * rng.random()
            trunks.append(S.cylinder(0.22, (x, y, CURB), (x, y, CURB + h * 0.55), 10))
            c = np.array([x, y, CURB + h * 0.75])
            crowns.append(S.sphere(h * 0.3, c, 2, scale=(1.0, 1.0, 1.15)))
            tops.append(S.sphere(h * 0.22, c + rng.normal(0, 0.6, 3) + [0, 0, h * 0.18], 2))
    b.add(S.combine(trunks), color=(90, 65, 45), solid=True)
    for part in (crowns, tops):  # a crown's two blobs overlap: separate parts keep each closed
        cr = S.combine(part)
        tone = np.clip(np.array([55, 115, 45]) * (0.8 + 0.4 * rng.random((len(cr.faces), 1))), 0, 255)
        b.add(cr, color=tone.astype(np.uint8), solid=True)
    b.add(S.combine(poles), color=(55, 55, 60), solid=True)
    b.add(S.boxes(np.array(heads), (0.9, 0.5, 0.25)), color=(250, 245, 210), solid=True)
    # traffic lights on the four corners of the crossroads
    for sx in (-1, 1):
        for sy in (-1, 1):
            px, py = sx * (STREET + 1.0), sy * (AVENUE + 1.0)
            b.add(S.cylinder(0.12, (px, py, CURB), (px, py, CURB + 4.5), 10), color=(40, 40, 40))
            b.add(S.box((0.4, 0.4, 1.2), (px, py, CURB + 4.0)), color=(30, 30, 30))
            lamps = np.array([[px - sx * 0.21, py, CURB + 4.0 + dz] for dz in (0.35, 0.0, -0.35)])
            b.add(S.boxes(lamps, (0.04, 0.24, 0.24)), color=np.repeat(np.array(
                [[220, 30, 30], [90, 80, 20], [40, 70, 40]], np.uint8), 12, 0))


def _car_mesh(L=4.5, W=1.8):
    """Parts of a sedan facing +x at the origin: (body, cabin glass, roof, wheels, lights)."""
    body = S.box((L, W, 0.7), (0.0, 0.0, 0.65))
    hood = S.box((L * 0.96, W * 0.98, 0.12), (0.0, 0.0, 1.06))
    prof = np.array([[-L * 0.32, 1.08], [L * 0.22, 1.08], [L * 0.06, 1.5], [-L * 0.24, 1.5]])
    cab = S.moved(S.prism(prof, -W * 0.44, W * 0.44), S.rot_x(np.pi / 2))
    roof = S.box((L * 0.31, W * 0.9, 0.06), (-L * 0.09, 0.0, 1.52))
    wheels = S.combine([S.cylinder(0.34, (sx * L * 0.32, sy * W / 2 - sy * 0.13, 0.34), (sx * L * 0.32, sy * W / 2 + sy * 0.02, 0.34), 16)
                        for sx in (-1, 1) for sy in (-1, 1)])
    hubs = S.combine([S.cylinder(0.18, (sx * L * 0.32, sy * W / 2 + sy * 0.02, 0.34), (sx * L * 0.32, sy * W / 2 + sy * 0.04, 0.34), 12)
                      for sx in (-1, 1) for sy in (-1, 1)])
    head = S.boxes(np.array([[L / 2 + 0.01, sy * W * 0.35, 0.8] for sy in (-1, 1)]), (0.04, 0.35, 0.15))
    tail = S.boxes(np.array([[-L / 2 - 0.01, sy * W * 0.35, 0.85] for sy in (-1, 1)]), (0.04, 0.35, 0.15))
    return [(S.combine([body, hood]), None), (cab, (45, 55, 70)), (roof, None), (wheels, (25, 25, 25)),
            (hubs, (170, 170, 175)), (head, (250, 250, 230)), (tail, (200, 20, 20))]


def _car(b: SceneBuilder, x, y, yaw, color, name=None) -> None:
    R = S.rot_z(yaw)
    for m, c in _car_mesh():
        b.add(S.moved(m, R, (x, y, 0.0)), color=color if c is None else c, object=name, solid=True)


def _cars(b: SceneBuilder, rng) -> None:
    palette = [(30, 60, 140), (240, 240, 240), (25, 25, 28), (150, 150, 155), (20, 90, 60), (200, 170, 40),
               (90, 40, 30), (60, 110, 170)]
    _car(b, -40.0, AVENUE - 1.6, np.pi, (200, 20, 25), name="red car")  # parked outside the town hall
    spots = []
    for x in np.arange(-96.0, 97.0, 7.5):
        if abs(x) < 14 or abs(x + 40.0) < 5:
            continue
        if rng.random() < 0.45:
            spots.append((x, AVENUE - 1.6, np.pi))
        if rng.random() < 0.45:
            spots.append((x, -AVENUE + 1.6, 0.0))
        if rng.random() < 0.15:
            spots.append((x + 2.0, 2.0, np.pi))
        if rng.random() < 0.15:
            spots.append((x - 2.0, -2.0, 0.0))
    for y in np.arange(-96.0, 97.0, 7.5):
        if abs(y) < 15:
            continue
        if rng.random() < 0.4:
            spots.append((STREET - 1.6, y, np.pi / 2))
        if rng.random() < 0.4:
            spots.append((-STREET + 1.6, y, -np.pi / 2))
    for x, y, yaw in spots:
        _car(b, x, y, yaw, palette[int(rng.integers(len(palette)))])
    # a yellow taxi waiting at the crossroads and a bus on the avenue
    _car(b, -STREET - 6.0, -2.0, 0.0, (245, 190, 20))
    bus = S.box((12.0, 2.5, 2.9), (0.0, 0.0, 1.75))
    R = S.rot_z(np.pi)
    b.add(S.moved(bus, R, (50.0, 2.2, 0.0)), color=(30, 110, 190), solid=True)
    bw = S.boxes(np.array([[t, sy * 1.26, 2.3] for t in np.arange(-5.0, 5.1, 1.4) for sy in (-1, 1)]), (1.2, 0.04, 0.9))
    b.add(S.moved(bw, R, (50.0, 2.2, 0.0)), color=(40, 50, 60), solid=True)
    wh = S.combine([S.cylinder(0.5, (sx, -1.3, 0.5), (sx, 1.3, 0.5), 16) for sx in (-4.0, 4.0)])
    b.add(S.moved(wh, R, (50.0, 2.2, 0.0)), color=(25, 25, 25), solid=True)
