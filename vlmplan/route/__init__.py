"""Stage II-a: generalized TSP with precedence over POI candidate clusters (paper III-B).

The problem. ``dist`` (n, n) holds shortest-path distances between roadmap nodes (the metric
closure of the roadmap; ``inf`` = unreachable). ``clusters[i]`` lists the candidate nodes that
observe POI i, i.e. the paper's V(n_i). A route visits exactly one candidate of every cluster,
visits the clusters named in ``order`` (the paper's L^o) in that order, interleaving the free
clusters (L^u) anywhere, optionally leaves from a fixed ``start`` node (take-off) and arrives at a
fixed ``end`` node (landing), and minimises the summed distance. Every (cluster, candidate) pair is
its own *visit*: a node listed by two clusters is two visits with zero distance between them.

Methods (``method=``). Exact, all solving the same problem and agreeing on its optimum:
``"mtz"`` (the paper's mixed-integer program on HiGHS) and ``"dfj"`` (the assignment MIP with
lazy subtour and precedence cuts) in :mod:`vlmplan.route.mip`, whose docstring states both models
and the deviations from the MIP as printed in the paper (the fixes the MTZ model needs);
``"dp"`` (dynamic programming over the cluster sets that keep the order) and ``"brute"``
(enumeration, for tests) in :mod:`vlmplan.route.search`. Beyond the dp's reach, ``"lns"``
(:mod:`vlmplan.route.lns`): large neighbourhood search over the cluster order with an exact
candidate choice per order, warm-started by greedy, whose gap is proven by the Lagrangian path
relaxation of :mod:`vlmplan.route.bound` (``optimal`` only when that gap closes). Baselines:
``"random"`` (paper's PRM+VLM baseline) and ``"greedy"`` (LM-Nav-like nearest next POI) in
:mod:`vlmplan.route.search`. ``"auto"`` is dp where it fits, else lns; the returned
:class:`RouteSolution` names the method used, and :func:`route_warning` puts a route that is not
proven optimal in one line. Input checking and the visit form (:func:`gtsp_problem`,
:class:`GtspProblem`) live in :mod:`vlmplan.route.problem`.

Layout: ``problem`` (the problem in visit form, the :class:`Tour` a solver returns), ``mip`` (MTZ
and DFJ on HiGHS, with ``highs``, the HiGHS plumbing), ``search`` (dp, brute force, baselines),
``lns`` (the large neighbourhood search), ``bound`` (its lower bound), ``solve`` (the front end
:func:`solve_gtsp`, :class:`RouteSolution`, :func:`verify_solution`, :func:`route_cost`,
:func:`route_warning` and the choice for ``"auto"``) and ``lift`` (:func:`build_route`: from
perception candidates on a roadmap to a roadmap path, the :class:`Route`). The limits live where
they are used and are read at call time: ``search.DP_MAX_TABLE`` (largest dp table, for dp and
``"auto"`` alike), ``search.BRUTE_MAX_CLUSTERS``, ``solve.DP_MAX_CLUSTERS``,
``lns.LNS_TIME_LIMIT_S`` and ``bound.BOUND_ITERATIONS``.
"""

from __future__ import annotations

from .bound import Bound, lower_bound
from .lift import Route, build_route
from .lns import solve_lns
from .mip import RouteMip, build_dfj_model, build_mtz_model, solve_dfj, solve_mtz
from .problem import GtspProblem, Tour, gtsp_problem
from .search import solve_brute, solve_dp, solve_greedy, solve_random
from .solve import METHODS, Method, RouteSolution, route_cost, route_warning, solve_gtsp, verify_solution

__all__ = [
    "solve_gtsp", "RouteSolution", "verify_solution", "route_cost", "route_warning", "METHODS", "Method",
    "GtspProblem", "gtsp_problem", "Tour",
    "RouteMip", "build_mtz_model", "build_dfj_model", "solve_mtz", "solve_dfj",
    "solve_dp", "solve_brute", "solve_greedy", "solve_random", "solve_lns", "lower_bound", "Bound",
    "Route", "build_route",
]
