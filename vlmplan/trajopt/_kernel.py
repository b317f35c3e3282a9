"""The JAX cost kernel (private): one ``jax.jit(jax.value_and_grad)`` of the dimensionless cost, compiled
once per padded shape (a problem's arrays are converted to JAX once, by ``_problem_types._device``).
JAX is imported on first use."""

from __future__ import annotations

import time
from functools import lru_cache

import numpy as np


@lru_cache(maxsize=1)
def _kernels():
    from types import SimpleNamespace

    import jax
    import jax.numpy as jnp
    from jax.scipy.ndimage import map_coordinates

    def control_points(z, D):
        ns = D["x0_s"].size
        zs = z[:ns].reshape(D["x0_s"].shape)
        S = D["x0_s"] + D["scale_s"][..., None] * jnp.einsum("nkd,nde->nke", zs, D["proj"])
        I = D["x0_i"] + D["scale_i"][..., None] * z[ns:].reshape(D["x0_i"].shape)
        local = jnp.concatenate([S[:-1], S[1:], I], axis=1)
        return jnp.einsum("mrk,mkd->mrd", D["A"], local)

    def terms(z, D):
        P = control_points(z, D)
        snap = jnp.sum(D["w_snap"] * jnp.einsum("mrd,rs,msd->m", P, D["Q"], P))
        pts = jnp.einsum("sk,skd->sd", D["B_s"], P[D["s_piece"]])
        g = ((pts - D["origin"]) * D["inv_voxel"]).T
        dist = map_coordinates(D["values"], [g[0], g[1], g[2]], order=1, mode="nearest")
        out = jnp.sum(jax.nn.relu(D["box_lo"] - pts) ** 2 + jax.nn.relu(pts - D["box_hi"]) ** 2, axis=1)
        col = jnp.sum(D["s_w"] * (jax.nn.relu(D["soft"] - dist) ** 2 + out)) * D["inv_voxel"] ** 2
        pw = jnp.einsum("kr,krd->kd", D["B_w"], P[D["w_piece"]])
        wpt = jnp.sum(D["w_w"] * jnp.sum((pw - D["w_target"]) ** 2, axis=1))
        ctrl = jnp.sum(D["w_ctrl"] * jnp.sum((P - D["P0"]) ** 2, axis=(1, 2)))
        jerk = jnp.sum(D["w_jerk"] * jnp.einsum("mrd,rs,msd->m", P, D["Qj"], P))
        return jnp.stack([snap, col, wpt, ctrl, jerk])

    def cost(z, D, W):
        t = terms(z, D)
        return jnp.dot(W, t), t

    return SimpleNamespace(jax=jax, jnp=jnp, vg=jax.jit(jax.value_and_grad(cost, has_aux=True)))


_COMPILED: dict = {}


def _shape_key(D: dict):
    return tuple((k, np.shape(v), np.asarray(v).dtype.str) for k, v in sorted(D.items()))


def _compiled(D: dict):
    """(the compiled value-and-grad for these shapes, seconds spent compiling it now: 0 if cached)."""
    t = time.perf_counter()
    K = _kernels()  # the first call also imports jax: counted as compile time
    key = _shape_key(D)
    if key in _COMPILED:
        return _COMPILED[key], 0.0
    if len(_COMPILED) >= 32:  # bound the memory held by compiled kernels
        _COMPILED.clear()
    with K.jax.enable_x64(True):
        z = np.zeros(int(D["x0_s"].size + D["x0_i"].size))
        fn = K.vg.lower(z, D, np.ones(5)).compile()
    _COMPILED[key] = fn
    return fn, time.perf_counter() - t
