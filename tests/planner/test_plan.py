"""The planner on the paper scenario, on random scenarios, and where no plan exists."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from companion.config import Current, NoFlyZone, PlannerConfig, Scenario
from companion.geometry import body_to_ned
from companion.montecarlo.draws import draw
from companion.planner import (
    CONSTRAINTS,
    PlanResult,
    PlanStatus,
    VehicleStart,
    dense_check,
    plan,
    problem_from_scenario,
    retries,
    solved_problem,
)
from companion.planner.constraints import TIMING_FREE
from companion.planner.dense import DENSE_RUNG, MAX_DENSE, MIN_DENSE, _dense_count
from companion.planner.kinematics import LIMIT_PROFILE, SEARCH_PROFILE
from companion.planner.problem import DockingProblem
from companion.planner.route import bounded_turn_route
from companion.scenarios import random_scenario, suite


def assert_trajectory_obeys_the_problem(problem: DockingProblem, result: PlanResult) -> None:
    """Kinematics (eq. 1), boundary poses and every limit on the plan's own samples."""
    tr = result.trajectory
    assert tr is not None
    ground = body_to_ned(tr.yaw_rad, tr.pitch_rad, tr.body_velocity_mps) + problem.current_ned_mps
    np.testing.assert_allclose(ground, tr.velocity_ned_mps, atol=1e-9)
    np.testing.assert_allclose(tr.position_ned_m[0], problem.start_position, atol=1e-6)
    np.testing.assert_allclose(tr.position_ned_m[-1], problem.end_position, atol=1e-6)
    np.testing.assert_allclose(tr.velocity_ned_mps[0], problem.start_velocity, atol=1e-6)
    np.testing.assert_allclose(tr.velocity_ned_mps[-1], problem.end_velocity, atol=1e-6)
    lim = problem.limits
    u, v, w = tr.body_velocity_mps.T
    tol = 1e-6
    assert u.min() >= lim.surge_min_mps - tol and u.max() <= lim.surge_max_mps + tol
    assert np.abs(v).max() <= lim.sway_max_mps + tol
    assert np.abs(w).max() <= lim.heave_max_mps + tol
    assert np.abs(tr.pitch_rad).max() <= lim.pitch_max_rad + tol
    assert np.abs(tr.yaw_rate_rad_s).max() <= lim.yaw_rate_max_rad_s + tol
    # the heading turns no faster between samples than at them (a cusp flips it in one step)
    step = np.abs(np.remainder(np.diff(tr.yaw_rad) + np.pi, 2.0 * np.pi) - np.pi)
    assert (step / np.diff(tr.t_s)).max() <= 1.05 * lim.yaw_rate_max_rad_s
    z = tr.position_ned_m[:, 2]
    assert z.min() >= lim.depth_min_m - tol and z.max() <= lim.depth_max_m + tol
    for c, r in zip(problem.sphere_centers_ned_m, problem.sphere_radii_m, strict=True):
        assert np.linalg.norm(tr.position_ned_m - c, axis=1).min() >= r - tol
    half = 0.5 * problem.dock.entrance_angle_rad
    vf = tr.velocity_ned_mps[-1]
    assert abs(math.remainder(math.atan2(vf[1], vf[0]) - problem.dock.yaw_rad, math.tau)) < half
    # dense in time and space
    assert np.diff(tr.t_s).max() <= 0.1 + 1e-9
    assert np.linalg.norm(np.diff(tr.position_ned_m, axis=0), axis=1).max() <= 0.1 + 1e-9


def test_paper_scenario_is_feasible_and_obeys_the_kinematics(paper: Scenario,
                                                             paper_plan: PlanResult) -> None:
    assert paper_plan.status is PlanStatus.FEASIBLE, paper_plan.message
    assert paper_plan.violated == []
    assert_trajectory_obeys_the_problem(problem_from_scenario(paper), paper_plan)


def test_paper_scenario_flight_time_is_near_the_collocation_bound(
        paper_plan: PlanResult) -> None:
    # planner.md: 45.8 s is the optimum of a less constrained problem (a lower bound); issue
    # 2 asks for a plan within 5 % of it
    assert 45.8 <= paper_plan.flight_time_s <= 45.8 * 1.05


