"""The other forms of a docking problem a plan is solved in again: after an infeasible plan
(:func:`retries`), and the route a cold solve flies (:func:`route_flown`). A result's
``options`` and ``dock`` say which form it was found in (:func:`solved_problem`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from companion.planner.constraints import CONSTRAINTS, SCALES
from companion.planner.problem import DockingProblem
from companion.planner.result import PlanResult
from companion.planner.route import bounded_turn_route, initial_route

NEAR_FACTOR = 3.0  # a violation below this many of its penalty scales is near feasible
# the excess over the limit, in limits: 10 missed a 1 m/s current against the start (an
# excess of 5.3 limits), and 3 missed it when the search stopped sooner (LM_TOL 1e-4: 2.7)
SINGULAR_YAW_RATE_FACTOR = 2.0
MAX_HARMONICS = 12  # the config's bounds
MAX_NODES = 2000


def retries(problem: DockingProblem, result: PlanResult) -> list[DockingProblem]:
    """Other forms of the problem worth a second solve after an infeasible plan: a start
    without its known turn (a replan from a plan at its turn limit can leave the speed
    profile no room at the first nodes), the entry without its crab (a crabbed entry at a
    low surge is a hard end to reach), the route of bounded turns from the start's pose
    onto the corridor instead of the graph's (a dock 20-35 m away to turn to leaves no
    room for the graph route's lead-out and turn-ins; after a plan on the turns, the
    graph's route), the quintic heading when the zero-sway heading turned singular (the
    water-relative velocity near zero in a strong current: a yaw rate many times its
    limit), and a finer path (more harmonics, then more nodes) when every violation was
    small, on the scale the optimiser weighs it by."""
    o, d = problem.options, problem.dock
    v = result.violations
    out = []
    if np.any(problem.start_turn_accel):
        out.append(problem.with_start(dataclasses.replace(problem.start,
                                                          accel_ned_mps2=(0.0, 0.0, 0.0))))
    if d.crab_rad != 0.0 and np.isfinite(d.uncrabbed_speed_mps):
        out.append(problem.with_dock(dataclasses.replace(
            d, approach_speed_mps=d.uncrabbed_speed_mps, crab_rad=0.0)))
    if turns_differ(problem):  # the other route: the turns, or the graph's after them
        other = "turns" if o.route == "graph" else "graph"
        out.append(problem.with_options(dataclasses.replace(o, route=other)))
    if o.heading == "zero-sway" and v["yaw_rate"] > (
            SINGULAR_YAW_RATE_FACTOR * problem.limits.yaw_rate_max_rad_s):
        out.append(problem.with_options(dataclasses.replace(o, heading="quintic")))
    if all(v[k] <= NEAR_FACTOR * SCALES[k] for k in CONSTRAINTS):
        finer = [dataclasses.replace(o, harmonics=min(o.harmonics + 2, MAX_HARMONICS)),
                 dataclasses.replace(o, nodes=min(int(o.nodes * 1.5), MAX_NODES))]
        out += [problem.with_options(x) for x in finer if x != o]
    return out


def turns_differ(problem: DockingProblem) -> bool:
    """Whether the bounded turns from the start's pose onto the corridor can be flown and
    are not the graph's route already (near the stand-off point they are)."""
    turns = bounded_turn_route(problem)
    if turns is None:
        return False
    graph = initial_route(problem)
    return not (turns.shape == graph.shape and np.allclose(turns, graph))


def route_flown(problem: DockingProblem) -> DockingProblem:
    """``problem`` with the route its cold solve flies: ``route = "turns"`` is the graph's
    route when there are no turns to fly (:func:`bounded_turn_route`), and the result's
    options say so."""
    if problem.options.route == "turns" and bounded_turn_route(problem) is None:
        return problem.with_options(dataclasses.replace(problem.options, route="graph"))
    return problem


def solved_problem(problem: DockingProblem, result: PlanResult) -> DockingProblem:
    """The problem ``result`` was found for: ``problem`` with the options and the entry its
    solve used (``result.params`` belong to it)."""
    if result.options is not None:
        problem = problem.with_options(result.options)
    if result.dock is not None:
        problem = problem.with_dock(result.dock)
    return problem
