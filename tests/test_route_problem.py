"""Stage II-a problem: input checking (one clear line each) and the no-route error."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from route_instances import EXACT  # noqa: E402

from vlmplan.errors import InfeasibleRoute
from vlmplan.route import solve_gtsp


DIST = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 1.0], [2.0, 1.0, 0.0]])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(clusters=[[0], []], names=["door", "roof"]), r"cluster 1 \('roof'\) has no candidate"),
        (dict(clusters=[[0], [1]], order=(0, 2)), "order names cluster 2.*only 2 clusters"),
        (dict(clusters=[[0], [1]], order=(1, 1)), "order lists cluster 1 twice"),
        (dict(clusters=[[0], [7]]), "cluster 1 names node 7"),
        (dict(clusters=[[0], [1]], start=5), "start is node 5"),
        (dict(clusters=[[0], [1]], method="tsp"), "unknown routing method 'tsp'; valid: auto, mtz, dfj, dp"),
        (dict(clusters=[[0], [1]], names=["a"]), "1 names for 2 clusters"),
    ],
)
def test_bad_input_is_one_clear_line(kwargs, match):
    with pytest.raises(InfeasibleRoute, match=match) as err:
        solve_gtsp(kwargs.pop("dist", DIST), **kwargs)
    assert "\n" not in str(err.value)


def test_bad_distances():
    with pytest.raises(InfeasibleRoute, match=r"square \(n, n\).*\(2, 3\)"):
        solve_gtsp(np.zeros((2, 3)), [[0]])
    for bad in (np.nan, -1.0, -np.inf):
        d = DIST.copy()
        d[0, 2] = bad
        with pytest.raises(InfeasibleRoute, match=r"dist\[0, 2\]"):
            solve_gtsp(d, [[0], [2]])
    d = np.pad(DIST, ((0, 1), (0, 1)), constant_values=np.nan)  # node 3 is used by nobody
    assert solve_gtsp(d, [[0], [2]]).cost == 2.0


@pytest.mark.parametrize("method", EXACT + ("brute",))
def test_unreachable_pairs(method):
    inf = np.inf
    dist = np.array([[0.0, inf, 1.0], [inf, 0.0, 1.0], [1.0, 1.0, 0.0]])
    sol = solve_gtsp(dist, [[0], [1], [2]], method=method)  # must pass through node 2
    assert sol.cluster_order[1] == 2 and sol.cost == 2.0
    dist[:2, 2] = inf  # node 2 can only come first, then 0 and 1 must be adjacent
    with pytest.raises(InfeasibleRoute, match="no route visits every cluster.*unreachable"):
        solve_gtsp(dist, [[0], [1], [2]], method=method)
    one_way = np.array([[0.0, inf], [1.0, 0.0]])
    with pytest.raises(InfeasibleRoute, match="in the given order"):
        solve_gtsp(one_way, [[0], [1]], order=(0, 1), method=method)


def test_isolated_cluster_is_named():
    dist = np.full((3, 3), np.inf)
    np.fill_diagonal(dist, 0.0)
    dist[0, 1] = 1.0
    with pytest.raises(InfeasibleRoute, match=r"cluster 2 \('mast'\) reach\(es\) no other cluster"):
        solve_gtsp(dist, [[0], [1], [2]], names=["a", "b", "mast"])
