"""Primitive geometry shared by the built-in scenes (textures: :mod:`._textures`).

Geometry helpers return ``trimesh.Trimesh`` objects in metres (z up), built without processing
so that face order is ours; batched helpers (:func:`boxes`, :func:`beams`) make thousands of
disjoint closed boxes in one numpy call. Textured helpers return ``(mesh, uv)`` with per-vertex
``uv`` in [0, 1].

Solid primitives (boxes, beams, cylinders, cones, frusta, spheres, tori, prisms) are grown by
:data:`EPS` on every side, so parts that are built to touch (a box on a table, a roof on its
walls, two boards of one frame) overlap by 2 mm instead of sharing a face: the ray-parity inside
test counts crossings per closed part, and of two exactly coincident faces a ray reports only one.
Decals therefore sit more than ``EPS`` off the surfaces they are printed on.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

Mesh = trimesh.Trimesh

EPS = 1e-3
"""Metres by which solid primitives are grown on every side (see the module docstring)."""

_CUBE = trimesh.creation.box((1.0, 1.0, 1.0))
_CUBE_V = np.asarray(_CUBE.vertices, float)  # (8, 3) at +-0.5
_CUBE_F = np.asarray(_CUBE.faces, np.int64)  # (12, 3), outward


# ---------------------------------------------------------------------------------------------
# Mesh plumbing


def mesh(vertices, faces) -> Mesh:
    """A Trimesh without processing (face order and vertex order are kept)."""
    return trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False, validate=False)


def combine(meshes: Sequence[Mesh]) -> Mesh:
    """Concatenate meshes (no merging), fast."""
    verts, faces, off = [], [], 0
    for m in meshes:
        verts.append(np.asarray(m.vertices, float))
        faces.append(np.asarray(m.faces, np.int64) + off)
        off += len(m.vertices)
    return mesh(np.concatenate(verts), np.concatenate(faces))


def rot_z(angle: float) -> np.ndarray:
    """(3, 3) rotation about +z by ``angle`` radians."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def moved(m: Mesh, R: np.ndarray | None = None, t: Sequence[float] = (0.0, 0.0, 0.0)) -> Mesh:
    """``m`` rotated by ``R`` (about the origin) then translated by ``t``; orientation kept."""
    v = np.asarray(m.vertices, float)
    if R is not None:
        v = v @ np.asarray(R, float).T
    f = np.asarray(m.faces, np.int64)
    if R is not None and np.linalg.det(R) < 0:
        f = f[:, ::-1]
    return mesh(v + np.asarray(t, float), f)


# ---------------------------------------------------------------------------------------------
# Boxes, beams, cylinders


def box(extents: Sequence[float], center: Sequence[float] = (0, 0, 0), yaw: float = 0.0) -> Mesh:
    """Closed box of ``extents`` (x, y, z) centred at ``center``, turned by ``yaw`` about z."""
    return boxes(np.asarray(center, float)[None], np.asarray(extents, float)[None], yaw)


def boxes(centers: np.ndarray, extents: np.ndarray | Sequence[float], yaw: float | np.ndarray = 0.0) -> Mesh:
    """Many closed boxes at once. centers (n, 3); extents (n, 3) or (3,); yaw scalar or (n,)."""
    centers = np.asarray(centers, float).reshape(-1, 3)
    n = len(centers)
    ext = np.broadcast_to(np.asarray(extents, float), (n, 3)) + 2 * EPS
    local = _CUBE_V[None] * ext[:, None, :]  # (n, 8, 3)
    yaw = np.broadcast_to(np.asarray(yaw, float), (n,))
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    x = local[..., 0] * c - local[..., 1] * s
    y = local[..., 0] * s + local[..., 1] * c
    v = np.stack([x, y, local[..., 2]], axis=-1) + centers[:, None, :]
    f = _CUBE_F[None] + 8 * np.arange(n)[:, None, None]
    return mesh(v.reshape(-1, 3), f.reshape(-1, 3))


