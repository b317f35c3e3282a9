"""Stage III (paper III-C, after Ni et al. 2021): a certified smooth trajectory through the waypoints.

"Start feasible, stay feasible, refine by subdivision":

1. **Initial curve**, certified. ``initial="interpolating"`` (default): one degree-d piece per
   polyline segment through every waypoint, with Catmull-Rom velocities at the waypoints scaled by
   lambda in {1, 1/2, 1/4, 1/8, 0}, lowered where a piece does not certify. At lambda = 0 a piece's
   control points lie on its segment (the curve *is* the segment), so a polyline that is free with
   the margin always certifies. ``initial="control"`` is the paper's construction: the waypoints,
   densified along the segments, are the control points of a clamped degree-d B-spline (cut into
   Bezier pieces), densified further until it certifies. With ``straight_ends`` the first and last
   pieces are straight lead-in / lead-out pieces along the first / last segment (their joint states
   stay on that line), so the vehicle leaves and reaches hover without the infinite path curvature
   that any bent polynomial has at zero speed.
2. **Certificate** (:func:`certify`): a piece is safe when the convex hull of its control points
   keeps the margin: its bounding ball (centre c, radius r) passes
   ``field.lower_bound(c) >= margin + r``, or else the exact test (c outside every solid and
   ``clearance(c) >= margin + r``). A piece that fails is split at u = 1/2 by de Casteljau and the
   halves are tested (their hulls contain the curve), down to ``max_depth``.
3. **Optimisation**. The variables are the Hermite states (position, velocity, acceleration, jerk
   for C3) at the joints of a fixed partition, plus interior control points when
   degree > 2 continuity + 1; each piece is a linear function of the states at its two ends
   (:func:`~vlmplan.trajectory.hermite_matrix`), so continuity holds by construction. The
   dimensionless cost is ``w_snap * sum T^-7 P^T Q4 P / snap_ref + w_jerk * sum T^-5 P^T Q3 P /
   jerk_ref`` (exact integrals of |snap|^2 and |jerk|^2 via Bernstein Gram matrices, normalised by
   the per-segment values of the minimum-snap curve through the waypoints; the jerk term is there
   because snap alone left a larger integral of |jerk| than a plain cubic spline) ``+
   w_collision * sum_s ds/L relu(soft - d(p_s))^2 / h^2`` (trilinear interpolation of the distance
   field, soft = margin + error bound + ``soft_margin_voxels`` voxels h, plus the same penalty
   outside the field's box) ``+ w_waypoint * sum |p(t_k) - w_k|^2 / tol_k^2`` (POI waypoints get the
   tight ``poi_tolerance``) ``+ w_control * sum |P - P_0|^2 / L^2``. It is evaluated by one
   ``jax.jit(jax.value_and_grad)`` kernel in float64 and minimised by scipy L-BFGS-B, in variables
   preconditioned by the Cholesky factor of the (constant) Hessian of the quadratic terms. Every
   ``check_every`` iterations the iterate is certified; if it fails, the step from the last
   certified iterate is halved (up to ``max_backtracks`` times) and the collision weight is raised
   tenfold. An uncertified iterate is never accepted. Arrays are padded to a few bucket sizes so
   that problems of similar size reuse one compiled kernel. The partition (and so the number of
   variables) is fixed during the optimisation; subdivision refines the certificate only, as in
   Ni et al., so the feasible set grows as the certificate gets less conservative.
4. **Timing** (:mod:`vlmplan.vehicles`): durations start as ``L / min(v_max, sqrt(a_max L / 2))``
   per segment (lead pieces take twice their share of time), and the optimised curve is scaled
   uniformly in time so that on dense samples speed and acceleration (and jerk, with a limit)
   reach ``limit_fraction`` of the limits. ``time_optimal=True`` then repeats, while the total time
   drops: give every piece the duration at which it would touch the limits (damped: factor^0.7,
   at most 4x shorter per round, smoothed over neighbours), map the joint states to the new timing
   (derivative k divided by the local factor^k, which keeps the path's tangents and curvature at
   the joints), re-certify (halving the change until it certifies) and re-scale uniformly. It is
   an iterative per-piece rescaling heuristic, not a proven minimum-time solution: it shortened
   the test flights by 10-30 % and raises jerk; the geometry is not re-optimised for the new timing
   (re-optimising snap at fixed durations slows the flight down again, so it was dropped).
5. **Final check**: the returned trajectory is the certificate's sub-pieces (each passes the hull
   test on its own), and dense samples are checked with the field's lower bound and the exact mesh
   distance where that is not enough, giving ``min_clearance``. If no certified curve exists, a
   :class:`~vlmplan.errors.TrajectoryError` is raised; a colliding curve is never returned.

:func:`optimize_with_dwells` (``_dwell``) stops at chosen waypoints: it optimises the legs between
them rest to rest and joins them by constant hover pieces (a waypoint that serves several POIs, where
the camera turns from one to the next). A single distinct waypoint (one viewpoint serves every POI) is a hover: one piece with every control
point there, lasting ``hover_s`` seconds, certified and checked like any other; nothing is optimised.

Layout: ``_types`` (config, result), ``_initial`` (step 1), ``_certificate`` (steps 2 and 5),
``_problem_types`` (step 3's data: :class:`TrajoptProblem`), ``_problem`` (:func:`build_problem`),
``_kernel`` (the jitted cost), ``_timing`` (step 4's per-piece rescaling), ``_solve``
(:func:`optimize_trajectory`), ``_blas`` (thread control); this package re-exports the public names.

numpy in and out; JAX is private, jitted, and imported on first use.
"""

from __future__ import annotations

from ._certificate import Certificate, balls_free, certify, final_check
from ._dwell import concatenate, hover_piece, optimize_with_dwells
from ._initial import min_snap_through, segment_durations
from ._problem import build_problem
from ._problem_types import TrajoptProblem
from ._solve import optimize_trajectory
from ._types import Initial, TrajoptConfig, TrajoptResult

__all__ = ["TrajoptConfig", "TrajoptResult", "TrajoptProblem", "Certificate", "build_problem", "certify",
           "balls_free", "final_check", "min_snap_through", "optimize_trajectory", "segment_durations", "optimize_with_dwells", "hover_piece",
           "concatenate"]
