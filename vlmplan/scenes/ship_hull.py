"""Underwater ship hull: a 60 m cargo ship floating at the surface (water level z = 0, draft
6 m) with a bulbous bow, a skeg, a four-bladed bronze propeller, a rudder, bilge keels and draft
marks; its port anchor lies on the sandy, rocky sea floor (about z = -22) at the end of a chain
from the hawse pipe. An ROV flies below the surface."""

from __future__ import annotations

import numpy as np

from ..scene import Scene
from . import _shapes as S
from . import _textures as T
from .builder import SceneBuilder

L = 60.0  # hull, transom at x = -30, stem at x = +30
HALF_B = 5.5
DRAFT = 6.0
SHAFT = (-3.9, 2.0)  # propeller shaft height, propeller radius
PROP_X = -26.6
FLOOR = -22.0
RED, BOOT, TOPSIDE = (150, 45, 38), (25, 25, 28), (35, 45, 70)

REQUESTS = (
    "first look at the bow from the front, then go around the propeller, and finally inspect the rudder",
    "fly over the anchor, then check the anchor chain and look at the hull",
    "check the propeller, then fly over the anchor",
)


def build() -> Scene:
    b = SceneBuilder("ship_hull")
    _hull(b)
    _propeller(b)
    _rudder(b)
    _sea_floor(b)
    anchor_at = np.array([40.0, -15.0])
    _anchor(b, anchor_at)
    _chain(b, anchor_at)
    b.annotate("hull", aliases=("ship hull", "ship", "vessel", "keel", "hull bottom", "bottom of the ship",
                                "draft marks", "ship's hull"), front=(1, 0, 0))
    b.annotate("bow", aliases=("bulbous bow", "ship bow", "bow bulb", "front of the ship"), front=(1, 0, 0))
    b.annotate("propeller", aliases=("prop", "screw", "ship propeller", "propeller blades", "blades"))
    b.annotate("rudder", aliases=("ship rudder", "steering rudder", "rudder blade"))
    b.annotate("anchor", aliases=("ship anchor", "ship's anchor", "anchor on the sea floor"))
    b.annotate("anchor chain", aliases=("chain", "anchor cable", "chain links"))
    b.annotate("sea floor", aliases=("seabed", "sea bed", "seafloor", "ocean floor", "sand", "rocks"))
    return b.build(
        requests=REQUESTS,
        medium="water",
        flight_bounds=np.array([[-55.0, -35.0, FLOOR + 1.0], [55.0, 35.0, -1.0]]),
        water_level=0.0,
        home=(50.0, 20.0, -3.0),  # ROV launch point off the bow, 3 m deep
        description="underwater ship hull with propeller, rudder, anchor and sea floor",
    )


def _smooth(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3 - 2 * t)


def _halfwidth(s):
    aft = 3.4 + (HALF_B - 3.4) * _smooth(s / 0.3)
    t = np.clip((s - 0.68) / 0.32, 0.0, 1.0)
    return aft * np.clip(1 - t ** 2, 0.0, 1.0) ** 0.65


def _halfwidth_at(x: float) -> float:
    return float(_halfwidth(np.array([(x + L / 2) / L]))[0])


def _keel(s):
    x = -L / 2 + s * L
    rise = -1.2 - (DRAFT - 1.2) * _smooth((x + 25.0) / 7.0)  # counter stern above the propeller
    fore = 3.0 * np.clip((s - 0.9) / 0.1, 0.0, 1.0) ** 2  # forefoot
    return rise + fore


def _deck(s):
    return 4.0 + 0.6 * (1 - s) ** 6 + 2.0 * s ** 4