def beams(p0: np.ndarray, p1: np.ndarray, width: float | np.ndarray, depth: float | np.ndarray | None = None) -> Mesh:
    """Closed square (width x depth) prisms from each p0 to each p1 (n, 3): truss members, bars."""
    p0 = np.asarray(p0, float).reshape(-1, 3)
    p1 = np.asarray(p1, float).reshape(-1, 3)
    d = p1 - p0
    length = np.linalg.norm(d, axis=1) + 2 * EPS
    e1 = d / np.maximum(length - 2 * EPS, 1e-12)[:, None]
    ref = np.where(np.abs(e1[:, 2:3]) > 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 0, 1.0]]))
    e2 = np.cross(ref, e1)
    e2 /= np.linalg.norm(e2, axis=1, keepdims=True)
    e3 = np.cross(e1, e2)
    w = np.broadcast_to(np.asarray(width, float), (len(p0),)) + 2 * EPS
    dd = w if depth is None else np.broadcast_to(np.asarray(depth, float), (len(p0),)) + 2 * EPS
    sx, sy, sz = _CUBE_V[:, 0], _CUBE_V[:, 1], _CUBE_V[:, 2]  # (8,)
    mid = 0.5 * (p0 + p1)
    v = (mid[:, None, :] + sx[None, :, None] * (length[:, None, None] * e1[:, None, :])
         + sy[None, :, None] * (w[:, None, None] * e2[:, None, :])
         + sz[None, :, None] * (dd[:, None, None] * e3[:, None, :]))
    f = _CUBE_F[None] + 8 * np.arange(len(p0))[:, None, None]
    return mesh(v.reshape(-1, 3), f.reshape(-1, 3))


def cylinder(radius: float, p0: Sequence[float], p1: Sequence[float], sections: int = 24) -> Mesh:
    """Closed cylinder of ``radius`` from point p0 to point p1."""
    a, b = np.asarray(p0, float), np.asarray(p1, float)
    u = (b - a) / np.linalg.norm(b - a)
    m = trimesh.creation.cylinder(radius=radius + EPS, segment=np.array([a - EPS * u, b + EPS * u]), sections=sections)
    return mesh(m.vertices, m.faces)


def cylinders(radius: float, p0: np.ndarray, p1: np.ndarray, sections: int = 12) -> Mesh:
    """Many closed cylinders (same radius) between point pairs (n, 3)."""
    return combine([cylinder(radius, a, b, sections) for a, b in zip(np.asarray(p0), np.asarray(p1))])


def frustum(r0: float, r1: float, z0: float, z1: float, center_xy: Sequence[float] = (0, 0),
            sections: int = 32) -> Mesh:
    """Closed truncated cone (radius r0 at z0, r1 at z1) about a vertical axis."""
    return loft([circle(r0 + EPS, z0 - EPS, center_xy, sections), circle(r1 + EPS, z1 + EPS, center_xy, sections)])


def cone(radius: float, height: float, base: Sequence[float] = (0, 0, 0), sections: int = 32) -> Mesh:
    """Closed cone with its base circle at ``base`` and apex ``height`` above it."""
    m = trimesh.creation.cone(radius=radius + EPS, height=height + 2 * EPS, sections=sections)
    return moved(mesh(m.vertices, m.faces), t=np.asarray(base, float) - (0.0, 0.0, EPS))


def sphere(radius: float, center: Sequence[float] = (0, 0, 0), subdivisions: int = 2,
           scale: Sequence[float] = (1.0, 1.0, 1.0)) -> Mesh:
    """Closed (ellipsoidal when ``scale`` is not 1) icosphere."""
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    r = radius * np.asarray(scale, float) + EPS
    return mesh(np.asarray(m.vertices) * r + np.asarray(center, float), m.faces)


def torus(major: float, minor: float, center: Sequence[float] = (0, 0, 0), R: np.ndarray | None = None,
          stretch: float = 1.0, sections: tuple[int, int] = (16, 8)) -> Mesh:
    """Closed torus in the local xy plane (stretched along local x: a chain link), rotated, moved."""
    m = trimesh.creation.torus(major, minor + EPS, major_sections=sections[0], minor_sections=sections[1])
    v = np.asarray(m.vertices, float).copy()
    v[:, 0] = np.where(v[:, 0] > 0, v[:, 0] + (stretch - 1) * major, v[:, 0] - (stretch - 1) * major)
    return moved(mesh(v, m.faces), R, center)


def rock(radius: float, center: Sequence[float], seed: int, flatten: float = 0.6, subdivisions: int = 2) -> Mesh:
    """Closed irregular boulder: an icosphere with seeded bumps, squashed vertically."""
    rng = np.random.default_rng(seed)
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    v = np.asarray(m.vertices, float)
    k = rng.normal(size=(6, 3))
    bump = sum(0.12 * np.sin(v @ k[i] * (1.5 + i) + i) for i in range(6)) / 2.0
    v = v * (1.0 + bump)[:, None] * radius * np.array([1.0 + 0.3 * rng.random(), 1.0, flatten])
    return moved(mesh(v, m.faces), rot_z(rng.random() * np.pi), center)


