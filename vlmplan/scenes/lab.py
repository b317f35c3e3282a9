"""Indoor lab: a closed 10 x 8 x 3.5 m room (tiled floor, four walls, a ceiling with light
panels) with a yellow quadruped robot in the middle wearing a printed "VLM" logo on its sides
and back, a closed wooden door with a frame, handle and sign, a table with a laptop, a shelf
with boxes and a whiteboard. The drone flies inside the room."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from ..scene import Scene
from . import _shapes as S
from . import _textures as T
from .builder import SceneBuilder

ROOM = (10.0, 8.0, 3.5)
WALL = 0.12

REQUESTS = (
    "look at the robot's logo from the front, then inspect the door",
    "first fly over the robot, then check the whiteboard, and finally look at the door from the front",
    "go around the table and then check the shelf",
)


def build() -> Scene:
    b = SceneBuilder("lab")
    _room(b)
    _door(b)
    _robot(b, center=(5.0, 4.0))
    _table(b)
    _shelf(b)
    _whiteboard(b)
    b.annotate("robot", aliases=("quadruped", "quadruped robot", "robot dog", "legged robot", "yellow robot",
                                 "four-legged robot"), front=(1, 0, 0))
    b.annotate("logo", aliases=("robot logo", "robot's logo", "vlm logo", "logo on the robot", "robot's badge"),
               front=(0, 1, 0))
    b.annotate("door", aliases=("lab door", "wooden door", "door handle", "exit", "entrance"), front=(0, -1, 0))
    b.annotate("table", aliases=("desk", "work table", "workbench", "laptop"), front=(1, 0, 0))
    b.annotate("shelf", aliases=("bookshelf", "shelves", "rack", "storage shelf", "cabinet"), front=(1, 0, 0))
    b.annotate("whiteboard", aliases=("white board", "board", "marker board"), front=(0, 1, 0))
    return b.build(
        requests=REQUESTS,
        flight_bounds=np.array([[0.0, 0.0, 0.0], ROOM]),
        home=(2.0, 2.0, 1.2),  # hover spot near the shelf corner
        description="indoor lab room with a quadruped robot bearing a logo, a door and a table",
    )


def _room(b: SceneBuilder) -> None:
    X, Y, Z = ROOM
    m, uv = S.textured_box((X + 2 * WALL, Y + 2 * WALL, 0.1), (X / 2, Y / 2, -0.05))
    b.add(m, texture=T.tiles(400, 320, 20, 16, base=(196, 198, 192), seed=21), uv=uv, solid=True)
    plaster = T.noisy(256, 96, (232, 228, 218), 0.05, seed=22, speckle=3)
    walls = [((WALL, Y + 2 * WALL, Z), (-WALL / 2, Y / 2, Z / 2)), ((WALL, Y + 2 * WALL, Z), (X + WALL / 2, Y / 2, Z / 2)),
             ((X, WALL, Z), (X / 2, -WALL / 2, Z / 2)), ((X, WALL, Z), (X / 2, Y + WALL / 2, Z / 2))]
    for ext, c in walls:
        m, uv = S.textured_box(ext, c)
        b.add(m, texture=plaster, uv=uv, solid=True)
    m, uv = S.textured_box((X + 2 * WALL, Y + 2 * WALL, 0.1), (X / 2, Y / 2, Z + 0.05))
    b.add(m, texture=T.tiles(300, 240, 10, 8, base=(240, 240, 238), grout=(200, 200, 200), seed=23), uv=uv, solid=True)
    # skirting boards (interior side) and ceiling light panels
    sk = [((0.02, Y, 0.1), (0.01, Y / 2, 0.05)), ((0.02, Y, 0.1), (X - 0.01, Y / 2, 0.05)),
          ((X, 0.02, 0.1), (X / 2, 0.01, 0.05)), ((X, 0.02, 0.1), (X / 2, Y - 0.01, 0.05))]
    b.add(S.combine([S.box(e, c) for e, c in sk]), color=(70, 70, 75))
    lights = [(x, y, Z - 0.02) for x in (2.5, 5.0, 7.5) for y in (2.0, 6.0)]
    b.add(S.boxes(np.array(lights), (1.2, 0.6, 0.04)), color=(255, 255, 245))
    # a poster on the east wall
    m, uv = S.quad((X - 0.005, 5.5, 1.7), (0.0, -1.2, 0.0), (0.0, 0.0, 0.85))
    b.add(m, texture=T.sign("SAFETY\nFIRST", 240, 170, fg=(255, 255, 255), bg=(200, 60, 20)), uv=uv, solid=False)


def _door(b: SceneBuilder) -> None:
    """A closed door in the north wall (y = 8) with a frame, a lever handle and a sign."""
    X, Y, _ = ROOM
    cx, w, h = 8.0, 0.95, 2.1
    y = Y
    door_tex = _door_texture()
    m, uv = S.textured_box((w, 0.05, h), (cx, y - 0.025, h / 2))
    b.add(m, texture=door_tex, uv=uv, object="door", solid=True)
    f = 0.08
    frame = [((f, 0.09, h + f), (cx - w / 2 - f / 2, y - 0.045, (h + f) / 2)),
             ((f, 0.09, h + f), (cx + w / 2 + f / 2, y - 0.045, (h + f) / 2)),
             ((w, 0.09, f), (cx, y - 0.045, h + f / 2))]
    b.add(S.combine([S.box(e, c) for e, c in frame]), color=(235, 235, 230), object="door")
    hx, hz = cx + w / 2 - 0.09, 1.05
    b.add(S.cylinder(0.035, (hx, y - 0.05, hz), (hx, y - 0.075, hz), 16), color=(190, 190, 195), object="door")
    b.add(S.cylinder(0.012, (hx, y - 0.075, hz), (hx, y - 0.11, hz), 8), color=(190, 190, 195), object="door")
    b.add(S.box((0.14, 0.022, 0.022), (hx - 0.06, y - 0.115, hz)), color=(190, 190, 195), object="door")
    b.add(S.box((0.05, 0.03, 0.16), (hx, y - 0.065, hz - 0.12)), color=(190, 190, 195), object="door")  # lock plate
    m, uv = S.quad((cx, y - 0.056, 1.65), (0.36, 0.0, 0.0), (0.0, 0.0, 0.14))
    b.add(m, texture=T.sign("LAB 101", 256, 100, fg=(255, 255, 255), bg=(30, 90, 160)), uv=uv, object="door",
          solid=False)


def _door_texture() -> np.ndarray:
    """Light oak door leaf with two recessed panels (painted shading)."""
    base = np.asarray(Image.fromarray(T.planks(128, 256, 6, seed=24, base=(178, 130, 80), vertical=True)[::-1]))
    img = Image.fromarray(base.copy())
    d = ImageDraw.Draw(img)
    for y0, y1 in ((20, 110), (135, 236)):
        d.rectangle([18, y0, 110, y1], outline=(110, 75, 45), width=5)
        d.line([23, y1 - 4, 106, y1 - 4], fill=(215, 175, 125), width=2)
    return T.as_texture(img)


def _robot(b: SceneBuilder, center: tuple[float, float]) -> None:
    """A quadruped robot about 0.8 m long facing +x: yellow body, black sensor head, four legs
    with backward knees, and a printed logo on both sides and on the back."""
    x0, y0 = center
    L, W, H = 0.78, 0.28, 0.17
    zc = 0.50
    yellow, black, grey = (250, 196, 0), (28, 28, 30), (90, 90, 95)
    b.add(S.box((L, W, H), (x0, y0, zc)), color=yellow, object="robot")
    b.add(S.box((L - 0.1, W + 0.02, 0.05), (x0, y0, zc - H / 2 - 0.02)), color=black, object="robot")  # belly
    # sensor head: a black wedge at the front with stereo cameras
    head = np.array([[0, -W / 2, -H / 2], [0, W / 2, -H / 2], [0, W / 2, H / 2], [0, -W / 2, H / 2]], float)
    tip = head * np.array([1, 0.8, 0.6]) + np.array([0.12, 0, -0.02])
    b.add(S.loft([head + (x0 + L / 2, y0, zc), tip + (x0 + L / 2, y0, zc)]), color=black, object="robot")
    for dy in (-0.06, 0.06):
        b.add(S.cylinder(0.022, (x0 + L / 2 + 0.1, y0 + dy, zc - 0.01), (x0 + L / 2 + 0.135, y0 + dy, zc - 0.01), 12),
              color=(15, 40, 70), object="robot")
    b.add(S.box((0.06, W * 0.7, 0.12), (x0 - L / 2 - 0.03, y0, zc)), color=black, object="robot")  # rear panel
    # handle bars on the back
    b.add(S.beams(np.array([[x0 - 0.25, y0 - 0.08, zc + H / 2], [x0 - 0.25, y0 + 0.08, zc + H / 2]]),
                  np.array([[x0 - 0.25, y0 - 0.08, zc + H / 2 + 0.06], [x0 - 0.25, y0 + 0.08, zc + H / 2 + 0.06]]),
                  0.02), color=black, object="robot")
    # legs
    for sx in (-1, 1):
        for sy in (-1, 1):
            hx, hy, hz = x0 + sx * (L / 2 - 0.09), y0 + sy * (W / 2 + 0.04), zc - 0.02
            b.add(S.cylinder(0.05, (hx, hy - sy * 0.04, hz), (hx, hy + sy * 0.04, hz), 16), color=black, object="robot")
            knee = (hx - 0.13, hy, 0.25)
            foot = (hx + 0.01, hy, 0.035)
            b.add(S.beams(np.array([[hx, hy, hz]]), np.array([knee]), 0.075, 0.06), color=yellow, object="robot")
            b.add(S.sphere(0.035, knee, 1), color=black, object="robot")
            b.add(S.beams(np.array([knee]), np.array([foot]), 0.045, 0.04), color=black, object="robot")
            b.add(S.sphere(0.035, foot, 1), color=grey, object="robot")
    # printed logo decals (2 mm proud of the body)
    side = T.logo("VLM", 512, 160)
    top = T.logo("VLM", 512, 240)
    e = 0.004  # decals stand off the body (which is grown by S.EPS)
    for sy in (-1, 1):
        m, uv = S.quad((x0 - 0.02, y0 + sy * (W / 2 + e), zc), (-sy * 0.44, 0.0, 0.0), (0.0, 0.0, 0.137))
        b.add(m, texture=side, uv=uv, object="logo", solid=False)
    m, uv = S.quad((x0 + 0.04, y0, zc + H / 2 + e), (0.42, 0.0, 0.0), (0.0, 0.2, 0.0))
    b.add(m, texture=top, uv=uv, object="logo", solid=False)


def _table(b: SceneBuilder) -> None:
    cx, cy, L, W, h = 2.4, 6.6, 1.8, 0.8, 0.75
    m, uv = S.textured_box((L, W, 0.04), (cx, cy, h - 0.02))
    b.add(m, texture=T.planks(256, 128, 4, seed=25, base=(200, 160, 110)), uv=uv, object="table", solid=True)
    legs = np.array([(cx + sx * (L / 2 - 0.06), cy + sy * (W / 2 - 0.06), (h - 0.04) / 2)
                     for sx in (-1, 1) for sy in (-1, 1)])
    b.add(S.boxes(legs, (0.05, 0.05, h - 0.04)), color=(60, 60, 65), object="table")
    # laptop (base + tilted screen), a mug and a red toolbox
    lx, ly = cx - 0.3, cy - 0.05
    b.add(S.box((0.34, 0.24, 0.02), (lx, ly, h + 0.01)), color=(170, 172, 178), object="table")
    scr = S.moved(S.box((0.34, 0.012, 0.23), (0, 0, 0.115)), S.rot_x(-0.3), (lx, ly + 0.12, h + 0.02))
    b.add(scr, color=(170, 172, 178), object="table")
    disp = S.moved(S.box((0.31, 0.004, 0.2), (0, -0.008, 0.118)), S.rot_x(-0.3), (lx, ly + 0.12, h + 0.02))
    b.add(disp, color=(40, 90, 160), object="table")
    b.add(S.cylinder(0.04, (cx + 0.1, cy + 0.15, h), (cx + 0.1, cy + 0.15, h + 0.1), 16), color=(230, 230, 230),
          object="table")
    b.add(S.box((0.45, 0.22, 0.2), (cx + 0.55, cy - 0.05, h + 0.1)), color=(200, 30, 30), object="table")
    b.add(S.box((0.2, 0.03, 0.04), (cx + 0.55, cy - 0.05, h + 0.22)), color=(30, 30, 30), object="table")
    # a chair in front of the table (unlabelled)
    ch = (cx - 0.2, cy - 0.75)
    b.add(S.box((0.45, 0.45, 0.05), (ch[0], ch[1], 0.46)), color=(40, 60, 110))
    b.add(S.box((0.45, 0.05, 0.45), (ch[0], ch[1] - 0.21, 0.72)), color=(40, 60, 110))
    b.add(S.boxes(np.array([(ch[0] + sx * 0.19, ch[1] + sy * 0.19, 0.22) for sx in (-1, 1) for sy in (-1, 1)]),
                  (0.035, 0.035, 0.44)), color=(60, 60, 65))


def _shelf(b: SceneBuilder) -> None:
    """A 2 m shelf against the west wall (x = 0) with five boards and coloured boxes and books."""
    x0, D, y0, y1, H = 0.0, 0.4, 1.2, 3.0, 2.0
    wood = (150, 105, 65)
    b.add(S.boxes(np.array([[x0 + D / 2, y0 + 0.015, H / 2], [x0 + D / 2, y1 - 0.015, H / 2]]), (D, 0.03, H)),
          color=wood, object="shelf")
    b.add(S.box((0.02, y1 - y0, H), (x0 + 0.01, 0.5 * (y0 + y1), H / 2)), color=(120, 85, 55), object="shelf")
    zs = np.linspace(0.05, H - 0.015, 5)
    b.add(S.boxes(np.stack([np.full(5, x0 + D / 2), np.full(5, 0.5 * (y0 + y1)), zs], 1), (D, y1 - y0 - 0.06, 0.03)),
          color=wood, object="shelf")
    rng = np.random.default_rng(26)
    palette = [(200, 40, 40), (40, 90, 170), (230, 180, 30), (40, 140, 70), (240, 240, 235), (90, 60, 130)]
    items, ext, cols = [], [], []
    for k, z in enumerate(zs[:-1]):
        y = y0 + 0.06
        while True:
            if rng.random() < 0.5:  # a row of books
                for _ in range(int(rng.integers(4, 9))):
                    t, hgt = 0.03 + 0.02 * rng.random(), 0.2 + 0.1 * rng.random()
                    if y + t > y1 - 0.05:
                        break
                    items.append((x0 + 0.2, y + t / 2, z + 0.015 + hgt / 2)), ext.append((0.22, t, hgt))
                    cols.append(palette[int(rng.integers(len(palette)))])
                    y += t + 0.004  # > 2 * S.EPS: neighbouring books must not share a face
            else:  # a storage box
                wd, hgt = 0.25 + 0.15 * rng.random(), 0.2 + 0.12 * rng.random()
                if y + wd > y1 - 0.05:
                    break
                items.append((x0 + 0.2, y + wd / 2, z + 0.015 + hgt / 2)), ext.append((0.32, wd, hgt))
                cols.append(palette[int(rng.integers(len(palette)))])
                y += wd + 0.03
            y += 0.04
            if y > y1 - 0.15:
                break
    m = S.boxes(np.array(items), np.array(ext))
    b.add(m, color=np.repeat(np.array(cols, np.uint8), 12, axis=0), object="shelf")


def _whiteboard(b: SceneBuilder) -> None:
    """A framed whiteboard on the south wall (y = 0) with a sketched plan on it."""
    cx, w, h, zc = 5.0, 2.4, 1.2, 1.55
    img = Image.new("RGB", (480, 240), (250, 250, 250))
    d = ImageDraw.Draw(img)
    T.draw_text(d, "VLM PLAN", 24, 18, 4, (30, 60, 170))
    pts = [(40, 200), (120, 120), (210, 160), (300, 80), (420, 130)]
    d.line(pts, fill=(200, 30, 30), width=4)
    for p in pts:
        d.ellipse([p[0] - 8, p[1] - 8, p[0] + 8, p[1] + 8], outline=(20, 20, 20), width=3)
    T.draw_text(d, "TODO: TEST", 250, 190, 3, (20, 120, 40))
    m, uv = S.textured_box((w, 0.02, h), (cx, 0.01, zc), uv_rect={k: (0, 0, 0.01, 0.01) for k in ("-y", "+x", "-x", "+z", "-z")})
    b.add(m, texture=T.as_texture(img), uv=uv, object="whiteboard", solid=True)
    f = 0.04
    fr = [((w + 2 * f, 0.04, f), (cx, 0.02, zc + h / 2 + f / 2)), ((w + 2 * f, 0.04, f), (cx, 0.02, zc - h / 2 - f / 2)),
          ((f, 0.04, h), (cx - w / 2 - f / 2, 0.02, zc)), ((f, 0.04, h), (cx + w / 2 + f / 2, 0.02, zc))]
    b.add(S.combine([S.box(e, c) for e, c in fr]), color=(180, 180, 185), object="whiteboard")
    b.add(S.box((1.2, 0.08, 0.03), (cx, 0.05, zc - h / 2 - f - 0.015)), color=(180, 180, 185), object="whiteboard")
    b.add(S.boxes(np.array([[cx - 0.3, 0.05, zc - h / 2 - f + 0.01], [cx - 0.15, 0.05, zc - h / 2 - f + 0.01]]),
                  (0.12, 0.02, 0.02)), color=np.repeat(np.array([[200, 30, 30], [30, 60, 170]], np.uint8), 12, 0),
          object="whiteboard")