def test_a_plan_is_timed_at_the_limits_when_its_dense_check_allows(
        paper: Scenario, paper_plan: PlanResult) -> None:
    problem = problem_from_scenario(paper)
    assert paper_plan.profile == LIMIT_PROFILE
    tr = paper_plan.trajectory
    assert tr is not None
    # the cruise rides the surge limit itself, not the search's 0.998 of it
    assert tr.body_velocity_mps[:, 0].max() == pytest.approx(problem.limits.surge_max_mps,
                                                             abs=1e-9)
    violations, searched = dense_check(problem, paper_plan.params, profile=SEARCH_PROFILE)
    assert max(violations.values()) == 0.0
    assert tr.duration_s < searched.t_s[0, -1] - 0.05


def test_a_plan_keeps_the_search_timing_when_the_limits_break_a_timing_limit(
        paper: Scenario) -> None:
    for sc in suite(paper, 20, 7):  # the 13th plan of this suite is one
        problem = problem_from_scenario(sc)
        result = plan(problem)
        if result.feasible and result.profile == SEARCH_PROFILE:
            break
    else:
        pytest.fail("every plan of the suite was timed at the limits")
    assert result.params is not None
    at_limits, _ = dense_check(solved_problem(problem, result), result.params,
                               profile=LIMIT_PROFILE)
    broken = {k for k, v in at_limits.items() if v > 0.0}
    assert broken and not broken & set(TIMING_FREE)


def test_numerical_derivative_of_positions_matches_velocity(paper_plan: PlanResult) -> None:
    tr = paper_plan.trajectory
    assert tr is not None
    # the derivative at the midpoints of the samples (second order, and exact where the
    # acceleration jumps, as the speed profile's does where it meets a limit): the chord
    # velocity against the mean of the two samples' velocities
    chord = np.diff(tr.position_ned_m, axis=0) / np.diff(tr.t_s)[:, None]
    mid = 0.5 * (tr.velocity_ned_mps[1:] + tr.velocity_ned_mps[:-1])
    np.testing.assert_allclose(chord, mid, atol=1e-4)


def test_planning_is_pure(paper: Scenario, paper_plan: PlanResult) -> None:
    again = plan(problem_from_scenario(paper))
    assert again.params is not None and paper_plan.params is not None
    np.testing.assert_array_equal(again.params, paper_plan.params)


def test_warm_replan_from_along_the_plan_is_feasible_and_cheaper(
        paper: Scenario, paper_plan: PlanResult) -> None:
    tr = paper_plan.trajectory
    assert tr is not None
    t = 2.0
    s = tr.sample(t)
    start = VehicleStart(s.position_ned_m, s.velocity_ned_mps, s.yaw_rad,
                         float(np.interp(t, tr.t_s, tr.pitch_rad)), s.yaw_rate_rad_s)
    problem = problem_from_scenario(paper, start=start)
    warm = plan(problem, warm_start=paper_plan)
    assert warm.feasible and warm.warm_started
    assert warm.evaluations < paper_plan.evaluations
    # it still arrives about when the first plan said it would
    assert abs(t + warm.flight_time_s - paper_plan.flight_time_s) < 0.05 * tr.duration_s
    assert_trajectory_obeys_the_problem(problem, warm)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(min_value=0, max_value=2**31 - 1))
@example(seed=515)  # a 946 m detour: 20,000 dense samples left 0.126 m steps
def test_random_scenarios_feasible_plans_pass_the_dense_check(paper: Scenario,
                                                              seed: int) -> None:
    sc = random_scenario(paper, np.random.default_rng(seed))
    problem = problem_from_scenario(sc)
    result = plan(problem)
    assert result.status in (PlanStatus.FEASIBLE, PlanStatus.INFEASIBLE)
    if result.feasible:
        assert result.params is not None and result.options is not None
        violations, _ = dense_check(solved_problem(problem, result), result.params,
                                    profile=result.profile)
        assert max(violations.values()) == 0.0
        assert_trajectory_obeys_the_problem(problem, result)
    else:
        assert result.violated, "an infeasible plan names what it violates"


