"""The distance field: signed distance on a voxel grid, and its guaranteed lower bound of clearance.

The contract (:class:`DistanceField`): at every voxel centre c outside the solids,
``exact clearance(c) >= values(c) - error_bound``, and ``values(c) > 0`` only at centres outside
every solid. For any point p, ``lower_bound(p) = max over the 8 surrounding centres of
values(c) - error_bound - |p - c|`` is then a guaranteed lower bound of the clearance (distance is
1-Lipschitz), and a positive value certifies that p is not inside a solid (the segment from an
outside centre c to p stays farther than 0 from every face, so it does not cross the surface).
Tests check both claims against exact point-triangle distances.

Two constructions, chosen by the collider's ray engine (vlmplan.raycast):

Exact near the surface (engines with distance queries: ``open3d``)
    *Marked* cells are those whose cube meets a triangle's bounding box (triangles outside the
    grid are clipped to its boundary cells). Within ``band_voxels`` voxels of a marked cell the
    value is the engine's distance less its rounding tolerance (a lower bound); farther out it is
    ``(EDT to the nearest marked centre) - sqrt(3)/2 h``, also a lower bound (the nearest surface
    point lies in a marked cube). ``error_bound`` is 0: the values already are lower bounds.
Covering samples (engines without: ``embree``)
    The surface is sampled at spacing ``s = h/2``; sample voxels and voxel centres inside solids
    are occupied, and a Euclidean distance transform gives each free centre's distance to the
    nearest occupied centre. Every surface point is within ``s`` of a sample and every sample
    within ``sqrt(3)/2 h`` of its voxel centre, so ``error_bound = s + sqrt(3)/2 h``.

Inside tests (both): a segment between two 6-adjacent unmarked centres lies in their two cubes,
which meet no triangle, so it crosses no face: inside-ness is constant on each 6-connected
component of unmarked cells. A component with a cell outside every solid's box is outside; any
other component is decided by up to five members (all of them when those disagree). A marked
centre c in a solid's box takes the answer of a decided 6-neighbour u when the clearance bounds
(exact band) give lower(c) + lower(u) > h: the segment c-u then stays clear of every face. Only
the marked centres left are tested one by one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

REPRESENTATIVES = 5
"""Members tested per unmarked component that lies within the solids' boxes."""


@dataclass(frozen=True, eq=False)
class DistanceField:
    """Signed distance on a regular grid (positive in free space), metres, world frame."""

    origin: np.ndarray
    """(3,) metres: world position of voxel centre (0, 0, 0)."""
    voxel: float
    """Voxel edge h, metres."""
    values: np.ndarray
    """(nx, ny, nz) float32: grid distance at voxel centres (negative inside solids)."""
    error_bound: float
    """Metres: true distance at a free centre >= values - error_bound."""

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.values.shape)

    @property
    def upper(self) -> np.ndarray:
        """(3,) metres: world position of the last voxel centre."""
        return self.origin + (np.array(self.values.shape) - 1) * self.voxel

    def _corners(self, points: np.ndarray):
        g = (np.asarray(points, float) - self.origin) / self.voxel
        hi = np.array(self.values.shape) - 1
        base = np.clip(np.floor(g), 0, hi - 1).astype(np.int64)
        frac = g - base
        return g, base, frac

    def interpolate(self, points: np.ndarray) -> np.ndarray:
        """(n,) trilinear interpolation of the grid at points (n, 3); clamped outside the grid."""
        g, base, frac = self._corners(points)
        frac = np.clip(frac, 0.0, 1.0)
        out = np.zeros(len(g))
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    w = ((frac[:, 0] if dx else 1 - frac[:, 0]) * (frac[:, 1] if dy else 1 - frac[:, 1])
                         * (frac[:, 2] if dz else 1 - frac[:, 2]))
                    out += w * self.values[base[:, 0] + dx, base[:, 1] + dy, base[:, 2] + dz]
        return out

    def lower_bound(self, points: np.ndarray) -> np.ndarray:
        """(n,) metres: guaranteed lower bound of the clearance at points (n, 3).

        Positive means the point is free with at least that clearance; <= 0 means unknown.
        Points outside the grid get -inf.
        """
        pts = np.asarray(points, float)
        g, base, _ = self._corners(pts)
        best = np.full(len(pts), -np.inf)
        for dx in (0, 1):
            for dy in (0, 1):
                for dz in (0, 1):
                    idx = base + (dx, dy, dz)
                    c = self.origin + idx * self.voxel
                    val = self.values[idx[:, 0], idx[:, 1], idx[:, 2]] - self.error_bound
                    best = np.maximum(best, val - np.linalg.norm(pts - c, axis=1))
        outside = np.any((g < -1e-9) | (g > np.array(self.values.shape) - 1 + 1e-9), axis=1)
        best[outside] = -np.inf
        return best


