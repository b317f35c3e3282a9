"""The certificate (step 2): bounding ball of a piece's control hull, field lower bound, then the exact test;
pieces that fail are halved by de Casteljau down to ``max_depth``. Also the final dense clearance check (step 5)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..trajectory import Trajectory, split_bezier


@dataclass(frozen=True, eq=False)
class Certificate:
    """Which sub-pieces of which pieces passed the hull test."""

    ok: bool
    """Every piece is covered by certified sub-pieces."""
    piece: np.ndarray
    """(q,) int: the piece each certified sub-piece belongs to (sorted by piece, then u0)."""
    u0: np.ndarray
    """(q,) local start parameter of each sub-piece."""
    u1: np.ndarray
    """(q,) local end parameter."""
    control_points: np.ndarray
    """(q, d+1, 3) control points of the certified sub-pieces."""
    failed: np.ndarray
    """(f,) int: pieces not certified at max depth (empty when ok)."""
    exact_queries: int
    """Exact clearance queries spent."""

    def trajectory(self, durations: np.ndarray) -> Trajectory:
        """The certified sub-pieces as a Trajectory, given the pieces' durations (s)."""
        return Trajectory(self.control_points, (self.u1 - self.u0) * np.asarray(durations)[self.piece])


def _balls(cp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = cp.min(axis=1), cp.max(axis=1)
    c = 0.5 * (lo + hi)
    r = np.linalg.norm(cp - c[:, None], axis=2).max(axis=1)
    return c, r


def balls_free(collider, centres: np.ndarray, radii: np.ndarray, margin: float) -> tuple[np.ndarray, int]:
    """(n,) bool: all points within ``radii`` of ``centres`` keep clearance >= margin; and exact queries used.

    Field lower bound first. Where it is not enough and the exact test could still pass (the exact
    clearance is at most lb + 2 error_bound + sqrt(3) voxel), the centre must be outside every
    solid with exact clearance >= margin + r.
    """
    f = collider.field
    need = margin + radii
    lb = f.lower_bound(centres)
    ok = lb >= need
    hope = ~ok & np.isfinite(lb) & (lb + 2.0 * f.error_bound + np.sqrt(3.0) * f.voxel >= need)
    idx = np.flatnonzero(hope)
    if len(idx):
        out = ~collider.inside(centres[idx])
        if out.any():
            j = idx[out]
            out[out] = collider.clearance(centres[j]) >= need[j]
        ok[idx] = out
    return ok, int(len(idx))


def certify(collider, control_points: np.ndarray, margin: float, max_depth: int = 10) -> Certificate:
    """Certify Bezier pieces (m, d+1, 3) by their control hulls, halving by de Casteljau where needed."""
    cp = np.asarray(control_points, float)
    piece = np.arange(len(cp))
    u0, u1 = np.zeros(len(cp)), np.ones(len(cp))
    keep: list[tuple] = []
    failed = np.zeros(0, int)
    exact = 0
    for depth in range(max_depth + 1):
        if len(cp) == 0:
            break
        c, r = _balls(cp)
        ok, n_ex = balls_free(collider, c, r, margin)
        exact += n_ex
        keep.append((cp[ok], piece[ok], u0[ok], u1[ok]))
        bad = ~ok
        if not bad.any():
            break
        if depth == max_depth:
            failed = np.unique(piece[bad])
            break
        left, right = split_bezier(cp[bad], 0.5)
        um = 0.5 * (u0[bad] + u1[bad])
        cp = np.concatenate([left, right])
        piece = np.concatenate([piece[bad], piece[bad]])
        u0, u1 = np.concatenate([u0[bad], um]), np.concatenate([um, u1[bad]])
    P = np.concatenate([k[0] for k in keep])
    pc = np.concatenate([k[1] for k in keep]).astype(int)
    a = np.concatenate([k[2] for k in keep])
    b = np.concatenate([k[3] for k in keep])
    order = np.lexsort((a, pc))
    return Certificate(len(failed) == 0, pc[order], a[order], b[order], P[order], failed, exact)


def _certify_quick(collider, cp: np.ndarray, margin: float, max_depth: int) -> bool:
    """The verdict of :func:`certify` only."""
    cpx = np.asarray(cp, float)
    for depth in range(max_depth + 1):
        ok, _ = balls_free(collider, *_balls(cpx), margin)
        if ok.all():
            return True
        if depth == max_depth:
            return False
        cpx = np.concatenate(split_bezier(cpx[~ok], 0.5))
    return True


def final_check(collider, traj: Trajectory, margin: float, spacing: float | None = None) -> tuple[bool, float]:
    """(dense samples are outside solids with exact clearance >= margin, exact min clearance over them).

    Samples at most ``spacing`` metres apart along the path (default: half a voxel, at most
    margin / 2). The minimum is exact over the samples: they are visited in increasing order of
    the field's lower bound, with exact distances, until the bound exceeds the best exact value.
    ("Exact" is the collider's clearance: on a ray engine with distance queries, Open3D, a lower
    bound within twice its float32 tolerance of the exact distance, so the check stays sound.)
    """
    f = collider.field
    if spacing is None:
        spacing = 0.5 * f.voxel if margin <= 0 else min(0.5 * f.voxel, 0.5 * margin)
    t0, _ = traj.piece_samples(32)
    vmax = float(np.linalg.norm(traj.velocity(t0), axis=1).max())
    n = int(min(max(np.ceil(1.05 * vmax * traj.duration / spacing), 2 * traj.n_pieces + 1), 400_000))
    t = np.linspace(0.0, traj.duration, n)
    pts = traj.position(t)
    lb = f.lower_bound(pts)
    order = np.argsort(lb)
    best, free, i, batch = np.inf, True, 0, 32
    while i < len(order):
        idx = order[i:i + batch]
        if lb[idx[0]] >= best:
            break
        d = collider.clearance(pts[idx])
        unsure = lb[idx] <= 0
        if unsure.any():
            inside = collider.inside(pts[idx[unsure]])
            if inside.any():
                free = False
                d[np.flatnonzero(unsure)[inside]] *= -1.0
        best = min(best, float(d.min()))
        i += batch
        batch *= 2
    return bool(free and best >= margin), best
