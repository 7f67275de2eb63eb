"""Replanning from the reference the vehicle flies: the start's known turn, and the cold
solve that backs up a warm replan gone astray."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from companion.config import Scenario
from companion.planner import (
    PlanResult,
    VehicleStart,
    _replan_failed,
    _warm_candidates,
    plan,
    problem_from_scenario,
)
from companion.planner.kinematics import evaluate
from companion.planner.problem import START_TURN_SHARE, DockingProblem
from companion.planner.reference import uniform_basis
from companion.scenarios import suite
from tests.planner.test_plan import assert_trajectory_obeys_the_problem


def course_rate_rad_s(velocity: np.ndarray, accel: np.ndarray) -> float:
    """Turn rate of the horizontal ground velocity."""
    vh2 = velocity[0] ** 2 + velocity[1] ** 2
    return float(velocity[0] * accel[1] - velocity[1] * accel[0]) / vh2


def start_along(result: PlanResult, t_s: float, *, with_accel: bool = True) -> VehicleStart:
    tr = result.trajectory
    assert tr is not None
    s = tr.sample(t_s)
    pitch = float(np.interp(t_s, tr.t_s, tr.pitch_rad))
    accel = s.accel_ned_mps2 if with_accel else (0.0, 0.0, 0.0)
    return VehicleStart(s.position_ned_m, s.velocity_ned_mps, s.yaw_rad, pitch,
                        s.yaw_rate_rad_s, accel)


def test_a_replan_mid_turn_starts_on_the_turn_of_the_plan_it_replaces(
        paper: Scenario, paper_plan: PlanResult) -> None:
    tr = paper_plan.trajectory
    assert tr is not None
    rates = np.array([course_rate_rad_s(v, a) for v, a in
                      zip(tr.velocity_ned_mps, tr.accel_ned_mps2, strict=True)])
    # the paper plan's sharpest turn in its first half, well inside the start's cap
    half = tr.t_s < 0.5 * tr.duration_s
    i = int(np.argmax(np.abs(rates) * half))
    t = float(tr.t_s[i])
    turn = rates[i]
    assert abs(turn) > math.radians(2.0), "want a replan from a turn"
    problem = problem_from_scenario(paper, start=start_along(paper_plan, t))
    replan = plan(problem, warm_start=paper_plan)
    assert replan.feasible
    assert_trajectory_obeys_the_problem(problem, replan)
    new = replan.trajectory
    assert new is not None
    first = course_rate_rad_s(new.velocity_ned_mps[0], new.accel_ned_mps2[0])
    assert abs(first - turn) < 0.05 * abs(turn), (math.degrees(first), math.degrees(turn))
    # a start without its acceleration begins straight: the jump the known turn removes
    straight = plan(problem_from_scenario(paper, start=start_along(paper_plan, t,
                                                                   with_accel=False)),
                    warm_start=paper_plan)
    assert straight.trajectory is not None
    first = course_rate_rad_s(straight.trajectory.velocity_ned_mps[0],
                              straight.trajectory.accel_ned_mps2[0])
    assert abs(first) < 0.05 * abs(turn)


def _problem_with_start_accel(paper: Scenario, accel: tuple[float, float, float]
                              ) -> DockingProblem:
    p = problem_from_scenario(paper)
    return p.with_start(dataclasses.replace(p.start, accel_ned_mps2=accel))


def test_the_start_keeps_only_the_turn_of_its_acceleration(paper: Scenario,
                                                           paper_plan: PlanResult) -> None:
    p0 = problem_from_scenario(paper)
    v = p0.start_velocity
    along = 0.2 * v / np.linalg.norm(v)
    across = 0.05 * np.array([-v[1], v[0], 0.0]) / math.hypot(v[0], v[1])
    p = _problem_with_start_accel(paper, tuple(float(x) for x in along + across))
    np.testing.assert_allclose(p.start_turn_accel, across, atol=1e-12)
    # and the plan's path starts on that curvature (the first node's acceleration across
    # its velocity is the start's)
    assert paper_plan.params is not None
    kin = evaluate(p, uniform_basis(64, p.options.harmonics), paper_plan.params[None], 0)
    a0, v0 = kin.accel[0, 0], kin.velocity[0, 0]
    a0_across = a0 - (a0 @ v0) / (v0 @ v0) * v0
    np.testing.assert_allclose(a0_across, across, atol=1e-9)


def test_a_start_turning_past_the_limit_is_capped_below_it(paper: Scenario) -> None:
    p0 = problem_from_scenario(paper)
    v = p0.start_velocity
    across = 2.0 * np.array([-v[1], v[0], 0.0]) / math.hypot(v[0], v[1])  # far too sharp
    p = _problem_with_start_accel(paper, tuple(float(x) for x in across))
    a = p.start_turn_accel
    w = v - p.current_ned_mps
    heading_rate = (w[0] * a[1] - w[1] * a[0]) / (w[0] ** 2 + w[1] ** 2)
    assert math.isclose(heading_rate, START_TURN_SHARE * p.limits.yaw_rate_max_rad_s,
                        rel_tol=1e-9)


def test_a_replan_much_longer_than_what_it_replaces_asks_for_a_cold_solve(
        paper: Scenario, paper_plan: PlanResult) -> None:
    problem = problem_from_scenario(paper)
    kin = evaluate(problem, uniform_basis(64, problem.options.harmonics),
                   paper_plan.params[None], 0)
    left = paper_plan.flight_time_s  # the problem starts where the plan does
    assert not _replan_failed(problem, paper_plan, True, kin)
    assert _replan_failed(problem, paper_plan, False, kin)
    slower = dataclasses.replace(kin, t_s=kin.t_s * (1.25 * left + 2.5) / kin.t_s[0, -1])
    assert _replan_failed(problem, paper_plan, True, slower)


def test_a_warm_replan_that_lost_its_way_is_replaced_by_a_cold_one(paper: Scenario) -> None:
    # suite scenario 50 (seed 7), replanned from 30 s along a plan in a hard turn: the warm
    # search ended in a feasible plan of 6538 s, against 180 s left on the plan it replaces
    sc = list(suite(paper, 51, 7))[50]
    first = plan(problem_from_scenario(sc))
    assert first.feasible
    problem = problem_from_scenario(sc, start=start_along(first, 30.0))
    replan = plan(problem, warm_start=first)
    assert replan.feasible
    assert replan.flight_time_s <= 1.2 * (first.flight_time_s - 30.0) + 2.0


def test_a_turning_replan_starts_from_fits_not_the_previous_vector(
        paper: Scenario, paper_plan: PlanResult) -> None:
    turning = problem_from_scenario(paper, start=start_along(paper_plan, 1.5))
    straight = problem_from_scenario(paper, start=start_along(paper_plan, 1.5,
                                                              with_accel=False))
    assert np.any(turning.start_turn_accel)
    assert paper_plan.params is not None
    with_turn = _warm_candidates(turning, paper_plan)
    without = _warm_candidates(straight, paper_plan)
    assert with_turn is not None and without is not None
    assert not (with_turn == paper_plan.params).all(axis=1).any()
    assert (without[0] == paper_plan.params).all()


def test_a_replan_early_in_the_paper_plan_arrives_when_the_plan_did(
        paper: Scenario, paper_plan: PlanResult) -> None:
    # 1.5 s in, the plan turns at 1.3 deg/s; from the previous vector under that start
    # the replan arrived 1.47 s (3 %) late
    t = 1.5
    replan = plan(problem_from_scenario(paper, start=start_along(paper_plan, t)),
                  warm_start=paper_plan)
    assert replan.feasible and replan.warm_started
    assert abs(t + replan.flight_time_s - paper_plan.flight_time_s) < 0.005 * (
        paper_plan.flight_time_s)