@dataclass(frozen=True)
class Grid:
    """A regular grid of voxel centres."""

    origin: np.ndarray
    """(3,) metres: world position of centre (0, 0, 0)."""
    voxel: float
    """Voxel edge h, metres."""
    shape: tuple[int, int, int]
    """Centres per axis."""

    def centres(self, ijk: np.ndarray) -> np.ndarray:
        """(n, 3) metres: world positions of the centres ijk (n, 3)."""
        return self.origin + np.asarray(ijk) * self.voxel


def field_grid(region: np.ndarray, voxel: float | None = None, max_voxels: int = 2_000_000) -> Grid:
    """The grid over ``region`` (2, 3) metres grown by 3 voxels; voxel None = about max_voxels of them."""
    lo, hi = np.asarray(region[0], float), np.asarray(region[1], float)
    if voxel is None:
        voxel = float(np.cbrt(np.prod(hi - lo) / max_voxels))
    voxel = float(voxel)
    lo = lo - 3 * voxel
    hi = hi + 3 * voxel
    shape = np.maximum(np.ceil((hi - lo) / voxel).astype(int) + 1, 2)
    return Grid(lo, voxel, tuple(int(s) for s in shape))


def build_distance_field(col, region: np.ndarray, voxel: float | None = None, max_voxels: int = 2_000_000,
                         band_voxels: int = 4) -> DistanceField:
    """Distance field of collider ``col`` over ``region`` (2, 3) grown by 3 voxels (module docstring).

    ``band_voxels``: width of the exact band (voxels) where the collider has distance queries.
    """
    grid = field_grid(region, voxel, max_voxels)
    marked = mark_triangle_cells(col.scene.vertices, col.scene.faces, grid)
    if not col.has_distance:
        return _covering_field(col, grid, marked, inside_cells(col, grid, marked))
    if not marked.any():
        return DistanceField(grid.origin, grid.voxel, np.full(grid.shape, np.inf, np.float32), 0.0)
    base = clearance_lower_bounds(col, grid, marked, band_voxels)
    return _exact_band_field(grid, base, inside_cells(col, grid, marked, base))


def clearance_lower_bounds(col, grid: Grid, marked: np.ndarray, band_voxels: int) -> np.ndarray:
    """(nx, ny, nz) float64 metres: a lower bound of the clearance at every centre, the collider's
    (exact less its tolerance) within ``band_voxels`` voxels of a marked cell, the EDT bound beyond."""
    h = grid.voxel
    edt = ndimage.distance_transform_edt(~marked)
    base = edt * h - np.sqrt(3) / 2 * h  # lower bound: the nearest surface point is in a marked cube
    band = np.argwhere(edt <= band_voxels)
    base[tuple(band.T)] = col.clearance(grid.centres(band))
    return base


def _exact_band_field(grid: Grid, base: np.ndarray, inside: np.ndarray) -> DistanceField:
    h = grid.voxel
    values = np.where(inside, -base, base).astype(np.float32)
    # float32 rounding must not raise a value above its (float64) lower bound
    up = values.astype(np.float64) > np.where(inside, -base, base)
    values[up] = np.nextafter(values[up], np.float32(-np.inf))
    return DistanceField(grid.origin, h, values, 0.0)


def _covering_field(col, grid: Grid, marked: np.ndarray, inside: np.ndarray) -> DistanceField:
    h, shape = grid.voxel, grid.shape
    spacing = 0.5 * h
    error_bound = spacing + np.sqrt(3) / 2 * h
    hi = grid.centres(np.array(shape) - 1)
    samples = sample_surface_covering(col.scene.vertices, col.scene.faces, spacing, grid.origin, hi)
    ijk = np.rint((samples - grid.origin) / h).astype(np.int64)
    keep = np.all((ijk >= 0) & (ijk < shape), axis=1)
    occ = np.zeros(shape, bool)
    occ[tuple(ijk[keep].T)] = True
    # surfaces beyond the grid: their boundary cells (a projection onto the box is non-expansive)
    occ |= _boundary_marks(col.scene.vertices, col.scene.faces, grid)
    occ |= inside
    if not occ.any():
        return DistanceField(grid.origin, h, np.full(shape, np.inf, np.float32), error_bound)
    d_out = ndimage.distance_transform_edt(~occ) * h
    d_in = ndimage.distance_transform_edt(inside) * h
    values = np.where(inside, -d_in, d_out).astype(np.float32)
    return DistanceField(grid.origin, h, values, error_bound)


