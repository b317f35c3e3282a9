"""Harbour: water, a concrete quay with a brick warehouse and a US flag on a pole, a wooden pier
with a red fishing boat moored alongside, a white sailboat and a red-and-white lighthouse on a
rocky islet. About 120 x 80 m, water surface at z = 0, quay top at z = 2."""

from __future__ import annotations

import numpy as np

from ..scene import Scene
from . import _shapes as S
from . import _textures as T
from .builder import SceneBuilder

QUAY_Z = 2.0
QUAY_Y = 22.0  # quay wall (water side)

REQUESTS = (
    "first check the American flag, then fly over the boat, and finally look at the lighthouse from the front",
    "go around the lighthouse, then fly over the pier and check the sailboat",
    "look at the warehouse from the front and then fly over the boat",
)


def build() -> Scene:
    b = SceneBuilder("harbor")
    _water_and_quay(b)
    _warehouse(b)
    _flag(b)
    _pier(b)
    _fishing_boat(b)
    _sailboat(b)
    _lighthouse(b)
    b.annotate("water", aliases=("sea", "harbor water", "harbour water", "harbor basin", "harbour"))
    b.annotate("warehouse", aliases=("harbor building", "harbour building", "boathouse", "brick building",
                                     "shed", "warehouse door"), front=(0, -1, 0))
    b.annotate("flag", aliases=("american flag", "us flag", "u.s. flag", "stars and stripes", "flag pole",
                                "flagpole", "flag on the pole"), front=(0, -1, 0))
    b.annotate("pier", aliases=("dock", "jetty", "wooden pier", "boardwalk", "wharf"))
    b.annotate("boat", aliases=("fishing boat", "red boat", "trawler", "ship", "vessel", "harbor with boat",
                                "moored boat"), front=(0, -1, 0))
    b.annotate("sailboat", aliases=("sailing boat", "sail boat", "yacht", "white boat", "sailing yacht"),
               front=(1, 0, 0))
    b.annotate("lighthouse", aliases=("light house", "lighthouse tower", "beacon", "red and white tower",
                                      "lighthouse door"), front=(0, 1, 0))
    return b.build(
        requests=REQUESTS,
        flight_bounds=np.array([[-60.0, -40.0, 1.0], [60.0, 40.0, 40.0]]),
        water_level=0.0,
        home=(10.0, 30.0, 5.0),  # take-off pad on the quay, 3 m up
        description="harbour with water, a pier, boats, a US flag on a pole and a lighthouse",
    )


def _water_and_quay(b: SceneBuilder) -> None:
    m, uv = S.textured_box((120.0, 62.0 + 0.0, 3.0), (0.0, -40.0 + 31.0, -1.5))
    b.add(m, texture=T.water(512, 288, seed=1), uv=uv, object="water", solid=True)
    # quay: a concrete block along the north edge, its wall facing the water
    m, uv = S.textured_box((120.0, 18.0, 5.0), (0.0, 31.0, QUAY_Z - 2.5))
    b.add(m, texture=T.noisy(384, 96, (150, 148, 140), 0.12, seed=2), uv=uv, solid=True)
    # a yellow safety line and bollards along the edge, black rubber fenders on the wall
    b.add(S.box((120.0, 0.25, 0.02), (0.0, QUAY_Y + 0.6, QUAY_Z + 0.01)), color=(230, 190, 30))
    xs = np.arange(-56.0, 57.0, 8.0)
    bol = S.combine([S.cylinder(0.22, (x, QUAY_Y + 0.5, QUAY_Z), (x, QUAY_Y + 0.5, QUAY_Z + 0.55), 12)
                     for x in xs])
    b.add(bol, color=(40, 40, 42))
    fend = S.combine([S.torus(0.45, 0.18, (x + 4, QUAY_Y - 0.2, 0.9), S.rot_x(np.pi / 2)) for x in xs[:-1]])
    b.add(fend, color=(25, 25, 25))
    # shipping containers and a lamp post on the quay (unlabelled scenery)
    for k, (x, y, col, yaw) in enumerate(((28.0, 33.0, (30, 90, 160), 0.0), (28.0, 33.0, (180, 60, 30), 0.0),
                                          (38.0, 35.5, (40, 130, 70), 0.0), (48.0, 30.0, (200, 150, 30), 0.3))):
        z = QUAY_Z + 1.3 + (2.6 if k == 1 else 0.0)
        _container(b, (x, y, z), col, yaw, seed=k)
    b.add(S.cylinder(0.12, (8.0, QUAY_Y + 1.5, QUAY_Z), (8.0, QUAY_Y + 1.5, QUAY_Z + 6.0), 10), color=(60, 60, 65))
    b.add(S.box((1.2, 0.35, 0.25), (8.0, QUAY_Y + 1.1, QUAY_Z + 6.0)), color=(230, 230, 200))


