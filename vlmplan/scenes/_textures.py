"""Procedural textures shared by the built-in scenes.

Texture painters return ``(h, w, 3) uint8`` images **ready for** ``SceneBuilder.add``: row 0 is
v = 0, the *bottom* of the picture. They paint upright (PIL, row 0 at the top) and flip once at
the end (:func:`as_texture`). Everything is deterministic: noise comes from fixed seeds.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw



def as_texture(img: Image.Image | np.ndarray) -> np.ndarray:
    """An upright picture (row 0 at the top) -> texture array (row 0 = v 0 = bottom)."""
    arr = np.asarray(img.convert("RGB") if isinstance(img, Image.Image) else img, np.uint8)[..., :3]
    return np.ascontiguousarray(arr[::-1])


def smooth_noise(h: int, w: int, cells: int, seed: int) -> np.ndarray:
    """(h, w) float noise in [0, 1]: a seeded (cells x cells) grid, bilinearly upsampled."""
    from scipy.ndimage import zoom

    g = np.random.default_rng(seed).random((cells + 1, cells + 1))
    z = zoom(g, ((h + 1) / (cells + 1), (w + 1) / (cells + 1)), order=1)[:h, :w]
    return (z - z.min()) / max(np.ptp(z), 1e-9)


def _star(cx: float, cy: float, r: float) -> list[tuple[float, float]]:
    a = np.pi / 2 + np.arange(10) * np.pi / 5
    rr = np.where(np.arange(10) % 2 == 0, r, r * 0.382)
    return list(zip(cx + rr * np.cos(a), cy - rr * np.sin(a)))


def us_flag(height: int = 260) -> np.ndarray:
    """The US flag: 13 stripes (red at top and bottom), blue canton top-left with 50 white stars."""
    s = 2  # draw at twice the size, then downsample (anti-aliasing)
    H = height * s
    W = int(round(1.9 * H))
    red, white, blue = (178, 34, 52), (255, 255, 255), (60, 59, 110)
    img = Image.new("RGB", (W, H), white)
    d = ImageDraw.Draw(img)
    for k in range(13):
        if k % 2 == 0:
            d.rectangle([0, round(k * H / 13), W, round((k + 1) * H / 13) - 1], fill=red)
    cw, ch = 0.76 * H, 7 * H / 13
    d.rectangle([0, 0, round(cw) - 1, round(ch) - 1], fill=blue)
    for row in range(1, 10):
        for col in range(1, 12):
            if (row + col) % 2 == 0:
                d.polygon(_star(col * cw / 12, row * ch / 10, 0.0616 * H / 2), fill=white)
    return as_texture(img.resize((W // s, H // s), Image.LANCZOS))


_FONT = {  # 5 x 7 block glyphs, top row first
    "A": "01110 10001 10001 11111 10001 10001 10001", "B": "11110 10001 10001 11110 10001 10001 11110",
    "C": "01110 10001 10000 10000 10000 10001 01110", "D": "11110 10001 10001 10001 10001 10001 11110",
    "E": "11111 10000 10000 11110 10000 10000 11111", "F": "11111 10000 10000 11110 10000 10000 10000",
    "G": "01110 10001 10000 10111 10001 10001 01111", "H": "10001 10001 10001 11111 10001 10001 10001",
    "I": "11111 00100 00100 00100 00100 00100 11111", "J": "00111 00010 00010 00010 00010 10010 01100",
    "K": "10001 10010 10100 11000 10100 10010 10001", "L": "10000 10000 10000 10000 10000 10000 11111",
    "M": "10001 11011 10101 10101 10001 10001 10001", "N": "10001 11001 10101 10011 10001 10001 10001",
    "O": "01110 10001 10001 10001 10001 10001 01110", "P": "11110 10001 10001 11110 10000 10000 10000",
    "Q": "01110 10001 10001 10001 10101 10010 01101", "R": "11110 10001 10001 11110 10100 10010 10001",
    "S": "01111 10000 10000 01110 00001 00001 11110", "T": "11111 00100 00100 00100 00100 00100 00100",
    "U": "10001 10001 10001 10001 10001 10001 01110", "V": "10001 10001 10001 10001 10001 01010 00100",
    "W": "10001 10001 10001 10101 10101 10101 01010", "X": "10001 10001 01010 00100 01010 10001 10001",
    "Y": "10001 10001 01010 00100 00100 00100 00100", "Z": "11111 00001 00010 00100 01000 10000 11111",
    "0": "01110 10001 10011 10101 11001 10001 01110", "1": "00100 01100 00100 00100 00100 00100 01110",
    "2": "01110 10001 00001 00010 00100 01000 11111", "3": "11110 00001 00001 01110 00001 00001 11110",
    "4": "00010 00110 01010 10010 11111 00010 00010", "5": "11111 10000 11110 00001 00001 10001 01110",
    "6": "00110 01000 10000 11110 10001 10001 01110", "7": "11111 00001 00010 00100 01000 01000 01000",
    "8": "01110 10001 10001 01110 10001 10001 01110", "9": "01110 10001 10001 01111 00001 00010 01100",
    "-": "00000 00000 00000 11111 00000 00000 00000", ":": "00000 00100 00100 00000 00100 00100 00000",
    ".": "00000 00000 00000 00000 00000 01100 01100", " ": "00000 00000 00000 00000 00000 00000 00000",
}


def draw_text(d: ImageDraw.ImageDraw, text: str, x: float, y: float, cell: float, fill, gap: float = 1.0) -> float:
    """Draw ``text`` in the 5x7 block font with its top-left at (x, y); returns the end x.
    Each glyph pixel is a ``cell``-sized square (so the letters are bold and crisp)."""
    for ch in text.upper():
        rows = _FONT.get(ch, _FONT[" "]).split()
        for r, line in enumerate(rows):
            for c, bit in enumerate(line):
                if bit == "1":
                    d.rectangle([x + c * cell, y + r * cell, x + (c + 1) * cell - 1, y + (r + 1) * cell - 1], fill=fill)
        x += (5 + gap) * cell
    return x


def text_pixels(text: str, gap: float = 1.0) -> np.ndarray:
    """(k, 2) centres (u right, v up, in glyph cells) of the lit pixels of ``text`` in the block
    font, the baseline at v = 0: to build raised lettering out of small boxes."""
    out = []
    for i, ch in enumerate(text.upper()):
        for r, line in enumerate(_FONT.get(ch, _FONT[" "]).split()):
            for c, bit in enumerate(line):
                if bit == "1":
                    out.append((i * (5 + gap) + c + 0.5, 6.5 - r))
    return np.array(out, float).reshape(-1, 2)


def text_width(text: str, cell: float, gap: float = 1.0) -> float:
    return len(text) * (5 + gap) * cell - gap * cell


def logo(text: str = "VLM", width: int = 512, height: int = 192, fg=(255, 255, 255), bg=(20, 20, 24),
         accent=(255, 150, 0)) -> np.ndarray:
    """A printed robot logo: dark plate, an orange ring emblem with a stylised eye, bold text."""
    img = Image.new("RGB", (width, height), bg)
    d = ImageDraw.Draw(img)
    m = height * 0.08
    d.rectangle([m * 0.4, m * 0.4, width - m * 0.4, height - m * 0.4], outline=accent, width=max(2, int(m * 0.35)))
    r = height * 0.32
    cx, cy = m + r + height * 0.06, height / 2
    d.ellipse([cx - r, cy - r, cx + r, cy + r], fill=accent)
    d.ellipse([cx - r * 0.62, cy - r * 0.62, cx + r * 0.62, cy + r * 0.62], fill=bg)
    d.rectangle([cx - r * 0.5, cy - r * 0.16, cx + r * 0.5, cy + r * 0.16], fill=fg)  # visor
    d.ellipse([cx - r * 0.14, cy - r * 0.14, cx + r * 0.14, cy + r * 0.14], fill=accent)
    x0 = cx + r + height * 0.1
    cell = min((height * 0.62) / 7, (width - x0 - m) / (len(text) * 6 - 1))
    draw_text(d, text, x0, (height - 7 * cell) / 2, cell, fg)
    return as_texture(img)


def sign(text: str, width: int, height: int, fg=(255, 255, 255), bg=(20, 60, 140), border=None) -> np.ndarray:
    """A plate with centred block-font text (door signs, scoreboards, street signs)."""
    img = Image.new("RGB", (width, height), bg)
    d = ImageDraw.Draw(img)
    lines = text.split("\n")
    cell = min(height * 0.8 / (len(lines) * 9 - 2), width * 0.9 / max(6 * len(t) - 1 for t in lines))
    y = (height - (len(lines) * 9 - 2) * cell) / 2
    for t in lines:
        draw_text(d, t, (width - text_width(t, cell)) / 2, y, cell, fg)
        y += 9 * cell
    if border is not None:
        d.rectangle([0, 0, width - 1, height - 1], outline=border, width=max(2, height // 30))
    return as_texture(img)


def brick(width: int, height: int, courses: int, per_course: float, seed: int = 0,
          base=(150, 62, 45), mortar=(190, 180, 165)) -> np.ndarray:
    """Running-bond brick wall with ``courses`` rows of ``per_course`` bricks."""
    rng = np.random.default_rng(seed)
    img = np.empty((height, width, 3), np.float32)
    img[:] = mortar
    ch = height / courses
    bw = width / per_course
    for r in range(courses):
        off = (r % 2) * bw / 2
        y0, y1 = int(r * ch + 1), int((r + 1) * ch - 1)
        k = -1
        while True:
            x0 = int(k * bw + off + 1)
            if x0 >= width:
                break
            x1 = int((k + 1) * bw + off - 1)
            tint = np.asarray(base) * (0.8 + 0.35 * rng.random()) + rng.normal(0, 6, 3)
            img[max(y0, 0):y1, max(x0, 0):max(min(x1, width), 0)] = tint
            k += 1
    img *= (0.9 + 0.2 * smooth_noise(height, width, 16, seed + 1))[..., None]
    return as_texture(np.clip(img, 0, 255).astype(np.uint8))


def planks(width: int, height: int, n: int, seed: int = 0, base=(140, 100, 62), vertical: bool = False) -> np.ndarray:
    """Wooden boards (``n`` boards across the picture) with grain and dark gaps."""
    rng = np.random.default_rng(seed)
    L, S = (height, width) if vertical else (width, height)  # along, across
    img = np.empty((S, L, 3), np.float32)
    bw = S / n
    t = np.arange(L)
    for k in range(n):
        a, b = int(k * bw), int((k + 1) * bw)
        tone = np.asarray(base) * (0.8 + 0.3 * rng.random())
        grain = 0.92 + 0.08 * np.sin(t * (0.05 + 0.05 * rng.random()) + rng.random() * 6)[None, :]
        img[a:b] = tone * grain[..., None]
        img[a:a + max(1, int(bw * 0.08))] *= 0.45
    img *= (0.9 + 0.15 * smooth_noise(S, L, 24, seed + 3))[..., None]
    if vertical:
        img = img.transpose(1, 0, 2)
    return as_texture(np.clip(img, 0, 255).astype(np.uint8))


def water(width: int = 256, height: int = 256, seed: int = 0, base=(28, 84, 120)) -> np.ndarray:
    """Rippled water: a blue-green base with soft darker swells and light wave crests."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    n = smooth_noise(height, width, 12, seed)
    waves = np.sin(x * 0.21 + 3 * n) * np.sin(y * 0.13 + 2 * n) + 0.5 * np.sin((x + y) * 0.37 + 5 * n)
    crest = np.clip(waves - 0.9, 0, None) * 90
    img = np.asarray(base, np.float32) * (0.85 + 0.3 * n)[..., None] + crest[..., None]
    return as_texture(np.clip(img, 0, 255).astype(np.uint8))