# ---- marking ---------------------------------------------------------------------------------
def _cell_ranges(vertices: np.ndarray, faces: np.ndarray, grid: Grid):
    """Per triangle, the first and last cell (F, 3) each whose cube meets its bounding box,
    clipped to the grid, and whether the box lies wholly inside the grid (F,)."""
    tri = vertices[faces]
    tmin, tmax = tri.min(1), tri.max(1)
    eps = 1e-6
    a = np.ceil((tmin - grid.origin) / grid.voxel - 0.5 - eps).astype(np.int64)
    b = np.floor((tmax - grid.origin) / grid.voxel + 0.5 + eps).astype(np.int64)
    top = np.array(grid.shape) - 1
    within = np.all((a >= 0) & (b <= top), axis=1)
    return np.clip(a, 0, top), np.clip(b, 0, top), within


def mark_triangle_cells(vertices: np.ndarray, faces: np.ndarray, grid: Grid) -> np.ndarray:
    """(nx, ny, nz) bool: cells whose (closed) cube meets some triangle's bounding box; a triangle
    outside the grid marks the boundary cells its box projects onto."""
    out = np.zeros(grid.shape, bool)
    if len(faces) == 0:
        return out
    a, b, _ = _cell_ranges(vertices, faces, grid)
    _mark_ranges(out, a, b)
    return out


def _boundary_marks(vertices: np.ndarray, faces: np.ndarray, grid: Grid) -> np.ndarray:
    out = np.zeros(grid.shape, bool)
    if len(faces):
        a, b, within = _cell_ranges(vertices, faces, grid)
        _mark_ranges(out, a[~within], b[~within])
    return out


def _mark_ranges(out: np.ndarray, a: np.ndarray, b: np.ndarray, small: int = 4) -> None:
    """Set out[a_i : b_i + 1] (inclusive boxes of cells) for every row i."""
    n = b - a + 1
    s1, s2 = out.shape[1], out.shape[2]
    flat = out.reshape(-1)
    lin = (a[:, 0] * s1 + a[:, 1]) * s2 + a[:, 2]
    is_small = np.all(n <= small, axis=1)
    ns, ls = n[is_small], lin[is_small]
    for dx in range(small):
        mx = ns[:, 0] > dx
        for dy in range(small):
            mxy = mx & (ns[:, 1] > dy)
            for dz in range(small):
                m = mxy & (ns[:, 2] > dz)
                if m.any():
                    flat[ls[m] + (dx * s1 + dy) * s2 + dz] = True
    for i in np.flatnonzero(~is_small):
        out[a[i, 0]:b[i, 0] + 1, a[i, 1]:b[i, 1] + 1, a[i, 2]:b[i, 2] + 1] = True


# ---- inside ----------------------------------------------------------------------------------
def _in_solid_boxes(col, grid: Grid) -> np.ndarray:
    """(nx, ny, nz) bool: centres within some solid part's bounding box."""
    out = np.zeros(grid.shape, bool)
    plo, phi, _ = col.solid_boxes
    top = np.array(grid.shape) - 1
    for lo, hi in zip(plo, phi):
        a = np.clip(np.ceil((lo - grid.origin) / grid.voxel).astype(int), 0, top)
        b = np.clip(np.floor((hi - grid.origin) / grid.voxel).astype(int), 0, top)
        if np.all(b >= a):
            out[a[0]:b[0] + 1, a[1]:b[1] + 1, a[2]:b[2] + 1] = True
    return out


def inside_cells(col, grid: Grid, marked: np.ndarray, lower: np.ndarray | None = None) -> np.ndarray:
    """(nx, ny, nz) bool: voxel centres inside a solid part (see the module docstring).

    ``lower`` (nx, ny, nz): lower bounds of the clearance at the centres, if known; a marked centre
    c then takes the answer of a 6-neighbour u already decided when lower(c) + lower(u) > h (every
    point of the segment c-u keeps clearance > 0, so the segment crosses no face).
    """
    out = np.zeros(grid.shape, bool)
    if not col.has_solids:
        return out
    inbox = _in_solid_boxes(col, grid)
    _unmarked_components(col, grid, marked, inbox, out)
    near = np.flatnonzero((marked & inbox).reshape(-1))
    if lower is not None and len(near):
        near = _inherit(out, ~marked | ~inbox, lower, grid.voxel, near)
    if len(near):
        ijk = np.column_stack(np.unravel_index(near, grid.shape))
        out.reshape(-1)[near] = col.inside(grid.centres(ijk))
    return out