def _container(b: SceneBuilder, center, color, yaw, seed) -> None:
    """A 6 m shipping container with corrugated sides (ribs) and door bars."""
    cx, cy, cz = center
    b.add(S.box((6.06, 2.44, 2.59), center, yaw), color=color)
    c, s = np.cos(yaw), np.sin(yaw)
    ribs = []
    for t in np.linspace(-2.8, 2.8, 15):
        for side in (-1, 1):
            ribs.append((cx + c * t - s * side * 1.25, cy + s * t + c * side * 1.25, cz))
    darker = tuple(int(0.8 * v) for v in color)
    b.add(S.boxes(np.array(ribs), (0.12, 0.06, 2.45), yaw), color=darker)


def _warehouse(b: SceneBuilder) -> None:
    x0, x1, y0, y1, h = -52.0, -26.0, 26.0, 38.0, 8.0
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    m, uv = S.textured_box((x1 - x0, y1 - y0, h), (cx, cy, QUAY_Z + h / 2))
    b.add(m, texture=T.brick(512, 256, 40, 30, seed=3), uv=uv, object="warehouse", solid=True)
    b.add(S.gable_roof(x0, x1, y0, y1, QUAY_Z + h, QUAY_Z + h + 3.5), color=(70, 100, 90), object="warehouse")
    # big sliding door on the water side, with a sign above it
    m, uv = S.textured_box((5.0, 0.2, 5.0), (cx, y0 - 0.1, QUAY_Z + 2.5))
    b.add(m, texture=T.planks(128, 128, 12, seed=4, base=(90, 60, 35), vertical=True), uv=uv,
          object="warehouse", solid=True)
    b.add(S.boxes(np.array([[cx - 2.6, y0 - 0.15, QUAY_Z + 2.6], [cx + 2.6, y0 - 0.15, QUAY_Z + 2.6]]),
                  (0.2, 0.3, 5.2)), color=(50, 50, 50), object="warehouse")
    m, uv = S.quad((cx, y0 - 0.02, QUAY_Z + 6.4), (7.0, 0.0, 0.0), (0.0, 0.0, 1.2))
    b.add(m, texture=T.sign("HARBOR", 420, 72, fg=(255, 255, 255), bg=(20, 50, 110)), uv=uv,
          object="warehouse", solid=False)
    for xa, xb in ((x0 + 1.5, cx - 3.5), (cx + 3.5, x1 - 1.5)):
        n = 3
        sp = (xb - xa - 1.6) / (n - 1)
        fr, pa = S.window_grid((xa + 0.8, y0, QUAY_Z + 2.2), (1, 0, 0), (0, -1, 0), n, 2, (sp, 3.4), (1.6, 1.8))
        b.add(fr, color=(235, 235, 230), object="warehouse")
        b.add(pa, color=(50, 70, 90), object="warehouse")