def test_cross_current_that_breaks_the_final_course_is_infeasible(paper: Scenario) -> None:
    # planner.md's reading as written: 0.8 m/s across a dock entered at 1 m/s along its
    # axis, the course is 38.7 deg off the axis (> 20)
    fixed = dataclasses.replace(paper.planner, approach_speed_mode="fixed")
    sc = dataclasses.replace(paper, current=Current(0.8, math.radians(90.0)), planner=fixed)
    result = plan(problem_from_scenario(sc))
    assert result.status is PlanStatus.INFEASIBLE
    assert result.violations["approach_course"] > 0.0
    assert "approach_course" in result.message
    assert result.trajectory is None
    # adapted, no entry helps 1.5 m/s across: 2 m/s crabbed 15 deg still drifts 27 deg off
    sc = dataclasses.replace(paper, current=Current(1.5, math.radians(90.0)))
    result = plan(problem_from_scenario(sc))
    assert result.status is PlanStatus.INFEASIBLE and "approach_course" in result.message
    # a narrow funnel's limit is named as it is: an entrance of 0.01 deg read "limit 0.0 deg"
    narrow = dataclasses.replace(paper.dock, entrance_angle_rad=math.radians(0.01))
    result = plan(problem_from_scenario(dataclasses.replace(paper, dock=narrow,
                                                            planner=fixed)))
    assert "(limit 0.005 deg): approach_course" in result.message, result.message


def test_adapted_entry_into_a_cross_current_is_feasible_with_its_margin(
        paper: Scenario) -> None:
    # 0.6 m/s across: 31 deg off the axis at the nominal entry; faster and crabbed, < 15
    sc = dataclasses.replace(paper, current=Current(0.6, math.radians(90.0)))
    problem = problem_from_scenario(sc)
    result = plan(problem)
    assert result.feasible, result.message
    assert_trajectory_obeys_the_problem(problem, result)
    margin = math.radians(sc.planner.approach_margin_deg)
    course = math.atan2(*result.trajectory.velocity_ned_mps[-1, 1::-1])
    assert abs(course - sc.dock.yaw_rad) < 0.5 * sc.dock.entrance_angle_rad - margin
    crab = math.remainder(float(result.trajectory.yaw_rad[-1]) - sc.dock.yaw_rad, 2 * math.pi)
    assert crab == pytest.approx(problem.dock.crab_rad, abs=1e-9)
    assert 0.0 < abs(crab) <= math.radians(sc.planner.approach_crab_max_deg) + 1e-12


def test_a_following_current_too_fast_for_the_funnel_is_infeasible(paper: Scenario) -> None:
    # 1.2 m/s down the axis: even at the surge minimum the entry is 1.7 m/s (limit 1.5), so
    # the planner keeps the nominal 1 m/s and names the excess of its 2.2 m/s
    sc = dataclasses.replace(paper, current=Current(1.2, paper.dock.yaw_rad))
    result = plan(problem_from_scenario(sc))
    assert result.status is PlanStatus.INFEASIBLE
    assert result.violations["entry_speed"] == pytest.approx(0.7)
    assert "entry_speed" in result.message and result.trajectory is None


def caged_start(paper: Scenario) -> Scenario:
    """The start inside a closed cage of spheres (three rings of eight), depth 1-30 m."""
    zones = []
    for depth in (3.0, 15.0, 27.0):
        for k in range(8):
            a = k * math.pi / 4.0
            zones.append(NoFlyZone((15.0 * math.cos(a), 15.0 * math.sin(a), depth), 9.5))
    zones.append(NoFlyZone((0.0, 0.0, 1.0 - 9.0), 9.9))  # the lid can't be flown over...
    vehicle = dataclasses.replace(paper.vehicle, depth_max_m=30.0)
    start = dataclasses.replace(paper.start, position_ned_m=(0.0, 0.0, 15.0), yaw_rad=0.0)
    dock = dataclasses.replace(paper.dock, position_ned_m=(120.0, 0.0, 15.0))
    return dataclasses.replace(paper, vehicle=vehicle, start=start, dock=dock,
                               no_fly=tuple(zones[:-1]),
                               planner=dataclasses.replace(PlannerConfig(),
                                                           max_evaluations=3000))


def test_dock_behind_a_wall_of_spheres_is_infeasible_and_names_the_zone(
        paper: Scenario) -> None:
    result = plan(problem_from_scenario(caged_start(paper)))
    assert result.status is PlanStatus.INFEASIBLE
    assert result.violations["no_fly"] > 0.0
    # the cause reads first, with its amount; the search's last path also breaks the
    # depth, pitch and yaw-rate limits a little (listed in the order of CONSTRAINTS, they
    # came first)
    assert result.message.startswith(
        f"violated: no_fly {result.violations['no_fly']:.3g} m, "), result.message
    # no timing mends a path through a sphere: it is reported timed at the limits
    assert result.profile == LIMIT_PROFILE