def noisy(width: int, height: int, base, amount: float = 0.15, seed: int = 0, cells: int = 24,
          speckle: float = 8.0) -> np.ndarray:
    """A plain material (concrete, asphalt, sand) with soft blotches and fine speckle."""
    rng = np.random.default_rng(seed)
    n = smooth_noise(height, width, cells, seed)
    img = np.asarray(base, np.float32) * (1 - amount + 2 * amount * n)[..., None]
    img += rng.normal(0, speckle, (height, width, 1))
    return as_texture(np.clip(img, 0, 255).astype(np.uint8))


def tiles(width: int, height: int, nx: int, ny: int, base=(200, 200, 195), grout=(120, 120, 118),
          seed: int = 0) -> np.ndarray:
    """Square floor tiles with grout lines."""
    rng = np.random.default_rng(seed)
    img = np.empty((height, width, 3), np.float32)
    img[:] = grout
    tw, th = width / nx, height / ny
    for i in range(ny):
        for j in range(nx):
            img[int(i * th) + 1:int((i + 1) * th) - 1, int(j * tw) + 1:int((j + 1) * tw) - 1] = \
                np.asarray(base) * (0.94 + 0.08 * rng.random())
    return as_texture(np.clip(img, 0, 255).astype(np.uint8))


def clock_face(size: int = 256, hour: float = 10.0, minute: float = 10.0) -> np.ndarray:
    """A white clock dial with a dark rim, 12 hour marks and two hands."""
    img = Image.new("RGB", (size, size), (40, 40, 40))
    d = ImageDraw.Draw(img)
    c, r = size / 2, size * 0.47
    d.ellipse([c - r, c - r, c + r, c + r], fill=(245, 240, 225), outline=(20, 20, 20), width=max(2, size // 40))
    for k in range(12):
        a = k * np.pi / 6
        r0 = r * (0.72 if k % 3 == 0 else 0.8)
        d.line([c + r0 * np.sin(a), c - r0 * np.cos(a), c + r * 0.9 * np.sin(a), c - r * 0.9 * np.cos(a)],
               fill=(20, 20, 20), width=max(2, size // (25 if k % 3 == 0 else 50)))
    for ang, length, w in (((hour % 12 + minute / 60) * np.pi / 6, 0.5, size // 22), (minute * np.pi / 30, 0.75, size // 36)):
        d.line([c, c, c + r * length * np.sin(ang), c - r * length * np.cos(ang)], fill=(10, 10, 10), width=w)
    d.ellipse([c - size * 0.03, c - size * 0.03, c + size * 0.03, c + size * 0.03], fill=(10, 10, 10))
    return as_texture(img)