def _flag(b: SceneBuilder) -> None:
    x, y = -4.0, QUAY_Y + 4.0
    b.add(S.box((1.4, 1.4, 0.5), (x, y, QUAY_Z + 0.25)), color=(170, 165, 155), object="flag")
    b.add(S.cylinder(0.09, (x, y, QUAY_Z + 0.5), (x, y, QUAY_Z + 12.0), 16), color=(235, 235, 235), object="flag")
    b.add(S.sphere(0.2, (x, y, QUAY_Z + 12.15), 2), color=(212, 175, 55), object="flag")
    m, uv = S.flag_sheet(4.6, 2.42, (x + 0.1, y, QUAY_Z + 11.8), amplitude=0.15)
    b.add(m, texture=T.us_flag(260), uv=uv, object="flag", solid=True)


def _pier(b: SceneBuilder) -> None:
    x0, x1, ya, yb = 12.0, 18.0, -12.0, QUAY_Y + 0.5
    m, uv = S.textured_box((x1 - x0, yb - ya, 0.4), (0.5 * (x0 + x1), 0.5 * (ya + yb), QUAY_Z - 0.2))
    b.add(m, texture=T.planks(96, 1024, 110, seed=5, base=(150, 112, 72)), uv=uv, object="pier", solid=True)
    ys = np.arange(ya + 0.3, yb - 1.0, 3.4)
    piles = S.combine([S.cylinder(0.22, (x, y, -2.0), (x, y, QUAY_Z + 0.7), 10)
                       for y in ys for x in (x0 + 0.25, x1 - 0.25)])
    b.add(piles, color=(95, 70, 45), object="pier")
    # a rail along the west side (the boat moors on the east side)
    b.add(S.box((0.12, yb - ya, 0.12), (x0 + 0.25, 0.5 * (ya + yb), QUAY_Z + 1.0)), color=(110, 80, 50), object="pier")
    b.add(S.cylinder(0.1, (x1 - 0.6, ya + 0.6, QUAY_Z), (x1 - 0.6, ya + 0.6, QUAY_Z + 3.5), 10),
          color=(60, 60, 60), object="pier")
    b.add(S.sphere(0.25, (x1 - 0.6, ya + 0.6, QUAY_Z + 3.6), 1), color=(250, 240, 180), object="pier")
    # mooring lines to the boat
    b.add(S.beams(np.array([[x1 - 0.25, -6.0, QUAY_Z + 0.7], [x1 - 0.25, 5.5, QUAY_Z + 0.7]]),
                  np.array([[20.5, -4.5, 1.9], [20.5, 4.0, 1.9]]), 0.05), color=(220, 210, 170), object="pier")


