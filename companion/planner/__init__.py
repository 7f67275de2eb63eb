"""The IDVD docking planner: pure and re-entrant (inputs in, a result out).

    result = plan(problem)                        # cold start
    result = plan(problem2, warm_start=result)    # replan from the vehicle's new state

A plan is feasible only if the dense check (every constraint at >= ``dense_per_m`` samples
per metre and >= 10 per second, at the true limits) passes; otherwise its status is
infeasible and the violated constraints are named.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from companion.planner.constraints import (
    CONSTRAINTS,
    TIMING_FREE,
    cone_violation,
    describe_violations,
    entry_speed_excess,
    final_approach_errors,
)
from companion.planner.dense import MAX_DENSE, TOLERANCE, dense_check
from companion.planner.fit import fit_to_points
from companion.planner.forms import (
    MAX_HARMONICS,
    MAX_NODES,
    retries,
    route_flown,
    solved_problem,
    turns_differ,
)
from companion.planner.kinematics import (
    LIMIT_PROFILE,
    SEARCH_PROFILE,
    Kinematics,
    ProfileMargins,
    n_params,
)
from companion.planner.problem import (
    DockingProblem,
    DockTarget,
    VehicleStart,
    problem_from_scenario,
    start_from_surge,
)
from companion.planner.result import CSV_COLUMNS, PlanResult, PlanStatus, Trajectory
from companion.planner.solvers import (
    FIT_POINTS,
    TAU_GRID,
    nominal_tau,
    solve_nelder_mead,
    solve_route_refine,
)

__all__ = [
    "CONSTRAINTS",
    "CSV_COLUMNS",
    "DockTarget",
    "DockingProblem",
    "PlanResult",
    "PlanStatus",
    "Trajectory",
    "VehicleStart",
    "dense_check",
    "plan",
    "problem_from_scenario",
    "retries",
    "solved_problem",
    "start_from_surge",
]

NODE_TRIGGER_SHARE = 2.0
NODE_SPACING_SHARE = 0.75
NODE_PATH_FACTOR = 1.2
MAX_AUTO_NODES = 400
RETRY_SHARE = 0.25  # of max_evaluations, for each retry
# A start nearer the mouth than this is a bad problem. It was 0.2 x approach_length + 1 m,
# 4 m with the paper's 15 m, and so refused a start 20 m out on the axis of a dock with a
# 100 m approach (and the paper's start, 103 m out, with 1000 m), which plan.
MIN_START_DISTANCE_M = 4.0
# Dense samples a metre of straight distance needs, per sample a metre asked for: the path
# is longer than the straight line and uniform in s is not uniform in arc (a 1 km path
# takes about 25,000 at 10 a metre). Farther, the check's samples were capped and spaced
# wider than asked: a 40 km mission passed with 2.5 a metre and 0.78 s between samples,
# where the plan CSV's contract has 0.5 s at most.
DENSE_SAMPLES_PER_STRAIGHT_M = 4.0
REPLAN_SLACK = 1.2
REPLAN_SLACK_S = 2.0
POOR_FACTOR = 2.0  # a cold plan flying longer than this over the straight distance at
# surge_max tries the finer forms too: 8 of the 400 plans of the two robustness suites,
# 5 of them shorter (349 -> 231 s; 67.2 -> 62.6, 54.6 -> 50.5, 104.7 -> 100.2 s; 0.6 s)


def _trajectory(kin: Kinematics) -> Trajectory:
    """The first trajectory of ``kin``, each array contiguous (the kinematics hold some as
    views of component-major arrays)."""
    c = np.ascontiguousarray
    return Trajectory(t_s=c(kin.t_s[0]), position_ned_m=c(kin.position[0]),
                      velocity_ned_mps=c(kin.velocity[0]), accel_ned_mps2=c(kin.accel[0]),
                      yaw_rad=c(kin.yaw[0]), pitch_rad=c(kin.pitch[0]),
                      yaw_rate_rad_s=c(kin.yaw_rate[0]), body_velocity_mps=c(kin.body[0]))


def _bad_problem(problem: DockingProblem) -> str:
    lim = problem.limits
    vals = [*problem.start.position_ned_m, *problem.start.velocity_ned_mps,
            problem.start.yaw_rad, problem.start.pitch_rad, *problem.start.accel_ned_mps2,
            *problem.dock.position_ned_m]
    if not all(np.isfinite(vals)):
        return "non-finite start or dock state"
    if problem.straight_distance_m < MIN_START_DISTANCE_M:
        return (f"start is {problem.straight_distance_m:.2f} m from the dock mouth: too close "
                f"to plan an approach (at least {MIN_START_DISTANCE_M:g} m)")
    farthest = MAX_DENSE / (DENSE_SAMPLES_PER_STRAIGHT_M * problem.options.dense_per_m)
    if problem.straight_distance_m > farthest:
        return (f"start is {problem.straight_distance_m:.0f} m from the dock mouth: too far for "
                f"the dense check's {MAX_DENSE} samples at [planner].dense_per_m = "
                f"{problem.options.dense_per_m:g} a metre (at most {farthest:.0f} m)")
    if not lim.surge_min_mps <= problem.dock.approach_speed_mps <= lim.surge_max_mps:
        return "dock approach speed outside the surge limits"
    return ""


def _dense_enough(problem: DockingProblem) -> DockingProblem:
    """The problem with more nodes when the configured ones would lie more than
    ``NODE_TRIGGER_SHARE`` of the smallest grown sphere's radius apart along a path of
    ``NODE_PATH_FACTOR`` times the straight distance: then enough for one every
    ``NODE_SPACING_SHARE`` of that radius, at most ``MAX_AUTO_NODES``. With nodes farther
    apart than the spheres are wide the search cannot see which way round a sphere is
    shorter (a 1 km plan past the paper's spheres flew 770 s on 64 nodes, 425 s on 241).
    The 200-scenario suites (50-300 m) stay under the trigger (1.85 radii at most), where
    more nodes changed the plans by -0.1 to +2.6 %."""
    radii = problem.sphere_radii_m
    if radii.size == 0:
        return problem
    o = problem.options
    path_m = NODE_PATH_FACTOR * problem.straight_distance_m
    if path_m / o.nodes <= NODE_TRIGGER_SHARE * float(radii.min()):
        return problem
    needed = math.ceil(path_m / (NODE_SPACING_SHARE * float(radii.min())))
    return problem.with_options(dataclasses.replace(o, nodes=min(needed, MAX_AUTO_NODES)))


def _end_inside_zone(problem: DockingProblem) -> tuple[str, float] | None:
    """('start' or 'dock mouth', depth in metres) when an end of every path lies inside a
    grown no-fly sphere (a start in the margin, a dock estimate moved into a zone): no
    plan can pass the dense check, which measures every sample's cut, the ends included."""
    if problem.sphere_radii_m.size == 0:
        return None
    for which, at in (("start", problem.start_position), ("dock mouth", problem.end_position)):
        cut = problem.sphere_radii_m - np.linalg.norm(problem.sphere_centers_ned_m - at, axis=1)
        if float(cut.max()) > TOLERANCE:
            return which, float(cut.max())
    return None


def _nearest_sample(problem: DockingProblem, traj: Trajectory) -> int:
    """Index of the sample of ``traj`` nearest the problem's start."""
    return int(np.argmin(np.linalg.norm(traj.position_ned_m - problem.start_position, axis=1)))


def _warm_candidates(problem: DockingProblem, previous: PlanResult) -> np.ndarray | None:
    """Start points for a replan: the previous decision vector (not when the start knows
    its turn), and fits of the reference functions to the rest of the previous plan seen
    from the vehicle's new position."""
    traj = previous.trajectory
    if traj is None or previous.params is None or previous.params.size != n_params(
            problem.options.harmonics):
        return None
    p = traj.position_ned_m
    here = problem.start_position
    i = _nearest_sample(problem, traj)
    rest = np.vstack([here[None], p[i + 1:]])
    if rest.shape[0] < 4:
        return previous.params[None]
    rest[-1] = problem.end_position
    seg = np.linalg.norm(np.diff(rest, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    if arc[-1] < 1.0:
        return previous.params[None]
    s = np.linspace(0.0, 1.0, FIT_POINTS)
    pts = np.column_stack([np.interp(s * arc[-1], arc, rest[:, d]) for d in range(3)])
    taus = TAU_GRID[1:6] * nominal_tau(problem, float(arc[-1]))
    fits = fit_to_points(problem, pts, taus)
    if np.any(problem.start_turn_accel):
        # the start's turn enters every point of the path, scaled by tau_f^2: the previous
        # vector under it is another path (5.7 m off on the paper plan's replan 1.5 s in,
        # a turn of 1.3 deg/s), cheap by its cost but a poor start; the fits carry the turn
        return fits
    return np.vstack([previous.params[None], fits])


def _replan_failed(problem: DockingProblem, previous: PlanResult, feasible: bool,
                   kin: Kinematics) -> bool:
    """Whether a warm replan needs a cold solve as well: it is infeasible, or it flies more
    than ``REPLAN_SLACK`` times (plus ``REPLAN_SLACK_S``) what the plan it replaces had
    left from the vehicle's position. A warm search that lost its way can end in a
    feasible plan many times longer than the one it replaces."""
    if not feasible:
        return True
    traj = previous.trajectory
    if traj is None:
        return False
    left = float(traj.t_s[-1] - traj.t_s[_nearest_sample(problem, traj)])
    return float(kin.t_s[0, -1]) > REPLAN_SLACK * left + REPLAN_SLACK_S


def plan(problem: DockingProblem, warm_start: PlanResult | None = None,
         solver: str | None = None) -> PlanResult:
    """Plan a docking trajectory. Pure: the same inputs give the same result.

    A replan keeps the options and the entry its warm start was found with; a warm
    ``route-refine`` replan that is infeasible, or much longer than what its warm start had
    left (:func:`_replan_failed`), is solved cold as well and the better kept. A
    ``route-refine`` plan that ends infeasible (its search stops at ``max_evaluations``) is
    solved again in each of the forms of :func:`retries` in turn, cold, each on a
    ``RETRY_SHARE`` of that budget; the first feasible one is the result (its ``options``
    and ``dock`` say which)."""
    t0 = time.perf_counter()
    if warm_start is not None and warm_start.options is not None:
        problem = problem.with_options(warm_start.options)
    if warm_start is not None and warm_start.dock is not None:
        problem = problem.with_dock(dataclasses.replace(
            problem.dock, approach_speed_mps=warm_start.dock.approach_speed_mps,
            crab_rad=warm_start.dock.crab_rad))
    if warm_start is None:
        problem = _dense_enough(problem)
    name = solver or problem.options.solver
    result = _plan_once(problem, warm_start, name)
    if name == "route-refine" and warm_start is None and result.feasible and _poor(
            problem, result):
        return _finer_if_shorter(problem, result, name, t0)
    if name != "route-refine" or result.status is not PlanStatus.INFEASIBLE or (
            result.trajectory is None):
        return result
    budget = max(1, int(problem.options.max_evaluations * RETRY_SHARE))
    evaluations, iterations = result.evaluations, result.iterations
    for form in retries(problem, result):
        again = _plan_once(form, None, name, budget)
        evaluations += again.evaluations
        iterations += again.iterations
        if again.feasible:
            result = again
            break
    return dataclasses.replace(result, evaluations=evaluations, iterations=iterations,
                               wall_time_s=time.perf_counter() - t0)


def _poor(problem: DockingProblem, result: PlanResult) -> bool:
    """Whether a feasible plan flies more than ``POOR_FACTOR`` times the straight distance
    at the surge limit: a search that found a feasible plan only far from the route (a
    271 m mission turning round at its start flew 668 m, 349 s, on a 308 m route)."""
    bound_s = problem.straight_distance_m / problem.limits.surge_max_mps
    return result.flight_time_s > POOR_FACTOR * bound_s


def _finer_if_shorter(problem: DockingProblem, result: PlanResult, name: str,
                      t0: float) -> PlanResult:
    """``result`` or the shortest feasible plan of the finer forms (1.5 x the nodes, two
    more harmonics) and of the other route (:func:`turns_differ`: a dock 33 m ahead and
    4.9 m across its axis flew a 62.8 s loop on the graph's route, 16.4 s on the turns),
    each solved cold on a ``RETRY_SHARE`` of the budget."""
    o = problem.options
    budget = max(1, int(o.max_evaluations * RETRY_SHARE))
    evaluations, iterations = result.evaluations, result.iterations
    forms = [dataclasses.replace(o, nodes=min(int(o.nodes * 1.5), MAX_NODES)),
             dataclasses.replace(o, harmonics=min(o.harmonics + 2, MAX_HARMONICS))]
    if turns_differ(problem):
        forms.append(dataclasses.replace(o, route="turns" if o.route == "graph" else "graph"))
    for opts in forms:
        if opts == o:
            continue
        again = _plan_once(problem.with_options(opts), None, name, budget)
        evaluations += again.evaluations
        iterations += again.iterations
        if again.feasible and again.flight_time_s < result.flight_time_s:
            result = again
    return dataclasses.replace(result, evaluations=evaluations, iterations=iterations,
                               wall_time_s=time.perf_counter() - t0)


def _plan_once(problem: DockingProblem, warm_start: PlanResult | None, name: str,
               max_evaluations: int | None = None) -> PlanResult:
    t0 = time.perf_counter()
    problem = route_flown(problem)
    violations = dict.fromkeys(CONSTRAINTS, 0.0)
    why = _bad_problem(problem)
    if why:
        return PlanResult(PlanStatus.BAD_PROBLEM, name, None, violations, float("inf"), 0, 0,
                          time.perf_counter() - t0, message=why)
    # the boundary conditions fix the final course: check it before any search
    d_course, d_gamma = final_approach_errors(problem)
    half = 0.5 * problem.dock.entrance_angle_rad
    if d_course >= half or d_gamma >= half:
        violations["approach_course"] = max(d_course - half, 0.0)
        violations["approach_pitch"] = max(d_gamma - half, 0.0)
        return PlanResult(
            PlanStatus.INFEASIBLE, name, None, violations, float("inf"), 0, 0,
            time.perf_counter() - t0,
            message=(f"the current makes the final course {np.degrees(d_course):.3g} deg off "
                     f"the dock axis (limit {np.degrees(half):.3g} deg): approach_course"))
    excess = entry_speed_excess(problem)
    if excess > 0.0:
        violations["entry_speed"] = excess
        limit = problem.dock.max_entry_speed_mps
        return PlanResult(
            PlanStatus.INFEASIBLE, name, None, violations, float("inf"), 0, 0,
            time.perf_counter() - t0,
            message=(f"the current makes the entry speed {limit + excess:.2f} m/s over ground "
                     f"(limit {limit:.2f} m/s): entry_speed"))
    inside = _end_inside_zone(problem)
    if inside:
        which, depth = inside
        violations["no_fly"] = depth
        return PlanResult(
            PlanStatus.INFEASIBLE, name, None, violations, float("inf"), 0, 0,
            time.perf_counter() - t0,
            message=f"the {which} is {depth:.2f} m inside a grown no-fly zone: no_fly")
    cut = float(cone_violation(problem, problem.start_position))
    if cut > TOLERANCE:
        violations["approach_cone"] = cut
        near = float(np.linalg.norm(problem.start_position - problem.end_position))
        return PlanResult(
            PlanStatus.INFEASIBLE, name, None, violations, float("inf"), 0, 0,
            time.perf_counter() - t0,
            message=(f"the start is {near:.1f} m from the dock mouth and {cut:.2f} m outside "
                     f"the approach cone, which every path must keep to within "
                     f"{problem.dock.approach_length_m:g} m of the mouth: approach_cone"))
    checked: dict[bytes, tuple[ProfileMargins, dict[str, float], Kinematics]] = {}

    def checked_dense(theta: np.ndarray) -> tuple[ProfileMargins, dict[str, float], Kinematics]:
        """The dense check of a candidate path timed at the limits themselves, or, when
        that timing breaks a limit that a slower one may meet, with the search's profile
        (a little inside the limits)."""
        key = theta.tobytes()
        if key not in checked:
            at_limits = dense_check(problem, theta, profile=LIMIT_PROFILE)
            v = at_limits[0]
            if max(v.values()) <= 0.0 or max(v[k] for k in TIMING_FREE) > 0.0:
                checked[key] = (LIMIT_PROFILE, *at_limits)
            else:
                checked[key] = (SEARCH_PROFILE,
                                *dense_check(problem, theta, profile=SEARCH_PROFILE))
        return checked[key]

    def is_feasible(theta: np.ndarray) -> bool:
        return max(checked_dense(theta)[1].values()) <= 0.0

    def flight_s(theta: np.ndarray) -> float:
        return float(checked_dense(theta)[2].t_s[0, -1])

    warm = _warm_candidates(problem, warm_start) if warm_start is not None else None
    if name == "nelder-mead":
        theta, search = solve_nelder_mead(problem, is_feasible, warm)
    elif name == "route-refine":
        theta, search = solve_route_refine(problem, is_feasible, warm, max_evaluations)
        if warm is not None and warm_start is not None and _replan_failed(
                problem, warm_start, is_feasible(theta), checked_dense(theta)[2]):
            cold, cold_search = solve_route_refine(problem, is_feasible, None,
                                                   max_evaluations)
            spent = (search.evaluations + cold_search.evaluations,
                     search.iterations + cold_search.iterations)
            if is_feasible(cold) and (not is_feasible(theta) or flight_s(cold) < flight_s(theta)):
                theta, search, warm = cold, cold_search, None
            search.evaluations, search.iterations = spent
    else:
        raise ValueError(f"unknown solver {name!r}")
    profile, violations, kin = checked_dense(theta)
    feasible = max(violations.values()) <= 0.0
    # eq. 17: the plan's own flight time plus the search's penalty of its decision vector
    t_nodes, r_nodes = search.terms_of(theta)
    cost = float(kin.t_s[0, -1] + search.weight * (r_nodes @ r_nodes))
    if t_nodes >= 1e9:  # the search's marker of an unusable decision vector
        cost = float("inf")
    status = PlanStatus.FEASIBLE if feasible else PlanStatus.INFEASIBLE
    message = "" if feasible else "violated: " + describe_violations(violations)
    return PlanResult(status, name, _trajectory(kin), violations, cost, search.evaluations,
                      search.iterations, time.perf_counter() - t0, params=theta,
                      message=message, warm_started=warm is not None, options=problem.options,
                      dock=problem.dock, profile=profile)