def _hull(b: SceneBuilder) -> None:
    h = S.hull(L, _halfwidth, _keel, _deck, x0=-L / 2, n_stations=64, n_bottom=20, fullness=5.0,
               z_levels=(-0.4, 0.8))
    col = S.colors_by_height(h, [(-0.4, RED), (0.8, BOOT), (99.0, TOPSIDE)])
    rng = np.random.default_rng(41)
    fouled = S.face_centroids(h)[:, 2] < -0.4
    col[fouled] = np.clip(col[fouled].astype(int) + rng.integers(-9, 10, (int(fouled.sum()), 1)), 0, 255)
    b.add(h, color=col, object="hull")
    # skeg with the stern tube, ending just ahead of the propeller
    sk = np.array([[-13.0, -DRAFT], [-22.0, -5.2], [PROP_X + 1.1, SHAFT[0] - 0.8], [PROP_X + 1.1, -1.0], [-13.0, -1.0]])
    skeg = S.moved(S.prism(sk, -0.6, 0.6), S.rot_x(np.pi / 2))
    b.add(skeg, color=RED, object="hull")
    b.add(S.cylinder(0.75, (-21.0, 0.0, SHAFT[0]), (PROP_X + 1.0, 0.0, SHAFT[0]), 24), color=RED, object="hull")
    # bilge keels, sacrificial anodes, bow-thruster tunnel openings and draft marks
    for sy in (-1, 1):  # the bilge keel sits on the 45-degree point of the superellipse section
        yb, zb = HALF_B * 2 ** -0.2 + 0.25, 4.1 - (4.1 + DRAFT) * 2 ** -0.2 - 0.25
        bk = S.moved(S.box((22.0, 0.12, 0.8)), S.rot_x(sy * np.pi / 4), (1.0, sy * yb, zb))
        b.add(bk, color=RED, object="hull")
        an = np.array([[x, sy * (_halfwidth_at(x) + 0.07), -3.0] for x in (-16.0, -10.0, -4.0)])
        b.add(S.boxes(an, (0.8, 0.15, 0.3)), color=(150, 150, 155), object="hull")
        w = _halfwidth_at(22.5)
        b.add(S.cylinder(1.0, (22.5, sy * (w - 0.05), -3.2), (22.5, sy * (w + 0.06), -3.2), 24), color=(15, 15, 18),
              object="hull")
        b.add(_draft_marks(sy), color=(245, 245, 240), object="hull")
    # a superstructure and a funnel aft (above the surface)
    b.add(S.box((9.0, 9.5, 8.0), (-23.0, 0.0, 4.4 + 4.0)), color=(235, 235, 230), object="hull")
    b.add(S.cylinder(1.2, (-25.5, 0.0, 12.0), (-25.5, 0.0, 16.0), 20), color=(200, 60, 30), object="hull")
    # bulbous bow
    b.add(S.sphere(1.0, (29.0, 0.0, -4.3), 3, scale=(4.3, 1.45, 1.7)), color=RED, object="bow")


def _draft_marks(side: int, x0: float = -12.5, cell: float = 0.06) -> S.Mesh:
    """Raised white draft marks amidships ("1M" ... "6M" above the keel, with a tick at each
    metre), made of small boxes that follow the curved hull section."""
    st = np.array([(x0 + L / 2) / L])
    zk, zd, hb = float(_keel(st)[0]), float(_deck(st)[0]), float(_halfwidth(st)[0])
    n = 5.0  # the section's superellipse exponent (fullness in _hull)

    def surface_y(z):
        ez = np.clip(np.abs((z - zd) / (zd - zk)), 0.0, 1.0)
        return hb * (1 - ez ** n) ** (1 / n)

    centres = []
    for m_ in range(1, 7):
        z = zk + m_
        px = T.text_pixels(f"{m_}M") * cell
        tick = np.stack([np.arange(-8, 0) + 0.5, np.zeros(8)], 1) * cell
        for u, v in np.concatenate([px + [0.1, 0.0], tick]):
            zz = z + v
            centres.append((x0 - side * u, side * (surface_y(zz) + 0.005), zz))
    return S.boxes(np.array(centres), (cell, 0.05, cell))