def _fishing_boat(b: SceneBuilder) -> None:
    L, B = 15.0, 4.6
    xc = 21.0
    hw = lambda s: 0.5 * B * np.clip(1 - np.clip((s - 0.55) / 0.45, 0, 1) ** 2.2, 0, 1) ** 0.6 * (0.85 + 0.15 * np.sqrt(s))
    keel = lambda s: -1.4 + 1.0 * np.clip((s - 0.75) / 0.25, 0, 1) ** 2
    deck = lambda s: 1.3 + 0.9 * s ** 3
    h = S.hull(L, hw, keel, deck, x0=-L / 2, n_stations=36, n_bottom=14, fullness=3.0, z_levels=(-0.15, 0.2))
    h = S.moved(h, S.rot_z(-np.pi / 2), (xc, 0.5, 0.0))  # bow towards -y (seaward)
    col = S.colors_by_height(h, [(-0.15, (120, 30, 25)), (0.2, (240, 240, 240)), (9.0, (190, 35, 30))])
    b.add(h, color=col, object="boat")
    # wheelhouse with a band of dark windows, a roof, a mast with a radar and lights
    b.add(S.box((3.0, 3.6, 2.2), (xc, 1.5, 2.4)), color=(245, 245, 240), object="boat")
    b.add(S.box((3.4, 4.0, 0.15), (xc, 1.5, 3.58)), color=(60, 90, 140), object="boat")
    win = np.array([[xc, 1.5 - 1.81, 2.9], [xc - 1.51, 0.6, 2.9], [xc + 1.51, 0.6, 2.9],
                    [xc - 1.51, 2.4, 2.9], [xc + 1.51, 2.4, 2.9]])
    ext = np.array([[2.4, 0.04, 0.8], [0.04, 1.4, 0.8], [0.04, 1.4, 0.8], [0.04, 1.4, 0.8], [0.04, 1.4, 0.8]])
    b.add(S.combine([S.box(e, c) for c, e in zip(win, ext)]), color=(30, 40, 55), object="boat")
    b.add(S.cylinder(0.1, (xc, 2.2, 3.6), (xc, 2.2, 8.0), 10), color=(230, 230, 230), object="boat")
    b.add(S.box((1.4, 0.25, 0.12), (xc, 2.2, 6.8)), color=(40, 40, 40), object="boat")
    b.add(S.box((1.0, 0.2, 0.08), (xc, 2.2, 7.6)), color=(200, 200, 200), object="boat")
    # A-frame gantry at the stern and a lifebuoy on the wheelhouse
    sy = 0.5 + L / 2 - 0.6
    p0 = np.array([[xc - 1.9, sy, 1.6], [xc + 1.9, sy, 1.6]])
    p1 = np.array([[xc - 1.2, sy - 0.5, 5.2], [xc + 1.2, sy - 0.5, 5.2]])
    b.add(S.beams(p0, p1, 0.18), color=(230, 120, 30), object="boat")
    b.add(S.beams(p1[:1], p1[1:], 0.2), color=(230, 120, 30), object="boat")
    b.add(S.torus(0.35, 0.08, (xc + 1.58, 1.5, 2.4), S.rot_y(np.pi / 2)), color=(250, 90, 20), object="boat")


def _sailboat(b: SceneBuilder) -> None:
    L, B = 10.0, 3.2
    xc, yc = -14.0, -6.0
    hw = lambda s: 0.5 * B * np.clip(1 - np.clip((s - 0.45) / 0.55, 0, 1) ** 2, 0, 1) ** 0.55 * (0.75 + 0.25 * np.sqrt(s))
    keel = lambda s: -0.6 + 0.45 * s ** 2
    deck = lambda s: 0.8 + 0.3 * s ** 2
    h = S.hull(L, hw, keel, deck, x0=xc - L / 2, n_stations=30, n_bottom=12, fullness=2.4,
               z_levels=(-0.1, 0.35, 0.5))
    h = S.moved(h, t=(0.0, yc, 0.0))
    col = S.colors_by_height(h, [(-0.1, (30, 40, 80)), (0.35, (250, 250, 250)), (0.5, (20, 60, 150)),
                                 (9.0, (250, 250, 250))])
    b.add(h, color=col, object="sailboat")
    b.add(S.box((2.6, 1.8, 0.6), (xc - 0.2, yc, 1.05)), color=(235, 230, 215), object="sailboat")
    mx = xc + 0.8
    b.add(S.cylinder(0.08, (mx, yc, 0.9), (mx, yc, 13.5), 10), color=(200, 200, 205), object="sailboat")
    b.add(S.cylinder(0.06, (mx, yc, 2.2), (xc - 3.8, yc, 2.2), 8), color=(200, 200, 205), object="sailboat")
    main = np.array([[mx - 0.1, yc, 2.3], [xc - 3.7, yc, 2.3], [mx - 0.1, yc, 13.2]])
    jib = np.array([[mx + 0.15, yc, 1.3], [xc + L / 2 - 0.3, yc, 1.2], [mx + 0.15, yc, 12.0]])
    for tri in (main, jib):
        b.add(S.loft([tri - (0, 0.02, 0), tri + (0, 0.02, 0)]), color=(248, 248, 245), object="sailboat")
    b.add(S.beams(np.array([[mx, yc, 13.4]]), np.array([[xc + L / 2 - 0.2, yc, 1.0]]), 0.03),
          color=(90, 90, 90), object="sailboat")