@pytest.mark.parametrize("ahead_m", [6.0, 10.0, 15.0])
def test_a_start_in_the_approach_corridor_is_flown_straight_in(paper: Scenario,
                                                               ahead_m: float) -> None:
    # the dock straight ahead, closer than the approach length, in the paper's current: the
    # route no longer turns back to the approach point behind the start (6 m was infeasible
    # after 17,000 evaluations, 15 m took 3 s)
    start = dataclasses.replace(paper.start, position_ned_m=(50.0, 50.0, 5.0), yaw_rad=0.0)
    dock = dataclasses.replace(paper.dock, position_ned_m=(50.0 + ahead_m, 50.0, 5.0),
                               yaw_rad=0.0)
    result = plan(problem_from_scenario(dataclasses.replace(paper, start=start, dock=dock,
                                                            no_fly=())))
    assert result.feasible, result.message
    assert result.path_length_m < 1.05 * ahead_m


@pytest.mark.parametrize("speed_mps", [0.5, 1.0])
def test_a_retry_from_the_stand_off_point_turns_round_instead_of_reversing(
        paper: Scenario, speed_mps: float) -> None:
    # the guidance backs off along the dock axis to the stand-off point (approach_length
    # out) and plans again from there, heading away from the dock. In still water the plan
    # was "feasible" with the path turning back on itself: the heading flipped by half a
    # turn between two samples at 1.3 m/s while the yaw rate at every sample read zero
    dock = dataclasses.replace(paper.dock, position_ned_m=(0.0, 0.0, 10.0), yaw_rad=0.0)
    start = dataclasses.replace(paper.start, position_ned_m=(-dock.approach_length_m, 0.0, 10.0),
                                yaw_rad=math.pi, pitch_rad=0.0, speed_mps=speed_mps)
    sc = dataclasses.replace(paper, start=start, dock=dock, no_fly=(),
                             current=Current(speed_mps=0.0, direction_rad=0.0))
    problem = problem_from_scenario(sc)
    result = plan(problem)
    assert result.feasible, result.message
    assert_trajectory_obeys_the_problem(problem, result)


def _near_dock_to_turn_to(paper: Scenario) -> DockingProblem:
    """A dock 22 m away off the start's beam, to be entered heading 53 deg, 8.6 m deeper,
    no zone near (a draw of the suite's generator at 20-35 m)."""
    start = dataclasses.replace(paper.start, position_ned_m=(0.0, 0.0, 9.3), yaw_rad=0.0,
                                pitch_rad=0.0)
    dock = dataclasses.replace(paper.dock, position_ned_m=(-2.5, 20.4, 17.9),
                               yaw_rad=math.radians(53.0))
    return problem_from_scenario(dataclasses.replace(
        paper, start=start, dock=dock, no_fly=(), current=Current(0.1, math.radians(144.0))))


def test_asked_to_the_paper_plan_enters_the_cone_off_its_axis_and_is_shorter(
        paper: Scenario) -> None:
    # the approach constraint allows any course within the cone: the plan through an entry
    # point off the axis cuts the corner that the one lined up on the axis flies
    problem = problem_from_scenario(paper)
    on_axis = plan(problem)
    entered = plan(problem.with_options(dataclasses.replace(problem.options,
                                                            cone_entry="off-axis")))
    assert on_axis.feasible and entered.feasible, entered.message
    assert entered.options is not None and entered.options.cone_entry == "off-axis"
    assert entered.flight_time_s < on_axis.flight_time_s - 0.1

    def off_axis_deg(result: PlanResult) -> float:
        # the course approach_length before the mouth, against the dock axis
        traj = result.trajectory
        assert traj is not None
        rel = problem.end_position - traj.position_ned_m
        k = int(np.argmin(np.abs(np.linalg.norm(rel, axis=1) - problem.dock.approach_length_m)))
        cos = float(rel[k] @ problem.dock.axis_ned) / float(np.linalg.norm(rel[k]))
        return math.degrees(math.acos(min(cos, 1.0)))

    half_deg = 0.5 * math.degrees(problem.dock.entrance_angle_rad)
    assert off_axis_deg(on_axis) < 0.2 * half_deg
    assert 0.4 * half_deg < off_axis_deg(entered) < half_deg


def _with_route(problem: DockingProblem, route: str) -> DockingProblem:
    return problem.with_options(dataclasses.replace(problem.options, route=route))