def _propeller(b: SceneBuilder) -> None:
    """Four skewed, pitched bronze blades on a hub with a boss cap; the shaft along x."""
    z0, R = SHAFT
    bronze = (185, 145, 70)
    x = PROP_X
    b.add(S.cylinder(0.6, (x + 1.0, 0.0, z0), (x - 0.6, 0.0, z0), 24), color=bronze, object="propeller")
    cap = S.moved(S.cone(0.6, 0.8, (0, 0, 0), 24), S.rot_y(-np.pi / 2), (x - 0.6, 0.0, z0))
    b.add(cap, color=bronze, object="propeller")
    pitch = 2.6
    rs = np.linspace(0.45, R, 14)
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    axial = np.array([-1.0, 0.0, 0.0])
    for k in range(4):
        th = np.pi / 4 + k * np.pi / 2
        radial = np.array([0.0, np.cos(th), np.sin(th)])
        tang = np.cross(axial, radial)
        secs = []
        for r in rs:
            u = (r - rs[0]) / (R - rs[0])
            chord = 0.35 + 1.05 * np.sqrt(np.clip(1 - ((u - 0.45) / 0.62) ** 2, 0.0, 1.0)) * (1 - 0.7 * u ** 6)
            thick = 0.16 * (1 - 0.85 * u) + 0.015
            phi = np.arctan2(pitch, 2 * np.pi * r)
            cdir = np.cos(phi) * tang + np.sin(phi) * axial
            ndir = -np.sin(phi) * tang + np.cos(phi) * axial
            skew = 0.45 * u ** 2
            a = 0.5 * chord * np.cos(t)
            c = 0.5 * thick * np.sin(t)
            p = (np.array([x, 0.0, z0]) + r * radial + skew * tang)[None] + a[:, None] * cdir + c[:, None] * ndir
            secs.append(p)
        b.add(S.loft(np.array(secs)), color=bronze, object="propeller")


def _rudder(b: SceneBuilder) -> None:
    """A semi-balanced rudder behind the propeller: a tapered symmetric foil and its stock."""
    xl, z_top, z_bot = PROP_X - 1.6, -1.2, -DRAFT + 0.3
    t = np.linspace(0, 2 * np.pi, 28, endpoint=False)
    secs = []
    for z in np.linspace(z_top + 0.2, z_bot, 8):  # the top section is buried in the counter
        f = (z_top - z) / (z_top - z_bot)
        chord = 3.4 - 0.6 * f
        thick = 0.55 - 0.15 * f
        # NACA 00xx thickness: blunt leading edge at xl, thin trailing edge aft (-x)
        xi = (1 - np.cos(t)) / 2
        yt = 5 * thick * (0.2969 * np.sqrt(xi) - 0.1260 * xi - 0.3516 * xi ** 2 + 0.2843 * xi ** 3 - 0.1015 * xi ** 4)
        xc = xl - chord * xi
        yy = np.sign(np.sin(t)) * np.maximum(yt, 0.004)
        secs.append(np.stack([xc, yy, np.full_like(t, z)], 1))
    b.add(S.loft(np.array(secs)), color=RED, object="rudder")
    b.add(S.cylinder(0.3, (xl - 0.9, 0.0, z_top - 0.1), (xl - 0.9, 0.0, z_top + 0.9), 16), color=(90, 90, 95),
          object="rudder")
    b.add(S.box((0.5, 0.6, 0.25), (xl - 2.2, 0.0, -3.0)), color=(150, 150, 155), object="rudder")  # anode


def _floor_height(x, y):
    n = np.sin(x / 13.0) * np.cos(y / 9.0) * 0.8 + np.sin((x + 2 * y) / 21.0) * 1.1
    return FLOOR + n + 0.02 * x


def _sea_floor(b: SceneBuilder) -> None:
    x = np.linspace(-60.0, 60.0, 97)
    y = np.linspace(-40.0, 40.0, 65)
    X, Y = np.meshgrid(x, y)
    noise = T.smooth_noise(65, 97, 24, 42)
    Z = _floor_height(X, Y) + 0.5 * (noise - 0.5)
    floor = S.heightfield(x, y, Z, base=FLOOR - 6.0)
    nt = S.heightfield_top_faces(Z)
    rng = np.random.default_rng(43)
    col = np.empty((len(floor.faces), 3), np.uint8)
    col[:] = (110, 100, 80)
    tone = 0.85 + 0.25 * rng.random(nt)
    col[:nt] = np.clip(np.array([196, 178, 130])[None] * tone[:, None], 0, 255)
    b.add(floor, color=col, object="sea floor", solid=True)
    weeds0, weeds1 = [], []
    spots = [(-40, 20), (-25, -22), (-8, 26), (8, -26), (25, 18), (46, 6), (-48, -10), (52, -28), (33, 28),
             (-15, 12), (15, 30), (-35, -33)]
    for k, (rx, ry) in enumerate(spots):
        for j in range(3):
            cx, cy = rx + rng.normal(0, 2.0), ry + rng.normal(0, 2.0)
            r = 0.8 + 1.8 * rng.random() * (1.0 if j == 0 else 0.6)
            rk = S.rock(r, (cx, cy, float(_floor_height(cx, cy)) + 0.2 * r), seed=400 + 3 * k + j)
            b.add(rk, color=(95, 92, 86), object="sea floor", solid=True)  # one part each: they overlap
        for j in range(6):  # kelp fronds
            cx, cy = rx + rng.normal(0, 3.0), ry + rng.normal(0, 3.0)
            z = float(_floor_height(cx, cy))
            h = 2.0 + 3.0 * rng.random()
            weeds0.append((cx, cy, z)), weeds1.append((cx + rng.normal(0, 0.5), cy + rng.normal(0, 0.5), z + h))
    b.add(S.beams(np.array(weeds0), np.array(weeds1), 0.12, 0.04), color=(50, 100, 40), object="sea floor")


