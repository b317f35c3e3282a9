"""HiGHS plumbing for the route MIPs of :mod:`vlmplan.route.mip`: sparse rows built up in numpy,
added to a HiGHS instance, and one run read back (status, arc values, objective, gap, bound).

``highspy`` is imported on first use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse


class Rows:
    """Accumulates sparse rows lo <= sum(vals * x[cols]) <= hi."""

    def __init__(self) -> None:
        self.r: list[np.ndarray] = []
        self.c: list[np.ndarray] = []
        self.v: list[np.ndarray] = []
        self.lo: list[float] = []
        self.hi: list[float] = []

    def add(self, cols, vals, lo: float, hi: float) -> None:
        cols = np.asarray(cols, np.int64)
        self.r.append(np.full(len(cols), len(self.lo)))
        self.c.append(cols)
        self.v.append(np.broadcast_to(np.asarray(vals, float), cols.shape))
        self.lo.append(lo)
        self.hi.append(hi)

    def add_many(self, rows: np.ndarray, cols: np.ndarray, vals: np.ndarray, lo, hi, count: int) -> None:
        """Add ``count`` rows at once; ``rows`` indexes them from 0."""
        self.r.append(np.asarray(rows, np.int64) + len(self.lo))
        self.c.append(np.asarray(cols, np.int64))
        self.v.append(np.asarray(vals, float))
        self.lo.extend(np.broadcast_to(lo, count).tolist())
        self.hi.extend(np.broadcast_to(hi, count).tolist())

    def matrix(self, ncol: int) -> tuple[sparse.csr_matrix, np.ndarray, np.ndarray]:
        cat = lambda xs: np.concatenate(xs) if xs else np.zeros(0)  # noqa: E731
        A = sparse.csr_matrix((cat(self.v), (cat(self.r), cat(self.c))), shape=(len(self.lo), ncol))
        return A, np.array(self.lo, float), np.array(self.hi, float)


@dataclass(frozen=True)
class MipResult:
    status: str
    x: np.ndarray
    """(a,) arc values of the incumbent (empty without one)."""
    objective: float
    gap: float
    bound: float


def add_rows(h, A: sparse.csr_matrix, lo: np.ndarray, hi: np.ndarray) -> None:
    import highspy

    inf = highspy.kHighsInf
    lo = np.where(np.isinf(lo), -inf, lo)
    hi = np.where(np.isinf(hi), inf, hi)
    h.addRows(A.shape[0], lo, hi, A.nnz, A.indptr[:-1].astype(np.int32), A.indices.astype(np.int32),
              A.data.astype(float))


def solve_highs(h, n_arcs: int, time_limit_s: float | None) -> MipResult:
    """Run HiGHS (again) and read back status, arc values, objective, gap and dual bound."""
    import highspy

    h.setOptionValue("time_limit", highspy.kHighsInf if time_limit_s is None else max(float(time_limit_s), 1e-3))
    h.run()
    status = h.getModelStatus()
    name = {highspy.HighsModelStatus.kOptimal: "optimal", highspy.HighsModelStatus.kInfeasible: "infeasible",
            highspy.HighsModelStatus.kTimeLimit: "time_limit"}.get(status, h.modelStatusToString(status))
    info = h.getInfo()
    has = info.primal_solution_status == 2
    x = np.asarray(h.getSolution().col_value[:n_arcs]) if has else np.zeros(0)
    bound = info.mip_dual_bound if name != "infeasible" else np.inf
    return MipResult(name, x, float(info.objective_function_value), float(info.mip_gap), float(bound))