def _lighthouse(b: SceneBuilder) -> None:
    cx, cy = 40.0, -24.0
    # rocky islet and a concrete plinth
    rng = np.random.default_rng(7)
    for k in range(14):  # overlapping boulders: one part each, so each is a closed solid of its own
        a = 2 * np.pi * k / 14 + rng.normal(0, 0.15)
        r = 6.0 + rng.normal(0, 0.8)
        rk = S.rock(2.2 + rng.random() * 1.4, (cx + r * np.cos(a), cy + r * np.sin(a), -0.3), seed=100 + k)
        b.add(rk, color=(105, 100, 92), solid=True)
    b.add(S.frustum(6.5, 5.6, -1.0, 2.5, (cx, cy), 40), color=(165, 160, 150), object="lighthouse")
    # tapering tower with red and white bands (rings at every band edge keep them crisp)
    z = np.linspace(2.5, 20.0, 9)
    r = 2.7 + (1.8 - 2.7) * (z - 2.5) / 17.5
    tower = S.loft([S.circle(ri, zi, (cx, cy), 40) for ri, zi in zip(r, z)])
    col = S.colors_by_height(tower, [(z[1], (200, 30, 35)), (z[2], (250, 250, 250)), (z[3], (200, 30, 35)),
                                     (z[4], (250, 250, 250)), (z[5], (200, 30, 35)), (z[6], (250, 250, 250)),
                                     (z[7], (200, 30, 35)), (z[8] - 0.01, (250, 250, 250)), (99, (250, 250, 250))])
    b.add(tower, color=col, object="lighthouse")
    # gallery deck, railing, lantern room (glass + mullions), red cap, ventilator ball
    b.add(S.frustum(2.7, 2.7, 20.0, 20.4, (cx, cy), 40), color=(40, 40, 40), object="lighthouse")
    posts = np.stack([S.circle(2.55, 20.4, (cx, cy), 24), S.circle(2.55, 21.4, (cx, cy), 24)], 1)
    b.add(S.beams(posts[:, 0], posts[:, 1], 0.06), color=(30, 30, 30), object="lighthouse")
    b.add(S.torus(2.55, 0.05, (cx, cy, 21.4), sections=(48, 6)), color=(30, 30, 30), object="lighthouse")
    b.add(S.frustum(1.35, 1.35, 20.4, 23.0, (cx, cy), 24), color=(250, 235, 150), object="lighthouse")
    mull = np.stack([S.circle(1.4, 20.4, (cx, cy), 8), S.circle(1.4, 23.0, (cx, cy), 8)], 1)
    b.add(S.beams(mull[:, 0], mull[:, 1], 0.1), color=(30, 30, 30), object="lighthouse")
    b.add(S.cone(1.75, 1.9, (cx, cy, 23.0), 32), color=(190, 25, 30), object="lighthouse")
    b.add(S.sphere(0.3, (cx, cy, 25.0), 1), color=(30, 30, 30), object="lighthouse")
    # door (north side, facing the quay) with a frame and a lamp, plus small windows up the tower
    b.add(S.box((1.4, 0.5, 2.6), (cx, cy + 2.65, 3.8)), color=(235, 235, 230), object="lighthouse")
    b.add(S.box((1.0, 0.2, 2.2), (cx, cy + 2.88, 3.6)), color=(30, 80, 50), object="lighthouse")
    b.add(S.sphere(0.06, (cx + 0.35, cy + 3.0, 3.6), 1), color=(200, 170, 60), object="lighthouse")
    for zw, ang in ((8.0, np.pi / 2), (12.5, np.pi / 2 + 0.4), (16.5, np.pi / 2)):
        rr = 2.7 + (1.8 - 2.7) * (zw - 2.5) / 17.5
        b.add(S.box((0.12, 0.6, 0.9), (cx + rr * np.cos(ang), cy + rr * np.sin(ang), zw), yaw=ang),
              color=(30, 35, 45), object="lighthouse")
