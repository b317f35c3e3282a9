"""Football stadium: a grass pitch with markings, two goals with nets, a two-tier bowl of seats
(open to the sky, canopies over the long sides), four floodlight masts and a scoreboard. About
150 x 114 m, stands 19 m high, the ground at z = 0."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from ..scene import Scene
from . import _shapes as S
from . import _textures as T
from .builder import SceneBuilder

PITCH = (105.0, 68.0)
FIELD = (110.0, 74.0)  # grass slab, pitch plus run-off
INNER = (56.0, 38.0, 16.0)  # stands' inner edge: half x, half y, corner radius
DEPTH = 19.5  # stands, inner edge to outer wall

REQUESTS = (
    "fly inside the stadium and look at the goal from the front",
    "first fly over the field, then check the scoreboard, and finally go around the stadium",
    "look at the away goal from the front, then fly over the field",
)


def build() -> Scene:
    b = SceneBuilder("stadium")
    m, uv = S.textured_box((180.0, 140.0, 0.3), (0.0, 0.0, -0.15))
    b.add(m, texture=T.noisy(256, 200, (120, 120, 115), 0.1, seed=11), uv=uv, solid=True)
    m, uv = S.textured_box((FIELD[0], FIELD[1], 0.1), (0.0, 0.0, 0.05))
    b.add(m, texture=_pitch_texture(), uv=uv, object="field", solid=True)
    _stands(b)
    _ad_boards(b)
    for sign in (-1, 1):
        _goal(b, sign)
        _dugout(b, sign)
    for sx in (-1, 1):
        for sy in (-1, 1):
            _floodlight(b, sx, sy)
            b.add(S.cylinder(0.03, (sx * PITCH[0] / 2, sy * PITCH[1] / 2, 0.1),
                             (sx * PITCH[0] / 2, sy * PITCH[1] / 2, 1.6), 6), color=(240, 240, 240), object="field")
            b.add(S.box((0.02, 0.4, 0.3), (sx * PITCH[0] / 2, sy * PITCH[1] / 2 + 0.2, 1.45)), color=(230, 30, 30),
                  object="field")
    _scoreboard(b)
    b.annotate("stadium", aliases=("stands", "bowl", "arena", "seats", "grandstand", "stadium stands",
                                   "football stadium", "soccer stadium"))
    b.annotate("field", aliases=("pitch", "football field", "soccer field", "football pitch", "grass", "playing field"))
    b.annotate("goal", aliases=("west goal", "home goal", "left goal", "goalpost", "goal posts", "soccer goal",
                                "football goal"), front=(1, 0, 0))
    b.annotate("away goal", aliases=("east goal", "right goal", "second goal", "other goal"), front=(-1, 0, 0))
    b.annotate("scoreboard", aliases=("score board", "screen", "big screen", "video screen", "jumbotron"),
               front=(1, 0, 0))
    return b.build(
        requests=REQUESTS,
        flight_bounds=np.array([[-88.0, -68.0, 1.0], [88.0, 68.0, 45.0]]),
        description="football stadium with a field, stands, goals and floodlights",
    )


def _pitch_texture(ppm: int = 10) -> np.ndarray:
    """Mowing stripes and the markings of a 105 x 68 m pitch on a 110 x 74 m grass slab."""
    W, H = int(FIELD[0] * ppm), int(FIELD[1] * ppm)
    x = np.arange(W) / ppm
    stripe = ((x - (FIELD[0] - PITCH[0]) / 2) // 5.25).astype(int) % 2
    g = np.where(stripe[None, :, None] == 0, np.array([52, 130, 48]), np.array([64, 150, 58]))
    img = np.broadcast_to(g, (H, W, 3)).astype(np.float32)
    img = img * (0.93 + 0.12 * T.smooth_noise(H, W, 40, 12))[..., None]
    im = Image.fromarray(np.clip(img, 0, 255).astype(np.uint8))
    d = ImageDraw.Draw(im)
    ox, oy = (FIELD[0] - PITCH[0]) / 2, (FIELD[1] - PITCH[1]) / 2
    P = lambda px, py: (int(round((ox + px) * ppm)), int(round((oy + py) * ppm)))
    wd, white = 2, (245, 245, 245)
    L, Wd = PITCH
    d.rectangle([*P(0, 0), *P(L, Wd)], outline=white, width=wd)
    d.line([*P(L / 2, 0), *P(L / 2, Wd)], fill=white, width=wd)
    r = 9.15 * ppm
    cx, cy = P(L / 2, Wd / 2)
    d.ellipse([cx - r, cy - r, cx + r, cy + r], outline=white, width=wd)
    d.ellipse([cx - 3, cy - 3, cx + 3, cy + 3], fill=white)
    for end in (0, 1):
        sgn = 1 if end == 0 else -1
        x0 = 0 if end == 0 else L
        for depth, half in ((16.5, 20.16), (5.5, 9.16)):
            a, c = P(x0, Wd / 2 - half), P(x0 + sgn * depth, Wd / 2 + half)
            d.rectangle([min(a[0], c[0]), a[1], max(a[0], c[0]), c[1]], outline=white, width=wd)
        px, py = P(x0 + sgn * 11.0, Wd / 2)
        d.ellipse([px - 3, py - 3, px + 3, py + 3], fill=white)
        qx, qy = P(x0 + sgn * 11.0, Wd / 2)
        d.arc([qx - r, qy - r, qx + r, qy + r], -53 if end == 0 else 127, 53 if end == 0 else 233, fill=white, width=wd)
    return T.as_texture(im)


def _stand_profile() -> tuple[np.ndarray, list[str]]:
    """(P, 2) closed profile (offset from the inner edge, z) of the two-tier stands and the kind
    of each profile segment: 'tread' (seats), 'riser', 'wall', 'top'."""
    pts, kinds = [(0.0, 0.0), (0.0, 1.2)], ["wall"]
    d, z = 0.0, 1.2
    for _ in range(10):  # lower tier
        pts.append((d + 0.85, z)), kinds.append("tread")
        d, z = d + 0.85, z + 0.45
        pts.append((d, z)), kinds.append("riser")
    pts.append((d + 1.2, z)), kinds.append("top")  # concourse
    d += 1.2
    z += 2.2
    pts.append((d, z)), kinds.append("wall")  # upper tier front wall
    for _ in range(12):  # upper tier, steeper
        pts.append((d + 0.8, z)), kinds.append("tread")
        d, z = d + 0.8, z + 0.62
        pts.append((d, z)), kinds.append("riser")
    pts.append((d, z + 1.4)), kinds.append("wall")  # back wall
    pts.append((DEPTH, z + 1.4)), kinds.append("top")
    pts.append((DEPTH, 0.0)), kinds.append("outer")
    kinds.append("bottom")  # closing segment back to (0, 0)
    return np.array(pts), kinds


def _stands(b: SceneBuilder) -> None:
    path = S.rounded_rect(INNER[0], INNER[1], INNER[2], n_corner=14, n_side=28)
    prof, kinds = _stand_profile()
    ring = S.sweep_ring(path, prof)
    n_path, m = len(path), len(prof)
    f = np.arange(len(ring.faces)) % (n_path * m)
    seg = f % m
    step = f // m
    behind_goal = np.abs(path[step, 0]) > INNER[0] - 0.3 * INNER[2]  # sectors behind the goals: red
    palette = {"wall": (200, 200, 195), "top": (170, 170, 165),
               "outer": (215, 212, 205), "bottom": (90, 90, 90)}
    col = np.empty((len(ring.faces), 3), np.uint8)
    for k, kind in enumerate(kinds):
        sel = seg == k
        if kind in ("tread", "riser"):  # risers carry the seat backs: the same colour, darker
            k_ = 1.0 if kind == "tread" else 0.7
            col[sel] = (int(30 * k_), int(70 * k_), int(170 * k_))
            col[sel & behind_goal] = (int(200 * k_), int(30 * k_), int(40 * k_))
        else:
            col[sel] = palette[kind]
    aisle = (step % 12 == 0) & np.isin(seg, [k for k, kd in enumerate(kinds) if kd in ("tread", "riser")])
    col[aisle] = (150, 150, 150)
    b.add(ring, color=col, object="stadium")
    # canopies over the long sides, on columns at the back of the stands
    top = prof[:, 1].max()
    for sy in (-1, 1):
        y0, y1 = INNER[1] + 8.0, INNER[1] + DEPTH + 0.5
        b.add(S.box((96.0, y1 - y0, 0.6), (0.0, sy * 0.5 * (y0 + y1), top + 3.2)), color=(235, 235, 240),
              object="stadium")
        xs = np.linspace(-44.0, 44.0, 9)
        cols = np.stack([xs, np.full_like(xs, sy * (INNER[1] + DEPTH + 0.3)), np.full_like(xs, top + 1.6)], 1)
        b.add(S.boxes(cols, (0.6, 0.6, 3.2)), color=(200, 200, 205), object="stadium")
        # the stand's name along the fascia
        m, uv = S.quad((0.0, sy * (y0 - 0.02), top + 3.2), (sy * 40.0, 0.0, 0.0), (0.0, 0.0, 0.55))
        b.add(m, texture=T.sign("NORTH STAND" if sy > 0 else "SOUTH STAND", 800, 22, fg=(20, 60, 150),
                               bg=(235, 235, 240)), uv=uv, object="stadium", solid=False)


def _ad_boards(b: SceneBuilder) -> None:
    texts = ("VLMPLAN", "DRONE CUP", "INSPECT", "FLY SAFE")
    colors = ((20, 60, 150), (200, 30, 40), (20, 120, 60), (230, 150, 20))
    hx, hy = PITCH[0] / 2 + 2.5, PITCH[1] / 2 + 2.5
    k = 0
    for sy in (-1, 1):
        for x in np.arange(-45.0, 46.0, 10.0):
            c = (x, sy * hy, 0.55)
            m, uv = S.textured_box((9.6, 0.15, 0.9), c)
            b.add(m, texture=T.sign(texts[k % 4], 256, 24, bg=colors[k % 4]), uv=uv, solid=True)
            k += 1
    for sx in (-1, 1):
        for y in (-25.0, -15.0, 15.0, 25.0):
            m, uv = S.textured_box((0.15, 9.6, 0.9), (sx * hx, y, 0.55))
            b.add(m, texture=T.sign(texts[k % 4], 256, 24, bg=colors[k % 4]), uv=uv, solid=True)
            k += 1


def _goal(b: SceneBuilder, sign: int) -> None:
    """Goal on the goal line x = sign * 52.5 with posts, crossbar and a net of thin cords."""
    name = "goal" if sign < 0 else "away goal"
    gx = sign * PITCH[0] / 2
    hw, h, depth = 7.32 / 2, 2.44, 2.0
    r = 0.06
    white, net = (250, 250, 250), (225, 225, 225)
    for y in (-hw, hw):
        b.add(S.cylinder(r, (gx, y, 0.1), (gx, y, h), 12), color=white, object=name)
    b.add(S.cylinder(r, (gx, -hw - r, h), (gx, hw + r, h), 12), color=white, object=name)
    bx = gx + sign * depth
    frame_p0 = np.array([[gx, -hw, h], [gx, hw, h], [bx, -hw, 0.1], [bx, hw, 0.1], [bx, -hw, 0.1]])
    frame_p1 = np.array([[bx, -hw, 1.5], [bx, hw, 1.5], [bx, -hw, 1.5], [bx, hw, 1.5], [bx, hw, 0.1]])
    b.add(S.beams(frame_p0, frame_p1, 0.05), color=(200, 200, 200), object=name)
    # net: the back (x = bx, up to 1.5 m), the roof slope and two sides
    p0, p1 = [], []
    for y in np.arange(-hw + 0.3, hw, 0.3):
        p0.append((bx, y, 0.1)), p1.append((bx, y, 1.5))
        p0.append((bx, y, 1.5)), p1.append((gx, y, h))
    for z in np.arange(0.35, 1.5, 0.3):
        p0.append((bx, -hw, z)), p1.append((bx, hw, z))
    for t in np.arange(0.2, 1.0, 0.2):
        p0.append((bx + (gx - bx) * t, -hw, 1.5 + (h - 1.5) * t)), p1.append((bx + (gx - bx) * t, hw, 1.5 + (h - 1.5) * t))
    for y in (-hw, hw):
        for t in np.arange(0.15, 1.0, 0.15):
            x = gx + (bx - gx) * t
            p0.append((x, y, 0.1)), p1.append((x, y, h + (1.5 - h) * t))
        for z in np.arange(0.35, h, 0.3):
            xe = bx if z <= 1.5 else bx + (gx - bx) * (z - 1.5) / (h - 1.5)
            p0.append((gx, y, z)), p1.append((xe, y, z))
    b.add(S.beams(np.array(p0), np.array(p1), 0.025), color=net, object=name)


def _dugout(b: SceneBuilder, sign: int) -> None:
    x, y = sign * 8.0, -(FIELD[1] / 2 + 0.5)
    b.add(S.box((6.0, 1.6, 0.15), (x, y - 0.4, 2.1)), color=(180, 210, 230))
    b.add(S.box((6.0, 0.15, 2.0), (x, y - 1.2, 1.1)), color=(40, 50, 80))
    b.add(S.boxes(np.array([[x - 2.9, y - 0.4, 1.1], [x + 2.9, y - 0.4, 1.1]]), (0.15, 1.6, 2.0)), color=(40, 50, 80))
    b.add(S.box((5.6, 0.5, 0.45), (x, y - 0.8, 0.33)), color=(200, 30, 40))


def _floodlight(b: SceneBuilder, sx: int, sy: int) -> None:
    cx, cy, r = sx * (INNER[0] - INNER[2]), sy * (INNER[1] - INNER[2]), INNER[2] + DEPTH + 3.0
    x, y = cx + sx * r * np.sqrt(0.5), cy + sy * r * np.sqrt(0.5)
    top = 32.0
    b.add(S.frustum(0.9, 0.45, 0.0, top, (x, y), 16), color=(150, 150, 155), object="stadium")
    # a bank of 4 x 5 lamps facing the centre spot, on a frame
    to_c = -np.array([x, y]) / np.hypot(x, y)
    yaw = np.arctan2(to_c[1], to_c[0])
    along = np.array([-to_c[1], to_c[0], 0.0])
    face = np.array([to_c[0], to_c[1], 0.0])
    centre = np.array([x, y, top + 2.0]) + face * 0.8
    b.add(S.box((0.5, 7.0, 4.2), centre - face * 0.3, yaw), color=(70, 70, 75), object="stadium")
    lamps = [centre + along * (u - 2.0) * 1.5 + np.array([0, 0, (v - 1.5) * 1.2])
             for u in range(5) for v in range(4)]
    b.add(S.boxes(np.array(lamps), (0.3, 1.2, 1.0), yaw), color=(255, 250, 215), object="stadium")


def _scoreboard(b: SceneBuilder) -> None:
    """A big screen on legs standing on the back rim of the west stand, facing the field."""
    x = -(INNER[0] + DEPTH) + 0.4
    rim = _stand_profile()[0][:, 1].max()
    z0 = rim + 2.3
    dark = {k: (0.0, 0.0, 0.02, 0.02) for k in ("-x", "+y", "-y", "+z", "-z")}
    m, uv = S.textured_box((0.6, 20.0, 8.0), (x, 0.0, z0 + 4.0), uv_rect=dark)
    b.add(m, texture=_score_texture(), uv=uv, object="scoreboard", solid=True)
    b.add(S.boxes(np.array([[x, -6.0, rim + 1.15], [x, 6.0, rim + 1.15]]), (0.5, 0.5, 2.3)),
          color=(60, 60, 60), object="scoreboard")


def _score_texture() -> np.ndarray:
    img = Image.new("RGB", (640, 256), (12, 12, 16))
    d = ImageDraw.Draw(img)
    d.rectangle([0, 0, 639, 255], outline=(90, 90, 90), width=8)
    T.draw_text(d, "HOME", 40, 40, 8, (255, 210, 40))
    T.draw_text(d, "AWAY", 640 - 40 - T.text_width("AWAY", 8), 40, 8, (255, 210, 40))
    T.draw_text(d, "45:00", (640 - T.text_width("45:00", 4)) / 2, 48, 4, (60, 220, 60))
    T.draw_text(d, "2", 132 - T.text_width("2", 13) / 2, 125, 13, (255, 255, 255))
    T.draw_text(d, "-", 320 - T.text_width("-", 13) / 2, 125, 13, (255, 255, 255))
    T.draw_text(d, "1", 508 - T.text_width("1", 13) / 2, 125, 13, (255, 255, 255))
    return T.as_texture(img)
