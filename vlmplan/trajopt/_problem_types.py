"""The :class:`TrajoptProblem` type (step 3's data: a fixed partition, its certified initial curve and
the cost) and its kernel arrays on the JAX device, converted once per problem."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor

from ..trajectory import Trajectory, snap_matrix
from ..vehicles import Vehicle
from ._certificate import Certificate, _certify_quick, certify
from ._initial import _Initial
from ._kernel import _compiled, _kernels
from ._types import TrajoptConfig

_DEVICE_FIELD: dict = {}


@dataclass(eq=False)
class TrajoptProblem:
    """Stage III as data: a fixed partition, its certified initial curve (z = 0) and the cost.

    ``z`` (``n_var``,) is the padded, dimensionless decision vector of the kernel.
    """

    collider: object
    config: TrajoptConfig
    vehicle: Vehicle
    margin: float
    waypoints: np.ndarray
    """(n, 3) deduplicated waypoints."""
    is_poi: np.ndarray
    """(n,) bool."""
    owner: np.ndarray
    """(n_input,) index into ``waypoints`` of every input waypoint."""
    init: _Initial
    data: dict
    """Padded numpy arrays for the kernel."""
    length_scale: float
    """Metres: median segment length L."""
    snap_ref: tuple[float, float]
    """(m^2/s^7, m^2/s^5): integrated squared snap and jerk per segment of the min-snap interpolating curve."""

    @property
    def durations(self) -> np.ndarray:
        return self.init.T

    @property
    def n_pieces(self) -> int:
        return len(self.init.T)

    @property
    def n_var(self) -> int:
        return int(self.data["x0_s"].size + self.data["x0_i"].size)

    @property
    def z0(self) -> np.ndarray:
        return np.zeros(self.n_var)

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint states (m+1, c+1, 3) and interior points (m, n_int, 3) at z."""
        D = self.data
        ns = D["x0_s"].size
        z = np.asarray(z, float)
        zs = z[:ns].reshape(D["x0_s"].shape)
        S = D["x0_s"] + D["scale_s"][..., None] * np.einsum("nkd,nde->nke", zs, D["proj"])
        I = D["x0_i"] + D["scale_i"][..., None] * z[ns:].reshape(D["x0_i"].shape)
        m = self.n_pieces
        return S[:m + 1], I[:m]

    def control_points(self, z: np.ndarray) -> np.ndarray:
        """(m, d+1, 3) control points at z."""
        S, I = self.unpack(z)
        local = np.concatenate([S[:-1], S[1:], I], axis=1)
        return np.einsum("mrk,mkd->mrd", self.data["A"][:self.n_pieces], local)

    def curve(self, z: np.ndarray) -> Trajectory:
        """The curve at z on this problem's partition and durations (not yet time-scaled)."""
        return Trajectory(self.control_points(z), self.durations)

    def weights(self, w_collision: float | None = None) -> np.ndarray:
        c = self.config
        return np.array([c.w_snap, c.w_collision if w_collision is None else w_collision, c.w_waypoint,
                         c.w_control, c.w_jerk])

    def cost_and_grad(self, z: np.ndarray, w_collision: float | None = None) -> tuple[float, np.ndarray]:
        """(cost, gradient (n_var,)) at z: the jitted float64 kernel."""
        K = _kernels()
        fn, _ = _compiled(self.data)
        with K.jax.enable_x64(True):
            (v, _), g = fn(np.asarray(z, float), _device(self), self.weights(w_collision))
            return float(v), np.asarray(g, np.float64)

    def cost(self, z: np.ndarray, w_collision: float | None = None) -> float:
        return self.cost_and_grad(z, w_collision)[0]

    def cost_terms(self, z: np.ndarray) -> dict[str, float]:
        """The unweighted terms {snap, collision, waypoint, control} at z."""
        K = _kernels()
        fn, _ = _compiled(self.data)
        with K.jax.enable_x64(True):
            (_, parts), _ = fn(np.asarray(z, float), _device(self), self.weights())
            return {k: float(v) for k, v in zip(("snap", "collision", "waypoint", "control", "jerk"), parts)}

    def certify(self, z: np.ndarray) -> Certificate:
        return certify(self.collider, self.control_points(z), self.margin, self.config.max_depth)

    def certified(self, z: np.ndarray) -> bool:
        return _certify_quick(self.collider, self.control_points(z), self.margin, self.config.max_depth)

    def knot_time(self, piece: np.ndarray, u: np.ndarray) -> np.ndarray:
        k = np.concatenate([[0.0], np.cumsum(self.durations)])
        return k[piece] + u * self.durations[piece]

    # ---- preconditioner -------------------------------------------------------------------
    def preconditioner(self) -> tuple[np.ndarray, np.ndarray]:
        """(active variable indices, lower Cholesky factor L of the quadratic terms' Hessian there).

        The Hessian of snap + waypoint + control terms (constant) in z, assembled piece by piece;
        L-BFGS then runs on y = L^T z_active, where those terms are perfectly conditioned.
        """
        cache = self.__dict__.get("_precond")
        if cache is not None:
            return cache
        D, cfg = self.data, self.config
        d, c = cfg.degree, cfg.continuity
        m = self.n_pieces
        n_int = d + 1 - 2 * (c + 1)
        ncol = 2 * (c + 1) + n_int
        ns = D["x0_s"].size
        W = self.weights()
        H = np.zeros((self.n_var, self.n_var))
        Q3 = np.kron(snap_matrix(d), np.eye(3))
        J3 = np.kron(snap_matrix(d, 3), np.eye(3))
        wpk = [[] for _ in range(m)]
        for k in range(len(D["w_w"])):
            if D["w_w"][k] > 0:
                wpk[int(D["w_piece"][k])].append(k)
        for i in range(m):
            # columns of piece i's local vector -> global z indices and 3x3 blocks
            idx, G = [], []
            for side in (0, 1):
                n = i + side
                for k in range(c + 1):
                    idx.extend(((n * (c + 1) + k) * 3 + np.arange(3)).tolist())
                    G.append(D["scale_s"][n, k] * D["proj"][n])
            for j in range(n_int):
                idx.extend((ns + (i * n_int + j) * 3 + np.arange(3)).tolist())
                G.append(D["scale_i"][i, j] * np.eye(3))
            J = np.zeros(((d + 1) * 3, ncol * 3))
            A = D["A"][i]
            for r in range(ncol):
                J[:, 3 * r:3 * r + 3] = np.kron(A[:, r:r + 1], np.eye(3)) @ G[r]
            Hp = (W[0] * D["w_snap"][i] * Q3 + W[4] * D["w_jerk"][i] * J3
                  + W[3] * D["w_ctrl"][i] * np.eye((d + 1) * 3))
            for k in wpk[i]:
                b = D["B_w"][k]
                Hp += W[2] * D["w_w"][k] * np.kron(np.outer(b, b), np.eye(3))
            idx = np.array(idx)
            H[np.ix_(idx, idx)] += 2.0 * J.T @ Hp @ J
        diag = np.diag(H)
        active = np.flatnonzero(diag > 1e-12 * max(diag.max(), 1e-300))
        Ha = H[np.ix_(active, active)]
        Ha[np.diag_indices_from(Ha)] += 1e-10 * np.trace(Ha) / max(len(active), 1)
        try:
            L = cho_factor(Ha, lower=True)[0]
            L = np.tril(L)
        except np.linalg.LinAlgError:
            L = np.diag(np.sqrt(np.maximum(np.diag(Ha), 1e-300)))
        self.__dict__["_precond"] = (active, L)
        return active, L


def _device(prob: TrajoptProblem) -> dict:
    """The kernel data as JAX arrays, converted once per problem (the field once per field)."""
    dev = prob.__dict__.get("_device")
    if dev is None:
        K = _kernels()
        with K.jax.enable_x64(True):
            vals = prob.data["values"]
            hit = _DEVICE_FIELD.get(id(vals))
            if hit is None or hit[0] is not vals:
                _DEVICE_FIELD.clear()
                hit = (vals, K.jnp.asarray(vals))
                _DEVICE_FIELD[id(vals)] = hit
            dev = {k: (hit[1] if k == "values" else K.jnp.asarray(v)) for k, v in prob.data.items()}
        prob.__dict__["_device"] = dev
    return dev