# ---------------------------------------------------------------------------------------------
# Lofts, sweeps, heightfields


def circle(radius: float, z: float, center_xy: Sequence[float] = (0, 0), sections: int = 32) -> np.ndarray:
    """(sections, 3) points of a horizontal circle, counter-clockwise seen from above."""
    a = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    return np.stack([center_xy[0] + radius * np.cos(a), center_xy[1] + radius * np.sin(a),
                     np.full(sections, float(z))], axis=1)


def loft(sections: Sequence[np.ndarray] | np.ndarray, closed: bool = False, cap: bool = True) -> Mesh:
    """Closed surface through a stack of closed loops (S, M, 3) with the same point count.

    closed: join the last loop back to the first (a ring, e.g. stadium stands); otherwise the two
    end loops are capped with fans to their centroids. Faces are oriented outward.
    """
    S = np.asarray(sections, float)
    ns, m = S.shape[:2]
    v = S.reshape(-1, 3)
    idx = np.arange(ns * m).reshape(ns, m)
    rows = ns if closed else ns - 1
    i = np.arange(rows)[:, None]
    j = np.arange(m)[None, :]
    a, b = idx[i, j], idx[i, (j + 1) % m]
    c, d = idx[(i + 1) % ns, (j + 1) % m], idx[(i + 1) % ns, j]
    faces = [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    if not closed and cap:
        c0, c1 = len(v), len(v) + 1
        v = np.concatenate([v, S[0].mean(0, keepdims=True), S[-1].mean(0, keepdims=True)])
        jj = np.arange(m)
        faces.append(np.stack([np.full(m, c0), idx[0, (jj + 1) % m], idx[0, jj]], -1))
        faces.append(np.stack([np.full(m, c1), idx[-1, jj], idx[-1, (jj + 1) % m]], -1))
    out = mesh(v, np.concatenate(faces))
    if _signed_volume(out) < 0:
        out = mesh(out.vertices, out.faces[:, ::-1])
    return out


def _signed_volume(m: Mesh) -> float:
    t = np.asarray(m.vertices)[np.asarray(m.faces)]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def sweep_ring(path_xy: np.ndarray, profile: np.ndarray) -> Mesh:
    """Closed ring solid: a closed profile (P, 2) of (outward offset, z) swept along a closed,
    convex, counter-clockwise xy path (N, 2) using mitred outward normals."""
    path = np.asarray(path_xy, float)
    tang = np.roll(path, -1, axis=0) - np.roll(path, 1, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    normal = np.stack([tang[:, 1], -tang[:, 0]], axis=1)  # outward for a CCW loop
    prof = np.asarray(profile, float)
    xy = path[:, None, :] + prof[None, :, 0:1] * normal[:, None, :]
    sections = np.concatenate([xy, np.broadcast_to(prof[None, :, 1:2], (len(path), len(prof), 1))], axis=2)
    return loft(sections, closed=True)


def rounded_rect(half_x: float, half_y: float, radius: float, n_corner: int = 12, n_side: int = 8) -> np.ndarray:
    """(N, 2) counter-clockwise closed loop of a rounded rectangle centred at the origin."""
    pts = []
    corners = [(half_x - radius, half_y - radius, 0.0), (-half_x + radius, half_y - radius, 0.5 * np.pi),
               (-half_x + radius, -half_y + radius, np.pi), (half_x - radius, -half_y + radius, 1.5 * np.pi)]
    for k, (cx, cy, a0) in enumerate(corners):
        for a in np.linspace(a0, a0 + 0.5 * np.pi, n_corner):
            pts.append((cx + radius * np.cos(a), cy + radius * np.sin(a)))
        nx, ny, _ = corners[(k + 1) % 4]
        end = np.array(pts[-1])
        start = np.array([nx + radius * np.cos(a0 + 0.5 * np.pi), ny + radius * np.sin(a0 + 0.5 * np.pi)])
        for t in np.linspace(0, 1, n_side + 2)[1:-1]:
            pts.append(tuple(end + t * (start - end)))
    return np.array(pts)


def heightfield(x: np.ndarray, y: np.ndarray, z: np.ndarray, base: float) -> Mesh:
    """Closed terrain solid: top surface z[i, j] over (x[j], y[i]), vertical skirts down to a flat
    bottom at ``base`` (a fan, so it costs few faces). The top faces come first."""
    x, y, z = np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)
    ny, nx = z.shape
    X, Y = np.meshgrid(x, y)
    top = np.stack([X, Y, z], -1).reshape(-1, 3)
    n = nx * ny
    idx = np.arange(n).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    quads = np.stack([a, b, c, d], -1).reshape(-1, 4)
    f_top = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    ring = np.concatenate([idx[0, :], idx[1:, -1], idx[-1, -2::-1], idx[-2:0:-1, 0]])  # CCW from above
    k = len(ring)
    bot = top[ring].copy()
    bot[:, 2] = base
    centre = np.array([[0.5 * (x[0] + x[-1]), 0.5 * (y[0] + y[-1]), base]])
    br = n + np.arange(k)  # bottom ring vertex ids
    r1, b1 = np.roll(ring, -1), np.roll(br, -1)
    f_side = np.concatenate([np.stack([ring, br, b1], -1), np.stack([ring, b1, r1], -1)])
    f_bot = np.stack([np.full(k, n + k), b1, br], -1)
    out = mesh(np.concatenate([top, bot, centre]), np.concatenate([f_top, f_side, f_bot]))
    if _signed_volume(out) < 0:
        out = mesh(out.vertices, out.faces[:, ::-1])
    return out


def heightfield_top_faces(z: np.ndarray) -> int:
    """How many of :func:`heightfield`'s first faces are the top surface (to colour them)."""
    ny, nx = np.asarray(z).shape
    return 2 * (ny - 1) * (nx - 1)


def slab(front: np.ndarray, back: np.ndarray) -> Mesh:
    """Closed thin solid between two (rows, cols, 3) point grids (a flag, a sail, a blade): the
    front grid's faces, the back grid's (reversed) and strips joining their borders. The first
    half of the vertices is ``front``, the second ``back`` (for per-vertex uv: tile the grid uv)."""
    front, back = np.asarray(front, float), np.asarray(back, float)
    ny, nx = front.shape[:2]
    n = nx * ny
    idx = np.arange(n).reshape(ny, nx)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    q = np.stack([a, b, c, d], -1).reshape(-1, 4)
    f_front = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    f_back = f_front[:, ::-1] + n
    ring = np.concatenate([idx[0, :], idx[1:, -1], idx[-1, -2::-1], idx[-2:0:-1, 0]])
    r1 = np.roll(ring, -1)
    f_side = np.concatenate([np.stack([ring, ring + n, r1 + n], -1), np.stack([ring, r1 + n, r1], -1)])
    out = mesh(np.concatenate([front.reshape(-1, 3), back.reshape(-1, 3)]), np.concatenate([f_front, f_back, f_side]))
    if _signed_volume(out) < 0:
        out = mesh(out.vertices, out.faces[:, ::-1])
    return out


def grid_uv(rows: int, cols: int, flip_u: bool = False) -> np.ndarray:
    """(rows * cols, 2) uv of a :func:`slab` grid (u along columns, v along rows), both sides."""
    u, v = np.meshgrid(np.linspace(0, 1, cols), np.linspace(0, 1, rows))
    if flip_u:
        u = 1 - u
    uv = np.stack([u, v], -1).reshape(-1, 2)
    return np.concatenate([uv, uv])


def flag_sheet(width: float, height: float, origin: Sequence[float], amplitude: float = 0.12,
               waves: float = 1.5, thickness: float = 0.03, n: tuple[int, int] = (24, 8)) -> tuple[Mesh, np.ndarray]:
    """A gently waving flag hoisted at ``origin`` (top of the hoist edge), flying along +x in the
    xz plane; uv (0, 0) at the bottom of the hoist, so the canton of :func:`us_flag` sits at the
    top next to the pole seen from -y. Returns (closed mesh, uv)."""
    nu, nv = n
    u, v = np.meshgrid(np.linspace(0, 1, nu), np.linspace(0, 1, nv))
    x = u * width
    y = amplitude * np.sin(2 * np.pi * waves * u) * u
    z = (v - 1) * height
    front = np.stack([x, y - thickness / 2, z], -1) + np.asarray(origin, float)
    back = np.stack([x, y + thickness / 2, z], -1) + np.asarray(origin, float)
    return slab(front, back), grid_uv(nv, nu)


def hull(length: float, halfwidth, keel, deck, x0: float = 0.0, n_stations: int = 40,
         n_bottom: int = 16, fullness: float = 4.0, camber: float = 0.05,
         z_levels: Sequence[float] = ()) -> Mesh:
    """Closed boat hull from the transom at x0 to the bow at x0 + length, symmetric about y = 0.

    halfwidth, keel, deck: callables of s in [0, 1] (stern to bow, numpy arrays) giving the
    half-beam, the bottom z and the deck-edge z of each cross-section; the section is a
    superellipse U (exponent ``fullness``: 2 round, 4+ boxy) closed by a cambered deck.
    z_levels: heights (waterline, boot top...) where every section gets a point on both sides,
    so that :func:`colors_by_height` paints crisp horizontal bands there.
    """
    u = np.linspace(0.0, 1.0, n_stations)
    s = 0.5 - 0.5 * np.cos(np.pi * u)
    w = np.maximum(np.asarray(halfwidth(s), float), 1e-3 * length)
    zk, zd = np.asarray(keel(s), float), np.asarray(deck(s), float)
    base = np.linspace(np.pi, 2 * np.pi, n_bottom + 1)
    secs = []
    for i in range(n_stations):
        th = base
        if len(z_levels):
            ez = np.clip((np.asarray(z_levels, float) - zd[i]) / (zd[i] - zk[i]), -0.995, -0.005)
            a = np.arcsin(np.abs(ez) ** (fullness / 2))
            th = np.sort(np.concatenate([base, np.pi + a, 2 * np.pi - a]))
        c, sn = np.cos(th), np.sin(th)
        y = w[i] * np.sign(c) * np.abs(c) ** (2 / fullness)
        z = zd[i] + (zd[i] - zk[i]) * np.sign(sn) * np.abs(sn) ** (2 / fullness)
        pts = np.stack([np.full_like(y, x0 + s[i] * length), y, z], 1)
        top = np.array([[x0 + s[i] * length, 0.0, zd[i] + camber * w[i]]])
        secs.append(np.concatenate([pts, top]))
    return loft(np.array(secs))


def face_centroids(m: Mesh) -> np.ndarray:
    """(F, 3) centroid of each face."""
    return np.asarray(m.vertices)[np.asarray(m.faces)].mean(axis=1)


def colors_by_height(m: Mesh, bands: Sequence[tuple[float, Sequence[int]]]) -> np.ndarray:
    """(F, 3) uint8 face colours: the first band (z_max, rgb) whose z_max is above the face centroid."""
    z = face_centroids(m)[:, 2]
    out = np.empty((len(z), 3), np.uint8)
    out[:] = bands[-1][1]
    done = np.zeros(len(z), bool)
    for zmax, rgb in bands:
        sel = (~done) & (z <= zmax)
        out[sel] = rgb
        done |= sel
    return out


def prism(polygon_xy: np.ndarray, z0: float, z1: float) -> Mesh:
    """Closed vertical prism over a star-shaped (about its centroid) polygon (n, 2)."""
    p = np.asarray(polygon_xy, float)
    lo = np.concatenate([p, np.full((len(p), 1), z0 - EPS)], 1)
    hi = np.concatenate([p, np.full((len(p), 1), z1 + EPS)], 1)
    return loft([lo, hi])


def gable_roof(x0: float, x1: float, y0: float, y1: float, z_eave: float, z_ridge: float,
               overhang: float = 0.4) -> Mesh:
    """Closed gable-roof prism with its ridge along x."""
    ym = 0.5 * (y0 + y1)
    tri = lambda x: np.array([[x, y0 - overhang, z_eave - 0.2], [x, y1 + overhang, z_eave - 0.2], [x, ym, z_ridge]])
    return loft([tri(x0 - overhang), tri(x1 + overhang)])


# ---------------------------------------------------------------------------------------------
# Textured pieces


def quad(center: Sequence[float], u_vec: Sequence[float], v_vec: Sequence[float]) -> tuple[Mesh, np.ndarray]:
    """A one-sided rectangle (decal) spanning ``u_vec`` x ``v_vec`` (full lengths) about ``center``;
    uv (0, 0) at center - u/2 - v/2. Faces face u x v."""
    c, u, w = (np.asarray(a, float) for a in (center, u_vec, v_vec))
    v = np.array([c - u / 2 - w / 2, c + u / 2 - w / 2, c + u / 2 + w / 2, c - u / 2 + w / 2])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    return mesh(v, [[0, 1, 2], [0, 2, 3]]), uv


def textured_box(extents: Sequence[float], center: Sequence[float] = (0, 0, 0), yaw: float = 0.0,
                 uv_rect: dict | None = None) -> tuple[Mesh, np.ndarray]:
    """Box with 4 vertices per face so each face maps the texture upright as seen from outside.

    uv_rect: optional {face: (u0, v0, u1, v1)} for faces '+x', '-x', '+y', '-y', '+z', '-z' to map
    only part of the image (default: the whole image on every face). Pass solid=True to
    ``SceneBuilder.add`` (the unmerged corners make trimesh call it open).
    """
    h = 0.5 * np.asarray(extents, float) + EPS
    ex, ey, ez = np.eye(3)
    spec = {"+x": (ex, ey, ez), "-x": (-ex, -ey, ez), "+y": (ey, -ex, ez), "-y": (-ey, ex, ez),
            "+z": (ez, ex, ey), "-z": (-ez, ex, -ey)}
    verts, uvs, faces = [], [], []
    for k, (name, (n, u, w)) in enumerate(spec.items()):
        hn, hu, hw = abs(n @ h), abs(u @ h), abs(w @ h)
        c = n * hn
        verts += [c - u * hu - w * hw, c + u * hu - w * hw, c + u * hu + w * hw, c - u * hu + w * hw]
        u0, v0, u1, v1 = (uv_rect or {}).get(name, (0.0, 0.0, 1.0, 1.0))
        uvs += [[u0, v0], [u1, v0], [u1, v1], [u0, v1]]
        faces += [[4 * k, 4 * k + 1, 4 * k + 2], [4 * k, 4 * k + 2, 4 * k + 3]]
    m = moved(mesh(np.array(verts), faces), rot_z(yaw), center)
    return m, np.array(uvs)


def window_grid(origin: Sequence[float], along: Sequence[float], normal: Sequence[float], n_cols: int,
                n_rows: int, spacing: tuple[float, float], size: tuple[float, float],
                frame: float = 0.08, depth: float = 0.12, mullion: bool = True,
                sill: bool = True) -> tuple[Mesh, Mesh]:
    """Windows on a vertical facade: (frames, panes), each a batch of disjoint closed boxes.

    origin: the point on the wall at the lower-left window's centre; along: horizontal vector on
    the facade; normal: outward horizontal normal; spacing: (dx, dz) between window centres;
    size: (width, height) of each window. Frames stand ``depth`` proud of the wall, the panes
    (glass) a third of that; a mullion splits each window; a sill ledge sits under it.
    """
    o, a, nrm = (np.asarray(v, float) for v in (origin, along, normal))
    a, nrm = a / np.linalg.norm(a), nrm / np.linalg.norm(nrm)
    up = np.array([0.0, 0.0, 1.0])
    w, hgt = size
    cols, rows = np.meshgrid(np.arange(n_cols), np.arange(n_rows))
    cen = o[None] + cols.reshape(-1, 1) * spacing[0] * a[None] + rows.reshape(-1, 1) * spacing[1] * up[None]
    yaw = float(np.arctan2(a[1], a[0]))
    fo = cen + nrm * depth / 2
    hw, hh = w / 2, hgt / 2
    c, e = [], []
    for sgn in (-1, 1):  # stiles, full height
        c.append(fo + a * (hw - frame / 2) * sgn), e.append((frame, depth, hgt))
    for sgn in (-1, 1):  # head and bottom rail, between the stiles
        c.append(fo + up * (hh - frame / 2) * sgn), e.append((w - 2 * frame, depth, frame))
    if mullion:
        c.append(cen + nrm * depth * 0.4), e.append((frame * 0.7, depth * 0.8, hgt - 2 * frame - 0.01))
    if sill:
        c.append(cen + nrm * depth - up * (hh + frame * 0.3)), e.append((w + 2 * frame, 2 * depth, frame * 0.6))
    k = len(cen)
    centers = np.concatenate(c)
    ext = np.concatenate([np.broadcast_to(np.asarray(x, float), (k, 3)) for x in e])
    frames = boxes(centers, ext, yaw)
    panes = boxes(cen + nrm * depth * 0.15, (w - 2 * frame, depth * 0.3, hgt - 2 * frame), yaw)
    return frames, panes