def _inherit(out: np.ndarray, known: np.ndarray, lower: np.ndarray, h: float, cells: np.ndarray,
             rounds: int = 6) -> np.ndarray:
    """Decide the flat ``cells`` from decided 6-neighbours (see inside_cells); returns those left."""
    shape = out.shape
    status, known, low = out.reshape(-1), known.reshape(-1).copy(), lower.reshape(-1)
    strides = (shape[1] * shape[2], shape[2], 1)
    for _ in range(rounds):
        ijk = np.unravel_index(cells, shape)
        got = np.zeros(len(cells), bool)
        val = np.zeros(len(cells), bool)
        clash = np.zeros(len(cells), bool)
        for axis in range(3):
            for step in (-1, 1):
                inside_grid = (ijk[axis] + step >= 0) & (ijk[axis] + step < shape[axis])
                nb = np.where(inside_grid, cells + step * strides[axis], cells)
                use = inside_grid & known[nb] & (low[cells] + low[nb] > h * (1 + 1e-9))
                clash |= use & got & (status[nb] != val)
                val = np.where(use & ~got, status[nb], val)
                got |= use
        done = got & ~clash
        if not done.any():
            break
        status[cells[done]] = val[done]
        known[cells[done]] = True
        cells = cells[~done]
    return cells


def _unmarked_components(col, grid: Grid, marked: np.ndarray, inbox: np.ndarray, out: np.ndarray) -> None:
    """Set ``out`` on every unmarked centre: its 6-connected component's answer."""
    labels, n = ndimage.label(~marked)
    if n == 0:
        return
    # components with a centre outside every solid's box are outside; test the others
    touches_outside = np.zeros(n + 1, bool)
    touches_outside[np.unique(labels[~inbox & ~marked])] = True
    cand = np.flatnonzero(~touches_outside)
    cand = cand[cand > 0]
    if len(cand) == 0:
        return
    flat = labels.reshape(-1)
    out_flat = out.reshape(-1)  # a view: out is contiguous
    members = np.flatnonzero(np.isin(flat, cand))
    members = members[np.argsort(flat[members], kind="stable")]
    comp = flat[members]
    starts = np.flatnonzero(np.r_[True, comp[1:] != comp[:-1]])
    sizes = np.diff(np.r_[starts, len(members)])
    k = np.minimum(sizes, REPRESENTATIVES)
    # up to five members spread over each component's cells (in index order)
    pick = np.concatenate([s + (np.arange(m) * size) // m for s, size, m in zip(starts, sizes, k)])
    rep_inside = col.inside(grid.centres(np.column_stack(np.unravel_index(members[pick], grid.shape))))
    votes = np.bincount(np.repeat(np.arange(len(starts)), k), weights=rep_inside, minlength=len(starts))
    all_in = votes == k
    out_flat[members[np.repeat(all_in, sizes)]] = True
    for g in np.flatnonzero((votes > 0) & ~all_in):  # members disagree: test every cell of that component
        cells = members[starts[g]:starts[g] + sizes[g]]
        out_flat[cells] = col.inside(grid.centres(np.column_stack(np.unravel_index(cells, grid.shape))))


def sample_surface_covering(vertices: np.ndarray, faces: np.ndarray, spacing: float,
                            lo: np.ndarray | None = None, hi: np.ndarray | None = None) -> np.ndarray:
    """(k, 3) points on the triangles such that every surface point is within ``spacing`` of one.

    Each triangle with longest edge L gets a barycentric grid of n = ceil(L / spacing) steps;
    triangles entirely outside [lo, hi] (grown by spacing) are skipped.
    """
    tri = vertices[faces]
    if lo is not None:
        tmin, tmax = tri.min(1), tri.max(1)
        keep = np.all((tmax >= lo - spacing) & (tmin <= hi + spacing), axis=1)
        tri = tri[keep]
    if len(tri) == 0:
        return np.zeros((0, 3))
    edges = np.stack([np.linalg.norm(tri[:, 1] - tri[:, 0], axis=1), np.linalg.norm(tri[:, 2] - tri[:, 1], axis=1),
                      np.linalg.norm(tri[:, 0] - tri[:, 2], axis=1)], 1).max(1)
    n_steps = np.maximum(np.ceil(edges / spacing).astype(np.int64), 1)
    out = [tri.reshape(-1, 3)]
    for n in np.unique(n_steps):
        if n == 1:
            continue
        sel = tri[n_steps == n]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        m = (i + j) <= n
        u, v = (i[m] / n), (j[m] / n)
        w = 1 - u - v
        bary = np.stack([w, u, v], 1)  # (q, 3)
        chunk = max(1, 2_000_000 // len(bary))
        for k in range(0, len(sel), chunk):
            out.append(np.einsum("qk,tkd->tqd", bary, sel[k:k + chunk]).reshape(-1, 3))
    return np.concatenate(out)