def test_a_near_dock_to_turn_to_is_planned_on_the_bounded_turns(paper: Scenario) -> None:
    # the graph route's lead-out and turn-ins leave no room: its plan was infeasible
    # (depth, yaw_rate, approach_cone), where a minimum-time solution exists (the
    # collocation reference finds one); the retry on the turns from the start's pose onto
    # the corridor flies it in 45 s
    problem = _near_dock_to_turn_to(paper)
    result = plan(problem)
    assert result.feasible, result.message
    # a retry's form: the plan on the graph's route ended infeasible
    assert result.options is not None and result.options.route == "turns"
    assert result.flight_time_s < 50.0, result.flight_time_s
    assert_trajectory_obeys_the_problem(problem, result)
    assert plan(_with_route(problem, "turns")).feasible  # asked for, the turns come first


def test_a_plan_on_one_route_is_retried_on_the_other(paper: Scenario) -> None:
    problem = _near_dock_to_turn_to(paper)
    result = plan(problem)
    for first, other in (("graph", "turns"), ("turns", "graph")):
        forms = retries(_with_route(problem, first), result)
        assert [f.options.route for f in forms].count(other) == 1, first


def test_turns_asked_for_where_there_are_none_to_fly_plan_and_say_the_graph_route(
        paper: Scenario, paper_plan: PlanResult) -> None:
    # from the paper's start the turns onto the corridor cut a grown zone
    problem = problem_from_scenario(paper)
    assert bounded_turn_route(problem) is None
    result = plan(_with_route(problem, "turns"))
    assert result.options is not None and result.options.route == "graph"
    assert result.flight_time_s == paper_plan.flight_time_s


def test_no_bounded_turns_from_the_corridor_or_a_vertical_start(paper: Scenario) -> None:
    problem = _near_dock_to_turn_to(paper)
    assert bounded_turn_route(problem) is not None
    d = problem.dock
    inside = tuple(float(x) for x in problem.end_position - d.axis_ned * 10.0)
    into = tuple(float(x) for x in d.axis_ned)
    for start in (VehicleStart(inside, into, d.yaw_rad, 0.0),
                  VehicleStart((0.0, 0.0, 9.3), (0.0, 0.0, 1.0), 0.0, 0.0)):
        assert bounded_turn_route(problem.with_start(start)) is None


@pytest.mark.parametrize(("heading_deg", "off_axis_m"), [
    (180.0, 0.0), (180.0, 0.01), (179.9, 0.0), (180.1, 0.0), (180.1, 0.01), (160.0, 0.0)])
def test_a_retry_from_the_stand_off_point_turns_round_in_one_loop(
        paper: Scenario, heading_deg: float, off_axis_m: float) -> None:
    # the route's turn-ins found no room between the lead-out and the corridor's end, 6 m
    # apart, and folded the route onto itself: 0.1 deg or 0.01 m off straight away from
    # the dock gave plans of 60-304 s (one infeasible) for a dock 15 m away; the shortest
    # turns from the start's pose onto the corridor give one loop, 45 s
    dock = dataclasses.replace(paper.dock, position_ned_m=(0.0, 0.0, 10.0), yaw_rad=0.0)
    start = dataclasses.replace(
        paper.start, position_ned_m=(-dock.approach_length_m, off_axis_m, 10.0),
        yaw_rad=math.radians(heading_deg), pitch_rad=0.0, speed_mps=1.0)
    sc = dataclasses.replace(paper, start=start, dock=dock, no_fly=(),
                             current=Current(speed_mps=0.0, direction_rad=0.0))
    problem = problem_from_scenario(sc)
    result = plan(problem)
    assert result.feasible, result.message
    assert result.flight_time_s < 50.0, result.flight_time_s
    assert_trajectory_obeys_the_problem(problem, result)


def test_a_turn_round_at_the_start_is_not_flown_far_from_its_route(paper: Scenario) -> None:
    # the robustness suite's seed 7, scenario 84: 271 m, a turn round at the start; the
    # search once found a feasible plan only after three infeasible ones, flying 668 m in
    # 349 s on a 308 m route (the finer forms then drew the turn in 231 s)
    sc = suite(paper, 85, 7)[84]
    result = plan(problem_from_scenario(sc))
    assert result.feasible, result.message
    assert result.flight_time_s < 260.0, result.flight_time_s