def _anchor(b: SceneBuilder, at: np.ndarray) -> None:
    """A stockless (Hall) anchor lying on the floor, shank pointing at the ship (-x)."""
    grey = (60, 60, 62)
    parts = [S.box((0.4, 0.35, 3.6), (0.0, 0.0, 1.8))]  # shank along local +z
    parts.append(S.box((1.9, 0.6, 0.5), (0.0, 0.0, 0.0)))  # crown
    for sx in (-1, 1):
        tri = np.array([[sx * 0.5, 0.0, 0.0], [sx * 1.2, 0.0, 0.2], [sx * 0.75, 0.0, 1.9]])
        parts.append(S.loft([tri - (0, 0.28, 0), tri + (0, 0.28, 0)]))  # flukes
        parts.append(S.moved(S.cone(0.28, 0.5, (0, 0, 0), 12), None, (sx * 0.75, 0.0, 1.85)))  # tips
    parts.append(S.torus(0.35, 0.08, (0.0, 0.0, 3.95), S.rot_x(np.pi / 2), sections=(20, 8)))  # shackle
    R = S.rot_y(-np.pi / 2 + 0.12) @ S.rot_z(np.pi / 2)  # lying: shank -> -x, flukes spread along y
    z = float(_floor_height(at[0], at[1])) + 0.35
    for p in parts:  # the pieces overlap: one closed part each
        b.add(S.moved(p, R, (at[0], at[1], z)), color=grey, object="anchor", solid=True)


def _chain(b: SceneBuilder, anchor_at: np.ndarray) -> None:
    """Stud-less chain links from the port hawse pipe, hanging in a curve to the floor, then lying
    on the sand up to the anchor's ring."""
    hawse = np.array([24.0, -(_halfwidth_at(24.0) + 0.3), 2.6])
    ring = np.array([anchor_at[0] - 3.9, anchor_at[1], float(_floor_height(anchor_at[0] - 3.9, anchor_at[1])) + 0.75])
    touch = np.array([33.0, -12.0, 0.0])
    touch[2] = float(_floor_height(touch[0], touch[1])) + 0.2
    # hanging part: a sagging curve (quadratic Bezier) from the hawse to the touch-down point
    ctrl = np.array([28.0, -7.5, -16.0])
    tt = np.linspace(0, 1, 400)[:, None]
    hang = (1 - tt) ** 2 * hawse + 2 * tt * (1 - tt) * ctrl + tt ** 2 * touch
    lie = touch + np.linspace(0, 1, 100)[:, None] * (ring - touch)
    path = np.concatenate([hang, lie[1:]])
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    pitch = 0.42
    links = []
    for k, s in enumerate(np.arange(0.2, arc[-1] - 0.2, pitch)):
        p = np.array([np.interp(s, arc, path[:, i]) for i in range(3)])
        q = np.array([np.interp(s + 0.01, arc, path[:, i]) for i in range(3)])
        d = (q - p) / np.linalg.norm(q - p)
        side = np.cross(d, [0.0, 0.0, 1.0])
        side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([0.0, 1.0, 0.0])
        up = np.cross(side, d)
        n = up if k % 2 == 0 else side  # alternate link planes
        Rm = np.stack([d, np.cross(n, d), n], 1)
        links.append(S.torus(0.1, 0.045, p, Rm, stretch=1.9, sections=(12, 6)))
    b.add(S.combine(links), color=(70, 62, 55), object="anchor chain")
