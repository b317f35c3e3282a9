"""Brute-force exact point-triangle distances in float64 (Ericson, Real-Time Collision Detection 5.1.5),
independent of every ray engine and of trimesh's rtree search: the reference the tests hold the
collider's clearance, the distance field and the roadmap's margin to."""

from __future__ import annotations

import numpy as np


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(n, 3) closest points on triangles (a, b, c) (n, 3) each to points p (n, 3)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in, w_in = vb / denom, vc / denom
        out = a + v_in[:, None] * ab + w_in[:, None] * ac  # interior (overwritten below where not)
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    regions = [  # Ericson's order: the first that matches wins
        ((d1 <= 0) & (d2 <= 0), a),
        ((d3 >= 0) & (d4 <= d3), b),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + np.nan_to_num(t_ab)[:, None] * ab),
        ((d6 >= 0) & (d5 <= d6), c),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + np.nan_to_num(t_ac)[:, None] * ac),
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), b + np.nan_to_num(t_bc)[:, None] * (c - b)),
    ]
    for m, q in reversed(regions):
        out = np.where(m[:, None], q, out)
    return out


def exact_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray, chunk: int = 256) -> np.ndarray:
    """(n,) float64 metres: distance of every point (n, 3) to the nearest triangle.

    Every triangle whose bounding box is not farther than the nearest vertex (an upper bound of
    the answer) is tried exactly; the others cannot be nearer."""
    p = np.atleast_2d(np.asarray(points, float))
    v = np.asarray(vertices, float)
    tri = v[np.asarray(faces)]
    lo, hi = tri.min(1), tri.max(1)
    out = np.full(len(p), np.inf)
    if len(tri) == 0:
        return out
    used = np.unique(np.asarray(faces))
    for i in range(0, len(p), chunk):
        q = p[i:i + chunk]
        upper = np.sqrt(((q[:, None, :] - v[used][None]) ** 2).sum(-1).min(1))  # nearest vertex
        gap = np.maximum(np.maximum(lo[None] - q[:, None], q[:, None] - hi[None]), 0.0)
        qi, ti = np.nonzero(np.sqrt((gap ** 2).sum(-1)) <= upper[:, None] * (1 + 1e-12) + 1e-12)
        d = np.linalg.norm(closest_on_triangles(q[qi], tri[ti, 0], tri[ti, 1], tri[ti, 2]) - q[qi], axis=1)
        best = np.full(len(q), np.inf)
        np.minimum.at(best, qi, d)
        out[i:i + chunk] = best
    return out