def _just_short_of_the_corridor(paper: Scenario) -> Scenario:
    """A dock 33 m ahead, 4.9 m across its axis from a start at 2 m/s (a daemon's replan
    after the dock estimate moved): the lead-out point lies past the corridor's outer
    point, a turning radius before the approach point."""
    start = dataclasses.replace(paper.start, position_ned_m=(42.11, 6.11, 9.4),
                                yaw_rad=math.radians(5.8), pitch_rad=0.0, speed_mps=2.0)
    dock = dataclasses.replace(paper.dock, position_ned_m=(75.0, 11.0, 10.0), yaw_rad=0.0)
    return dataclasses.replace(paper, start=start, dock=dock, no_fly=(),
                               current=Current(0.2, math.radians(45.0)))


def test_a_dock_just_short_of_the_corridor_is_flown_to_directly(paper: Scenario) -> None:
    # the graph's route and the turns onto the corridor's outer point, behind the lead-out,
    # both made a loop: 62.8 s (125 m of path), where Nelder-Mead flies 16.4 s; the turns
    # onto the approach point itself are the shorter route, and a plan over twice the
    # straight distance at the surge limit tries the other route
    problem = problem_from_scenario(_just_short_of_the_corridor(paper))
    turns = bounded_turn_route(problem)
    assert turns is not None
    assert float(np.linalg.norm(np.diff(turns, axis=0), axis=1).sum()) < 40.0
    result = plan(problem)
    assert result.feasible, result.message
    assert result.flight_time_s < 20.0, result.flight_time_s
    assert result.options is not None and result.options.route == "turns"
    assert_trajectory_obeys_the_problem(problem, result)


def test_a_plan_far_longer_than_its_route_tries_the_finer_forms(paper: Scenario) -> None:
    # the robustness suite's seed 7, scenario 135: 53 m past three spheres; on 64 nodes the
    # plan flies 67.2 s, over twice the straight distance at the surge limit (26.6 s); with
    # 1.5 x the nodes 63.5 s
    sc = suite(paper, 136, 7)[135]
    result = plan(problem_from_scenario(sc))
    assert result.feasible, result.message
    assert result.options is not None and result.options.nodes > sc.planner.nodes
    assert result.flight_time_s < 65.0, result.flight_time_s


def test_a_long_mission_past_small_spheres_gets_nodes_to_see_them(paper: Scenario) -> None:
    # 990 m to a dock past the paper's spheres (all near the start): on 64 nodes, 16 m
    # apart, the search wound about them and flew 770 s; the nodes now come at least every
    # 0.75 of the smallest grown radius, and the plan is as short as in open water
    dock = dataclasses.replace(paper.dock, position_ned_m=(750.0, 750.0, 30.0))
    problem = problem_from_scenario(dataclasses.replace(paper, dock=dock))
    result = plan(problem)
    open_water = plan(problem_from_scenario(dataclasses.replace(paper, dock=dock, no_fly=())))
    assert result.feasible and open_water.feasible
    assert result.options is not None and result.options.nodes > paper.planner.nodes
    assert result.flight_time_s < 1.02 * open_water.flight_time_s, (
        result.flight_time_s, open_water.flight_time_s)


def test_a_current_that_stalls_the_start_is_planned_with_the_quintic_heading(
        paper: Scenario) -> None:
    # 1 m/s against the start (1 m/s of surge north-east-ish): the vehicle barely moves over
    # ground at first and the zero-sway heading swings, 5x the heading-rate limit; the
    # retry with the prescribed heading plans it
    sc = dataclasses.replace(paper, current=Current(1.0, math.pi))
    result = plan(problem_from_scenario(sc))
    assert result.feasible, result.message
    assert result.options is not None and result.options.heading == "quintic"


@pytest.mark.parametrize(("end", "which"), [("dock", "dock mouth"), ("start", "start")])
def test_an_end_inside_a_grown_zone_is_infeasible_without_a_search(
        paper: Scenario, end: str, which: str) -> None:
    # a dock estimate moved into a zone, a start in a zone's margin: no path can pass the
    # dense check, whose samples include both ends; said at once, without a search
    problem = problem_from_scenario(paper)
    c, r = problem.sphere_centers_ned_m[2], float(problem.sphere_radii_m[2])
    at = (float(c[0]), float(c[1]) + r - 0.4, float(c[2]))  # 0.4 m inside its grown radius
    if end == "dock":
        problem = problem.with_dock_position(at)
    else:
        problem = problem.with_start(dataclasses.replace(problem.start, position_ned_m=at))
    result = plan(problem)
    assert result.status is PlanStatus.INFEASIBLE and result.evaluations == 0
    assert result.violations["no_fly"] == pytest.approx(0.4)
    assert result.message == f"the {which} is 0.40 m inside a grown no-fly zone: no_fly"


