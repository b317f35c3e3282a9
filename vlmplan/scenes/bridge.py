"""Bridge: a 120 m steel Warren-truss road bridge on two concrete river piers and two abutments,
over a river flowing along -y between grassy banks; a truck and cars on the deck, a tugboat on
the river. Water surface at z = 0, deck top at z = 10."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from ..scene import Scene
from . import _shapes as S
from . import _textures as T
from .builder import SceneBuilder

DECK_Z = 10.0  # road surface
HALF_L = 60.0  # deck from x = -60 to 60
HALF_W = 5.0  # deck from y = -5 to 5
TRUSS_H = 8.0
PIERS = {"west pier": -20.0, "east pier": 20.0}
STEEL = (62, 104, 80)

REQUESTS = (
    "first fly over the bridge, then look at the west pier from the front",
    "go around the east pier and then check the truck",
    "fly over the river, then inspect the steel truss, and finally look at the boat from the front",
)


def build() -> Scene:
    b = SceneBuilder("bridge")
    _terrain_and_river(b)
    _deck(b)
    _truss(b)
    for name, x in PIERS.items():
        _pier(b, name, x)
    _truck(b, x=-12.0, y=-2.2)
    _car(b, (18.0, 2.2), (30, 70, 160), np.pi)
    _car(b, (34.0, -2.2), (200, 200, 205), 0.0)
    _tugboat(b, (12.0, -28.0))
    _trees(b)
    b.annotate("bridge", aliases=("truss bridge", "steel bridge", "road bridge", "steel truss", "truss", "deck",
                                  "bridge deck", "road"))
    b.annotate("west pier", aliases=("first pier", "left pier", "pier", "concrete pier", "west pillar"), front=(0, 1, 0))
    b.annotate("east pier", aliases=("second pier", "right pier", "east pillar"), front=(0, 1, 0))
    b.annotate("river", aliases=("water", "river water", "stream"))
    b.annotate("truck", aliases=("lorry", "yellow truck", "truck on the bridge", "semi truck"), front=(1, 0, 0))
    b.annotate("boat", aliases=("tugboat", "tug", "tug boat", "river boat"), front=(0, -1, 0))
    return b.build(
        requests=REQUESTS,
        flight_bounds=np.array([[-75.0, -50.0, 1.0], [75.0, 50.0, 32.0]]),
        water_level=0.0,
        description="steel truss road bridge on concrete piers over a river",
    )


def _bank_height(x: np.ndarray) -> np.ndarray:
    """Terrain height across the valley: river bed at -4, banks rising to +8.5 beyond |x| = 50."""
    t = np.clip((np.abs(x) - 34.0) / 16.0, 0.0, 1.0)
    return -4.0 + 12.5 * (3 * t ** 2 - 2 * t ** 3)


def _terrain_and_river(b: SceneBuilder) -> None:
    x = np.linspace(-75.0, 75.0, 121)
    y = np.linspace(-50.0, 50.0, 81)
    X, Y = np.meshgrid(x, y)
    n = T.smooth_noise(81, 121, 10, 31)
    Z = _bank_height(X + 3.0 * np.sin(Y / 17.0)) + 0.6 * (n - 0.5) * (np.abs(X) > 36)
    terr = S.heightfield(x, y, Z, base=-8.0)
    c = S.face_centroids(terr)
    col = np.where((c[:, 2] > 0.6)[:, None], np.array([78, 128, 58]), np.array([140, 125, 95])).astype(np.uint8)
    col[c[:, 2] > 4.0] = (70, 118, 52)
    rng = np.random.default_rng(32)
    col = np.clip(col.astype(int) + rng.integers(-8, 9, (len(col), 1)), 0, 255).astype(np.uint8)
    b.add(terr, color=col, solid=True)
    m, uv = S.textured_box((100.0, 100.0, 4.0), (0.0, 0.0, -2.0))
    b.add(m, texture=T.water(384, 384, seed=33, base=(45, 90, 95)), uv=uv, object="river", solid=True)
    # abutments on the banks
    for sx in (-1, 1):
        b.add(S.box((8.0, 12.0, 6.0), (sx * 56.0, 0.0, DECK_Z - 1.0 - 3.0)), color=(175, 172, 165), object="bridge")


def _road_texture(ppm: int = 8) -> np.ndarray:
    W, H = int(2 * HALF_L * ppm), int(2 * HALF_W * ppm)
    img = np.asarray(Image.fromarray(T.noisy(W, H, (70, 70, 72), 0.08, seed=34, cells=60)[::-1]))
    im = Image.fromarray(img.copy())
    d = ImageDraw.Draw(im)
    cy = H // 2
    for x in range(0, W, 9 * ppm):
        d.rectangle([x, cy - 1, x + 4 * ppm, cy + 1], fill=(240, 240, 240))
    for yy in (int(1.1 * ppm), H - int(1.1 * ppm)):
        d.rectangle([0, yy - 1, W, yy + 1], fill=(240, 240, 240))
    d.rectangle([0, 0, W, ppm - 1], fill=(160, 158, 150))  # sidewalks
    d.rectangle([0, H - ppm, W, H], fill=(160, 158, 150))
    return T.as_texture(im)


def _deck(b: SceneBuilder) -> None:
    m, uv = S.textured_box((2 * HALF_L, 2 * HALF_W, 1.0), (0.0, 0.0, DECK_Z - 0.5),
                           uv_rect={k: (0.0, 0.0, 1.0, 0.08) for k in ("+x", "-x", "+y", "-y", "-z")})
    b.add(m, texture=_road_texture(), uv=uv, object="bridge", solid=True)
    # floor beams under the deck and curbs and railings on it
    xs = np.arange(-HALF_L + 3.0, HALF_L, 6.0)
    b.add(S.boxes(np.stack([xs, np.zeros_like(xs), np.full_like(xs, DECK_Z - 1.4)], 1), (0.5, 2 * HALF_W + 1.0, 0.8)),
          color=STEEL, object="bridge")
    for sy in (-1, 1):
        b.add(S.box((2 * HALF_L, 0.3, 0.25), (0.0, sy * (HALF_W - 1.0), DECK_Z + 0.125)), color=(185, 183, 175),
              object="bridge")
        posts = np.stack([np.arange(-HALF_L + 1, HALF_L, 2.0), np.full(60, sy * (HALF_W - 0.15)),
                          np.full(60, DECK_Z + 0.5)], 1)
        b.add(S.boxes(posts, (0.08, 0.08, 1.0)), color=(200, 200, 200), object="bridge")
        b.add(S.box((2 * HALF_L, 0.08, 0.08), (0.0, sy * (HALF_W - 0.15), DECK_Z + 1.0)), color=(200, 200, 200),
              object="bridge")
        # lamp posts
        for x in (-30.0, 0.0, 30.0):
            yy = sy * (HALF_W - 0.5)
            b.add(S.cylinder(0.08, (x, yy, DECK_Z), (x, yy, DECK_Z + 6.0), 8), color=(60, 60, 60), object="bridge")
            b.add(S.box((0.9, 0.3, 0.15), (x, yy - sy * 0.4, DECK_Z + 6.0)), color=(240, 235, 200), object="bridge")


def _truss(b: SceneBuilder) -> None:
    """Two Warren trusses with verticals (6 m panels), top lateral bracing and portal frames."""
    panel = 6.0
    xs = np.arange(-HALF_L, HALF_L + 0.1, panel)  # 21 nodes
    zb, zt = DECK_Z - 0.3, DECK_Z + TRUSS_H
    p0, p1 = [], []
    gus = []
    for sy in (-1, 1):
        y = sy * (HALF_W + 0.3)
        bot = [(x, y, zb) for x in xs]
        top = [(x, y, zt) for x in xs[1:-1]]
        p0 += bot[:-1] + top[:-1]
        p1 += bot[1:] + top[1:]
        p0.append(bot[0]), p1.append(top[0])  # inclined end posts
        p0.append(bot[-1]), p1.append(top[-1])
        for k in range(1, len(xs) - 1):
            p0.append(bot[k]), p1.append(top[k - 1])  # verticals
        for k in range(1, len(xs) - 2):  # Warren diagonals
            if k % 2 == 1:
                p0.append(bot[k + 1]), p1.append(top[k - 1])
            else:
                p0.append(bot[k]), p1.append(top[k])
        gus += bot + top
    p0, p1 = np.array(p0), np.array(p1)
    b.add(S.beams(p0, p1, 0.55, 0.45), color=STEEL, object="bridge")
    # top struts and X bracing between the two trusses
    tx = xs[1:-1]
    a = np.stack([tx, np.full_like(tx, -(HALF_W + 0.3)), np.full_like(tx, zt)], 1)
    c = a * np.array([1, -1, 1])
    b.add(S.beams(a, c, 0.35), color=STEEL, object="bridge")
    xa, xb = tx[:-1], tx[1:]
    q0 = np.concatenate([np.stack([xa, np.full_like(xa, -HALF_W), np.full_like(xa, zt + 0.3)], 1),
                         np.stack([xa, np.full_like(xa, HALF_W), np.full_like(xa, zt + 0.3)], 1)])
    q1 = np.concatenate([np.stack([xb, np.full_like(xb, HALF_W), np.full_like(xb, zt + 0.3)], 1),
                         np.stack([xb, np.full_like(xb, -HALF_W), np.full_like(xb, zt + 0.3)], 1)])
    b.add(S.beams(q0, q1, 0.18), color=STEEL, object="bridge")
    # portal knee braces at both ends
    for x in (tx[0], tx[-1]):
        pk0 = np.array([[x, -HALF_W, zt - 1.5], [x, HALF_W, zt - 1.5]])
        pk1 = np.array([[x, -HALF_W + 1.5, zt], [x, HALF_W - 1.5, zt]])
        b.add(S.beams(pk0, pk1, 0.3), color=STEEL, object="bridge")
    b.add(S.boxes(np.array(gus), (0.9, 0.62, 0.9)), color=tuple(int(v * 0.85) for v in STEEL), object="bridge")


def _pier(b: SceneBuilder, name: str, x: float) -> None:
    """Concrete pier: a footing, a shaft with pointed cutwaters up- and downstream, a cap."""
    b.add(S.box((6.0, 14.0, 1.5), (x, 0.0, -4.0)), color=(150, 145, 135), object=name)
    half_len, half_w = 5.5, 1.6
    # footprint: a rectangle with pointed noses (cutwaters) at +-y
    poly = np.array([[half_w, -half_len + 1.8], [half_w, half_len - 1.8], [0.0, half_len],
                     [-half_w, half_len - 1.8], [-half_w, -half_len + 1.8], [0.0, -half_len]])
    shaft = S.prism(poly + (x, 0.0), -3.3, DECK_Z - 2.6)
    col = S.colors_by_height(shaft, [(0.4, (95, 100, 92)), (1.0, (120, 120, 112)), (99, (178, 175, 168))])
    b.add(shaft, color=col, object=name)
    b.add(S.box((3.6, 12.0, 0.9), (x, 0.0, DECK_Z - 2.6 + 0.45)), color=(185, 182, 175), object=name)
    b.add(S.boxes(np.array([[x, -4.0, DECK_Z - 1.9], [x, 4.0, DECK_Z - 1.9]]), (1.0, 1.0, 0.5)), color=(60, 60, 60),
          object=name)  # bearings


def _wheels(centers: np.ndarray, r: float, w: float, yaw: float) -> S.Mesh:
    axis = np.array([-np.sin(yaw), np.cos(yaw), 0.0]) * w / 2
    return S.combine([S.cylinder(r, c - axis, c + axis, 16) for c in centers])


def _truck(b: SceneBuilder, x: float, y: float) -> None:
    """A yellow semi truck heading +x: cab, white box trailer with a sign, ten wheels."""
    z = DECK_Z
    b.add(S.box((2.2, 2.4, 2.6), (x + 6.0, y, z + 0.55 + 1.3)), color=(245, 190, 20), object="truck")
    b.add(S.box((0.05, 2.0, 1.0), (x + 7.12, y, z + 2.5)), color=(40, 50, 60), object="truck")  # windscreen
    b.add(S.box((0.3, 2.3, 0.5), (x + 7.15, y, z + 0.9)), color=(60, 60, 60), object="truck")  # bumper
    b.add(S.box((1.0, 2.2, 0.5), (x + 4.5, y, z + 0.9)), color=(60, 60, 60), object="truck")  # chassis
    m, uv = S.textured_box((9.5, 2.5, 3.0), (x, y, z + 1.1 + 1.5), uv_rect={"+x": (0, 0, 0.01, 0.01), "-x": (0, 0, 0.01, 0.01),
                                                                       "+z": (0, 0, 0.01, 0.01), "-z": (0, 0, 0.01, 0.01)})
    b.add(m, texture=T.sign("DRONE FREIGHT", 512, 160, fg=(200, 30, 30), bg=(245, 245, 245)), uv=uv, object="truck",
          solid=True)
    wx = np.array([x + 6.2, x + 4.0, x + 2.9, x - 3.0, x - 4.1])
    cs = np.array([(wx_, y + sy * 0.95, z + 0.5) for wx_ in wx for sy in (-1, 1)])
    b.add(_wheels(cs, 0.5, 0.35, 0.0), color=(25, 25, 25), object="truck")


def _car(b: SceneBuilder, xy, color, yaw: float) -> None:
    x, y = xy
    z = DECK_Z
    b.add(S.box((4.4, 1.8, 0.75), (x, y, z + 0.75), yaw), color=color)
    f = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    b.add(S.box((2.3, 1.6, 0.6), np.array([x, y, z + 1.42]) - 0.2 * f, yaw), color=(50, 60, 75))
    l = np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    cs = np.array([np.array([x, y, z + 0.34]) + sf * 1.4 * f + sl * 0.85 * l for sf in (-1, 1) for sl in (-1, 1)])
    b.add(_wheels(cs, 0.34, 0.25, yaw), color=(25, 25, 25))


def _tugboat(b: SceneBuilder, xy) -> None:
    x, y = xy
    L, B = 12.0, 4.6
    hw = lambda s: 0.5 * B * np.clip(1 - np.clip((s - 0.5) / 0.5, 0, 1) ** 2, 0, 1) ** 0.6
    h = S.hull(L, hw, lambda s: -1.3 + 0.8 * s ** 3, lambda s: 1.2 + 0.6 * s ** 2, x0=-L / 2, n_stations=30,
               n_bottom=12, fullness=2.6, z_levels=(0.0, 0.9))
    h = S.moved(h, S.rot_z(-np.pi / 2), (x, y, 0.0))  # bow downstream (-y)
    b.add(h, color=S.colors_by_height(h, [(0.0, (150, 40, 30)), (0.9, (25, 25, 25)), (9, (200, 40, 30))]), object="boat")
    b.add(S.box((3.2, 4.5, 2.2), (x, y + 0.5, 2.5)), color=(240, 240, 235), object="boat")
    b.add(S.box((2.6, 2.6, 1.2), (x, y - 0.3, 4.2)), color=(240, 240, 235), object="boat")
    b.add(S.box((2.7, 0.05, 0.6), (x, y - 1.62, 4.3)), color=(30, 40, 55), object="boat")
    b.add(S.cylinder(0.35, (x, y + 1.6, 3.6), (x, y + 1.6, 6.0), 14), color=(30, 30, 30), object="boat")  # funnel
    b.add(S.cylinder(0.36, (x, y + 1.6, 5.0), (x, y + 1.6, 5.5), 14), color=(200, 40, 30), object="boat")


def _trees(b: SceneBuilder) -> None:
    rng = np.random.default_rng(35)
    trunks, crowns = [], []
    for k in range(26):
        sx = 1 if k % 2 else -1
        x = sx * (54.0 + 18.0 * rng.random())
        y = -48.0 + 96.0 * rng.random()
        if abs(y) < 10.0:
            continue
        z = float(_bank_height(np.array([x + 3.0 * np.sin(y / 17.0)]))[0]) - 0.3
        h = 5.0 + 4.0 * rng.random()
        trunks.append(S.cylinder(0.25, (x, y, z), (x, y, z + h * 0.5), 8))
        crowns.append(S.sphere(h * 0.32, (x, y, z + h * 0.72), 1, scale=(1.0, 1.0, 1.2)))
    b.add(S.combine(trunks), color=(95, 70, 45))
    b.add(S.combine(crowns), color=(50, 105, 45))