def test_a_start_near_the_mouth_outside_the_approach_cone_is_infeasible_without_a_search(
        paper: Scenario) -> None:
    # within approach_length of the mouth every path keeps to the cone (planner.md), the
    # start too: 10 m abeam of the mouth no plan can pass the dense check (it was searched
    # for 1-7 s first). 10 m out along the axis, inside the cone, a plan is made (in still
    # water: the paper's current across the axis makes so short a run in infeasible)
    dock = paper.dock
    mouth = np.asarray(dock.position_ned_m)
    axis = np.array([math.cos(dock.yaw_rad), math.sin(dock.yaw_rad), 0.0])
    abeam = mouth + 10.0 * np.array([-axis[1], axis[0], 0.0])
    problem = problem_from_scenario(dataclasses.replace(
        paper, no_fly=(), current=Current(speed_mps=0.0, direction_rad=0.0)))
    result = plan(problem.with_start(dataclasses.replace(
        problem.start, position_ned_m=tuple(abeam), yaw_rad=dock.yaw_rad)))
    assert result.status is PlanStatus.INFEASIBLE and result.evaluations == 0
    assert result.violated == ["approach_cone"]
    assert result.violations["approach_cone"] == pytest.approx(10.0)
    assert result.message.startswith("the start is 10.0 m from the dock mouth and 10.00 m ")
    out_on_the_axis = mouth - 10.0 * axis  # on the approach, 10 m before the mouth
    inside = plan(problem.with_start(dataclasses.replace(
        problem.start, position_ned_m=tuple(out_on_the_axis), yaw_rad=dock.yaw_rad)))
    assert inside.feasible, inside.message


def test_start_on_the_dock_is_a_bad_problem(paper: Scenario) -> None:
    start = dataclasses.replace(paper.start, position_ned_m=paper.dock.position_ned_m)
    result = plan(problem_from_scenario(dataclasses.replace(paper, start=start, no_fly=())))
    assert result.status is PlanStatus.BAD_PROBLEM
    assert "too close" in result.message


def test_a_start_beyond_what_the_dense_check_can_sample_is_a_bad_problem(
        paper: Scenario) -> None:
    # a 40 km mission was reported feasible with its dense samples capped: 2.5 a metre and
    # 0.78 s apart, where the check asks for 10 a metre and the CSV has 0.5 s at most
    def from_m(d: float) -> PlanResult:
        start = dataclasses.replace(paper.start, position_ned_m=(
            paper.dock.position_ned_m[0] - d, paper.dock.position_ned_m[1], 10.0),
            yaw_rad=0.0, pitch_rad=0.0)
        return plan(problem_from_scenario(dataclasses.replace(paper, start=start, no_fly=())))

    far = from_m(2600.0)
    assert far.status is PlanStatus.BAD_PROBLEM and "too far" in far.message
    assert "at most 2500 m" in far.message
    # the key that sets the limit is named: a review's dense_per_m = 1000 read as a fault
    # of [start] and [dock] alone
    assert "at [planner].dense_per_m = 10 a metre" in far.message, far.message
    near = from_m(2400.0)
    assert near.feasible, near.message
    assert near.trajectory is not None
    steps = np.linalg.norm(np.diff(near.trajectory.position_ned_m, axis=0), axis=1)
    assert steps.max() <= 1.0 / paper.planner.dense_per_m + 1e-9
    assert np.diff(near.trajectory.t_s).max() <= 0.1 + 1e-9


def test_a_long_approach_does_not_make_a_start_on_its_axis_too_close(paper: Scenario) -> None:
    # "too close" was 0.2 x approach_length + 1 m: with a 100 m approach a start 20 m out
    # on the axis, heading in, was refused as bad input; the planner flies it in 10.9 s
    dock = dataclasses.replace(paper.dock, approach_length_m=100.0)
    mouth = np.asarray(dock.position_ned_m)
    start = dataclasses.replace(paper.start, position_ned_m=tuple(mouth - [20.0, 0.0, 0.0]),
                                yaw_rad=0.0, pitch_rad=0.0)
    result = plan(problem_from_scenario(dataclasses.replace(paper, start=start, dock=dock,
                                                            no_fly=())))
    assert result.feasible, result.message
    near = dataclasses.replace(start, position_ned_m=tuple(mouth - [3.0, 0.0, 0.0]))
    refused = plan(problem_from_scenario(dataclasses.replace(paper, start=near, dock=dock,
                                                             no_fly=())))
    assert refused.status is PlanStatus.BAD_PROBLEM and "at least 4 m" in refused.message


@pytest.mark.parametrize("solver", ["nelder-mead", "route-refine"])
def test_both_solvers_plan_an_open_water_approach(paper: Scenario, solver: str) -> None:
    sc = dataclasses.replace(paper, no_fly=())
    problem = problem_from_scenario(sc)
    result = plan(problem, solver=solver)
    assert result.solver == solver
    assert result.feasible, result.message
    assert_trajectory_obeys_the_problem(problem, result)


def _infeasible(problem: DockingProblem, **violations: float) -> PlanResult:
    v = dict.fromkeys(CONSTRAINTS, 0.0) | violations
    return PlanResult(PlanStatus.INFEASIBLE, "route-refine", None, v, 1e9, 0, 0, 0.0)


def test_retry_forms_follow_what_the_failed_plan_violated(paper: Scenario) -> None:
    problem = problem_from_scenario(paper)
    # a singular zero-sway heading (yaw rate 100 x its limit): the quintic heading
    (form,) = retries(problem, _infeasible(problem, yaw_rate=100.0, surge_accel=30.0))
    assert form.options.heading == "quintic"
    # every violation small on the optimiser's scales: a finer path, harmonics then nodes
    finer = retries(problem, _infeasible(problem, depth=0.02))
    assert [(f.options.harmonics, f.options.nodes) for f in finer] == [
        (problem.options.harmonics + 2, problem.options.nodes),
        (problem.options.harmonics, int(problem.options.nodes * 1.5))]
    # a large violation of a geometric limit: nothing else to try
    assert retries(problem, _infeasible(problem, no_fly=3.0)) == []
    # a crabbed entry is tried without its crab first
    crabbed = problem.with_dock(dataclasses.replace(problem.dock, crab_rad=0.2,
                                                    uncrabbed_speed_mps=1.3))
    first = retries(crabbed, _infeasible(crabbed, no_fly=3.0))[0]
    assert (first.dock.crab_rad, first.dock.approach_speed_mps) == (0.0, 1.3)
    # a start that knows its turn (a replan) is tried without it first
    turning = problem.with_start(dataclasses.replace(problem.start,
                                                     accel_ned_mps2=(0.0, 0.1, 0.0)))
    assert np.any(turning.start_turn_accel)
    first = retries(turning, _infeasible(turning, no_fly=3.0))[0]
    assert first.start.accel_ned_mps2 == (0.0, 0.0, 0.0)
    assert not np.any(first.start_turn_accel)


def test_a_plan_found_by_a_retry_says_how_and_passes_the_dense_check(paper: Scenario) -> None:
    # Monte Carlo experiment 1, run 29 (seed 0): the search as given ends 1 mm above the
    # depth limit; two more harmonics find a feasible plan
    sc = draw(paper, "1", 29, 0).scenario
    problem = problem_from_scenario(sc)
    result = plan(problem)
    assert result.feasible, result.message
    assert result.options is not None and result.options != problem.options
    violations, _ = dense_check(solved_problem(problem, result), result.params,
                                    profile=result.profile)
    assert max(violations.values()) == 0.0
    assert_trajectory_obeys_the_problem(solved_problem(problem, result), result)


def test_dense_sample_counts_round_up_to_a_few_rungs() -> None:
    needed = np.geomspace(1.0, 3.0 * MAX_DENSE, 2000)
    counts = np.array([_dense_count(x) for x in needed])
    assert (counts >= np.minimum(np.maximum(needed, MIN_DENSE), MAX_DENSE)).all()
    inside = (needed >= MIN_DENSE) & (needed <= MAX_DENSE / DENSE_RUNG)
    assert (counts[inside] <= np.ceil(needed[inside] * DENSE_RUNG)).all()
    assert (np.diff(counts) >= 0).all() and counts.max() == MAX_DENSE
    # a few rungs: replans of one mission share cached bases
    rungs = math.ceil(math.log(MAX_DENSE / MIN_DENSE) / math.log(DENSE_RUNG)) + 1
    assert np.unique(counts).size <= rungs
