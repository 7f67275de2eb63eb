"""The back-off after an abort near the dock turns away from the axis first, and the run
down the axis (line-of-sight guidance) is refused when the vehicle is too near the mouth
to line up (unit
scenario: dock at (100, 0, 10), axis due north, heading-rate limit 10 deg/s, cruise
1 m/s: the back-off's turn radius 1 / (0.8 * 10 deg/s) = 7.16 m)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from companion.config import parse_scenario
from companion.guidance_backoff import backoff, backoff_standoff, passed_escape, turn_radius_m
from companion.guidance_checks import at_standoff, line_up_short
from companion.guidance_reference import axis_line, nose_aim, sample
from companion.guidance_types import (
    DockSeen,
    GuidanceConfig,
    GuidanceState,
    LogEvent,
    RequestPlan,
)
from companion.telemetry import VehicleState
from tests.companion.test_guidance import SCENARIO, changes, setpoints, tracking_rig

S = GuidanceState
DOCK = (100.0, 0.0, 10.0)
STANDOFF = (85.0, 0.0, 10.0)
R = 1.0 / (0.8 * math.radians(10.0))


@pytest.fixture(scope="module")
def cfg() -> GuidanceConfig:
    return GuidanceConfig.from_scenario(parse_scenario(SCENARIO))


def at(north: float, east: float, v: tuple[float, float, float] = (1.0, 0.0, 0.0)
       ) -> VehicleState:
    return VehicleState(1.0, 1.0, 1.0, (north, east, 10.0), v, 0.0, 0.0, 0.0, 0.0, 4,
                        "GUIDED", True)


def test_the_turn_radius_is_cruise_speed_over_the_turn_rate(cfg) -> None:
    assert turn_radius_m(cfg) == pytest.approx(R)


@pytest.mark.parametrize(("east", "side"), [(2.0, 1.0), (-2.0, -1.0), (0.05, 1.0)])
def test_near_the_mouth_heading_in_the_way_out_is_abeam_on_the_vehicles_side(
        cfg, east, side) -> None:
    way = backoff(cfg, DOCK, at(97.0, east))
    assert way.standoff_ned_m == pytest.approx(STANDOFF)
    assert way.escape_ned_m is not None
    n, e, d = way.escape_ned_m
    # a half turn's width (two radii) out from the vehicle, abeam of it, at its depth
    assert (n, d) == pytest.approx((97.0, 10.0))
    assert e == pytest.approx(east + side * 2.0 * R)


def test_on_the_axis_the_side_comes_from_the_velocity_then_starboard(cfg) -> None:
    west = backoff(cfg, DOCK, at(97.0, 0.0, (1.0, -0.2, 0.0))).escape_ned_m
    assert west is not None and west[1] == pytest.approx(-2.0 * R)
    ahead = backoff(cfg, DOCK, at(97.0, 0.0, (1.0, 0.0, 0.0))).escape_ned_m
    assert ahead is not None and ahead[1] == pytest.approx(2.0 * R)  # starboard of north


@pytest.mark.parametrize(("east", "far"), [(1.0, True), (0.3, True), (3.0, False)])
def test_heading_in_across_the_axis_near_it_it_turns_away_on_the_far_side(
        cfg, east, far) -> None:
    # heading in 30 deg towards the axis: turning away, it comes R (1 - cos 30) = 0.96 m
    # nearer the axis first. From 1 m or 0.3 m off that is within the rim's reach
    # (0.6 + 0.095 m): it turns away on the side it is heading to; from 3 m it keeps clear
    v = (math.cos(math.radians(30.0)), -math.sin(math.radians(30.0)), 0.0)
    escape = backoff(cfg, DOCK, at(97.0, east, v)).escape_ned_m
    assert escape is not None
    assert escape[1] == pytest.approx(east - 2.0 * R if far else east + 2.0 * R)


def test_past_the_mouth_plane_beside_the_dock_it_turns_away_too(cfg) -> None:
    # a pass clear of the rim, 2 m east, now 3 m past the mouth plane and going on
    way = backoff(cfg, DOCK, at(103.0, 2.0))
    assert way.escape_ned_m == pytest.approx((103.0, 2.0 + 2.0 * R, 10.0))


def test_a_current_setting_it_back_towards_the_axis_widens_the_way_out(cfg) -> None:
    c = replace(cfg, problem=replace(cfg.problem, current_ned_mps=(0.0, -0.4, 0.0)))
    way = backoff(c, DOCK, at(97.0, 2.0))
    assert way.escape_ned_m is not None
    # the half turn takes pi R / u = 22.5 s, in which 0.4 m/s carries it 9.0 m back west
    assert way.escape_ned_m[1] == pytest.approx(2.0 + 2.0 * R + 0.4 * math.pi * R)
    helping = replace(cfg, problem=replace(cfg.problem, current_ned_mps=(0.0, 0.4, 0.0)))
    out = backoff(helping, DOCK, at(97.0, 2.0)).escape_ned_m
    assert out is not None and out[1] == pytest.approx(2.0 + 2.0 * R)  # no narrower


@pytest.mark.parametrize("vehicle", [
    at(100.0 - 2.0 * R - 0.5, 2.0),            # farther out than two turn radii
    at(97.0, 2.0, (-1.0, 0.0, 0.0)),           # already heading away from the dock
    at(97.0, 2.0 * R + 0.5),                   # abreast, but beyond a half turn's reach
])
def test_out_of_reach_of_the_dock_it_goes_straight_back(cfg, vehicle) -> None:
    way = backoff(cfg, DOCK, vehicle)
    assert way.escape_ned_m is None and way.standoff_ned_m == pytest.approx(STANDOFF)


def test_the_escape_point_is_passed_near_it_or_back_before_it_moving_away(cfg) -> None:
    escape = (97.0, 16.3, 10.0)
    assert passed_escape(cfg, at(98.0, 15.0), escape)  # within 3 m
    assert passed_escape(cfg, at(96.0, 10.0, (-1.0, 0.0, 0.0)), escape)
    assert not passed_escape(cfg, at(96.0, 10.0, (1.0, 0.0, 0.0)), escape)  # still closing
    assert not passed_escape(cfg, at(102.0, 12.0, (-1.0, 0.0, 0.0)), escape)  # not back yet


def test_an_abort_near_the_mouth_turns_away_then_heads_for_the_stand_off_point() -> None:
    rig = tracking_rig(abort_error_m=8.0, replan_error_m=3.0)
    rig.north, rig.east = 97.0, 9.0  # 9 m off the plan, 3 m before the mouth, heading in
    acts = rig.step()
    got = changes(acts)
    assert got[0][0] == S.ABORT, got
    assert got[0][1].endswith(f"back off to the stand-off point, turning away from the dock "
                              f"by [97.0, {9.0 + 2.0 * R:.2f}, 10.0]"), got
    sp = setpoints(rig.advance(0.2, move=False))[-1].setpoint
    assert sp.position_ned_m == pytest.approx((97.0, 9.0 + 2.0 * R, 10.0), abs=0.01)
    assert sp.velocity_ned_mps[1] > 0.99  # east: away from the axis, not round towards it
    rig.north, rig.east = 99.0, 14.0  # in the turn
    rig.step()
    assert rig.memory.reference is not None and rig.memory.reference.then_ned_m is not None
    rig.north, rig.east = 97.5, 22.0  # at the escape point: on to the stand-off point
    rig.step()
    assert rig.memory.state == S.ABORT
    assert rig.memory.reference is not None
    assert rig.memory.reference.origin_ned_m == pytest.approx(STANDOFF)
    assert any(isinstance(a, LogEvent) and a.message.startswith("turned away from the dock")
               for a in rig.log)


def test_a_zone_on_the_way_out_sends_it_straight_back_with_a_warning() -> None:
    rig = tracking_rig(no_fly=({"center": [97.0, 18.0, 10.0], "radius": 2.0},),
                       abort_error_m=8.0, replan_error_m=3.0)
    rig.north, rig.east = 97.0, 9.0
    acts = rig.step()
    assert changes(acts)[0][0] == S.ABORT
    assert changes(acts)[0][1].endswith(": back off to the stand-off point"), changes(acts)
    assert any(isinstance(a, LogEvent) and a.level == "warning"
               and "crosses a no-fly zone: straight back instead" in a.message for a in acts)
    assert rig.memory.reference is not None
    assert rig.memory.reference.origin_ned_m == pytest.approx(STANDOFF)


@pytest.mark.parametrize(("north", "east", "short"), [
    # line of sight (lookahead 3 m, intercept <= 15 deg), turn radius 5.73 m: from 2 m off
    # the turn-in takes 1.48 m, the cut at 15 deg down to 0.80 m off 4.46 m, the easing
    # onto the mouth's clearance (0.505 m) 3 ln(0.80 / 0.505) = 1.39 m: 7.3 m
    (96.0, 2.0, True),
    (92.0, 2.0, False),   # in 8 m it can
    (99.0, 0.45, False),  # within the mouth's clearance: nothing to shift
    (101.0, 2.0, False),  # past the mouth plane: not a run down the axis
])
def test_too_near_the_mouth_to_line_up(cfg, north, east, short) -> None:
    why = line_up_short(cfg, DOCK, (north, east, 10.0))
    assert (why is not None) == short, why
    if short:
        assert why == "2.00 m off the dock axis 4.0 m before the mouth: too near to line " \
                      "up (that takes 7.3 m)"


def test_a_dock_seen_too_late_to_line_up_on_aborts_at_once() -> None:
    rig = tracking_rig(abort_error_m=8.0, replan_error_m=3.0)
    rig.north = 95.0  # on the plan, 5 m before the mouth
    rig.t = rig.request().t_start_s + 95.0 - rig.request().problem.start.position_ned_m[0]
    assert changes(rig.step())[0][0] == S.TERMINAL
    got = changes(rig.step(DockSeen(rig.t, (100.0, 2.5, 10.0))))
    assert got and got[0][0] == S.ABORT, got
    assert got[0][1].startswith("2.50 m off the dock axis 5.0 m before the mouth: too near"), got
    # backing off from the dock it now knows: on the vehicle's side of that dock's axis
    # (west: the plan's dock, on whose axis the vehicle is, would have given east), to
    # that dock's stand-off point
    ref = rig.memory.reference
    assert ref is not None and ref.then_ned_m == pytest.approx((85.0, 2.5, 10.0))
    assert ref.origin_ned_m == pytest.approx((95.0, -2.0 * R, 10.0))


@pytest.mark.parametrize(("seen", "reports", "axis"), [
    ((100.0, 0.5, 10.0), 2, True),    # 0.5 m across the axis, twice
    ((100.0, 0.5, 10.0), 1, False),   # once: as likely beacon noise
    ((100.0, 0.6, 10.0), 1, True),    # past the mouth's clearance (0.505 m): at once
    ((100.0, 0.2, 10.0), 3, False),   # within half the clearance
    ((100.0, 0.0, 10.3), 2, True),    # across the axis in depth counts too
    ((101.5, 0.1, 10.0), 3, False),   # along the axis: the plan still ends in the mouth
])
def test_on_the_terminal_run_a_dock_half_a_mouth_across_the_plan_takes_the_axis(
        seen, reports, axis) -> None:
    # dock_moved_m is 1 m, but a plan ending 0.5 m to the side of the dock passes the mouth
    # at its rim: on the terminal run more than half the mouth's clearance (0.25 m) across
    # the axis on two reports in a row, or more than all of it on one, is a moved dock (a
    # beacon's noise is seldom that large twice). The guidance used to fly such a
    # plan in, miss the mouth, and take the pass of its own dock's throat for docked
    rig = tracking_rig()
    rig.north = 92.0
    rig.t = rig.request().t_start_s + 92.0 - rig.request().problem.start.position_ned_m[0]
    assert changes(rig.step())[0][0] == S.TERMINAL
    acts = []
    for _ in range(reports):
        acts += rig.step(DockSeen(rig.t, seen))
    assert rig.memory.state == S.TERMINAL
    assert rig.memory.reference is not None
    assert (rig.memory.reference.kind == "axis") == axis, rig.memory.reference.kind
    took = [a for a in acts if isinstance(a, LogEvent)
            and a.message == f"down the dock axis to {list(seen)}"]
    assert bool(took) == axis


def test_the_run_down_the_axis_cuts_in_at_most_15_deg_then_eases_onto_it(cfg) -> None:
    ref = axis_line(cfg, DOCK, 0.0)  # still water: 1 m/s down the axis
    for east, angle in [(1.5, 15.0), (0.3, math.degrees(math.atan(0.1))), (0.0, 0.0),
                        (-0.3, -math.degrees(math.atan(0.1)))]:
        s = sample(ref, 5.0, (95.0, east, 10.0))
        v = np.asarray(s.velocity_ned_mps)
        assert np.linalg.norm(v) == pytest.approx(1.0)
        # towards the axis (west of it from the east side), never more than 15 deg
        assert math.degrees(math.atan2(-v[1], v[0])) == pytest.approx(angle), east
        # the position target is the vehicle: the autopilot's position loop adds no cut
        assert s.position_ned_m == pytest.approx((95.0, east, 10.0))
    below = np.asarray(sample(ref, 5.0, (95.0, 0.0, 10.3)).velocity_ned_mps)
    assert below[2] < 0.0 and below[0] > 0.99  # off the axis in depth: up onto it


@pytest.mark.parametrize("interruption", ["pause", "link"])
def test_a_back_off_interrupted_goes_on_from_where_the_vehicle_is(interruption) -> None:
    # it used to plan a retry from wherever the vehicle was when GUIDED or the link came
    # back: mid-escape, a plan from just before the mouth
    rig = tracking_rig(abort_error_m=8.0, replan_error_m=3.0)
    rig.north, rig.east = 97.0, 9.0
    rig.step()
    assert rig.memory.state == S.ABORT and rig.memory.retries == 1
    asked = len([a for a in rig.log if isinstance(a, RequestPlan)])
    if interruption == "pause":
        rig.mode = 19
        rig.step()
        assert rig.memory.state == S.PAUSED
        rig.mode = 4
        got = changes(rig.step())
        why = "GUIDED and armed again: on with the back-off: back off to the stand-off point"
    else:
        rig.advance(3.0, telemetry=False, move=False)
        assert rig.memory.state == S.LINK_LOST
        got = changes(rig.step())
        why = "telemetry back in GUIDED: on with the back-off: back off to the stand-off point"
    assert got[-1][0] == S.ABORT and got[-1][1].startswith(why), got
    assert "turning away from the dock" in got[-1][1]  # still near the dock, still closing
    assert rig.memory.retries == 1  # the same attempt's back-off: no retry spent
    assert len([a for a in rig.log if isinstance(a, RequestPlan)]) == asked  # no plan


def test_reports_off_an_earlier_plans_dock_do_not_move_the_dock_of_the_plan_after_it() -> None:
    # two reports 0.5 m off the plan's dock while tracking, then a plan to that estimate
    # (as a replan makes it): on the terminal run the count left from before must not send
    # the vehicle down the axis off a plan that already ends at the estimate
    rig = tracking_rig()
    for _ in range(2):
        rig.step(DockSeen(rig.t, (100.0, 0.5, 10.0)))
    assert rig.memory.dock_off_reports == 2
    rig.memory = replace(rig.memory, plan_dock_ned_m=rig.memory.dock_ned_m)
    rig.north = 92.0
    rig.t = rig.request().t_start_s + 92.0 - rig.request().problem.start.position_ned_m[0]
    acts = rig.step()
    assert changes(acts)[0][0] == S.TERMINAL
    assert rig.memory.reference is not None and rig.memory.reference.kind == "plan"
    assert not any(isinstance(a, LogEvent) and a.message.startswith("down the dock axis")
                   for a in acts)


def test_a_dock_estimate_moving_during_a_back_off_moves_its_stand_off_point() -> None:
    # the back-off was built to the plan's dock; the beacon then puts the dock 4 m east:
    # the stand-off point on the old axis would start the retry 4 m off the new one, and a
    # dock that moved nearer would put it inside the corridor, where the planner refuses
    rig = tracking_rig(abort_error_m=8.0, replan_error_m=3.0)
    rig.north, rig.east = 97.0, 9.0
    rig.step()
    assert rig.memory.state == S.ABORT and rig.memory.retries == 1
    rig.north, rig.east = 97.5, 22.0  # at the escape point: on to the stand-off point
    rig.step()
    assert rig.memory.reference is not None
    assert rig.memory.reference.origin_ned_m == pytest.approx(STANDOFF)
    rig.step(DockSeen(rig.t, (100.0, 0.5, 10.0)))  # within dock_moved_m: no change
    assert rig.memory.reference.origin_ned_m == pytest.approx(STANDOFF)
    got = []
    for _ in range(30):
        got += changes(rig.step(DockSeen(rig.t, (100.0, 4.0, 10.0))))
    est = rig.memory.dock_ned_m
    assert est is not None and est[1] == pytest.approx(4.0, abs=0.1)
    assert got and all(s == S.ABORT and "dock estimate moved" in why for s, why in got), got
    assert rig.memory.retries == 1  # the same back-off, not a retry spent
    ref = rig.memory.reference
    assert ref is not None and ref.kind == "point" and ref.then_ned_m is None
    # the last rebuild was within dock_moved_m of where the estimate settled
    assert ref.origin_ned_m[0] == pytest.approx(85.0)
    assert ref.origin_ned_m[1] == pytest.approx(est[1], abs=1.0)
    assert rig.memory.plan_dock_ned_m is not None
    assert math.dist(rig.memory.plan_dock_ned_m, est) <= 1.0
    # the retry, asked at the new stand-off point, plans to the estimate
    rig.north, rig.east = 85.0, ref.origin_ned_m[1]
    rig.step()
    assert rig.memory.state == S.PLANNING
    assert rig.request().problem.dock.position_ned_m == pytest.approx(
        rig.memory.dock_ned_m)


def test_the_nose_is_aimed_at_the_mouth() -> None:
    # the nose 0.6 m ahead of the reported position: the plans end, and the run down the
    # axis runs, that far back along the hull's axis at the entry heading
    rig = tracking_rig(nose_ahead_m=0.6)
    req = rig.request()
    assert req.problem.dock.position_ned_m == pytest.approx((99.4, 0.0, 10.0))
    cfg = rig.guidance.config
    assert axis_line(cfg, DOCK, 0.0).origin_ned_m == pytest.approx((99.4, 0.0, 10.0))
    # a plan crabbed 10 deg to starboard ends with the centre 0.6 sin(10 deg) to port
    crab = math.radians(10.0)
    crabbed = replace(cfg, problem=cfg.problem.with_dock(replace(cfg.problem.dock,
                                                                 crab_rad=crab)))
    assert nose_aim(crabbed, DOCK) == pytest.approx(
        (100.0 - 0.6 * math.cos(crab), -0.6 * math.sin(crab), 10.0))
    # the run down the axis in a current from the west heads the hull up into it, to port:
    # its line runs to starboard of the axis by the nose's offset, so the nose is on it
    west = GuidanceConfig.from_scenario(parse_scenario(
        {**SCENARIO, "current": {"speed": 0.2, "direction_deg": 90.0}}))
    ref = axis_line(replace(west, nose_ahead_m=0.6), DOCK, 0.0)
    assert ref.yaw_rad == pytest.approx(-math.asin(0.2 / 1.0))
    hull = np.array([math.cos(ref.yaw_rad), math.sin(ref.yaw_rad), 0.0])
    assert np.asarray(ref.origin_ned_m) + 0.6 * hull == pytest.approx(DOCK)
    assert ref.origin_ned_m[1] == pytest.approx(0.6 * 0.2)
    # the stand-off point, and how far back counts as backed off, are from the plan's end:
    # a retry from there starts outside the planner's corridor (15 m from where it ends)
    assert backoff_standoff(cfg, DOCK) == pytest.approx((84.4, 0.0, 10.0))
    away = (-1.0, 0.0, 0.0)
    assert not at_standoff(cfg, DOCK, at(84.7, 3.0, away), backoff_standoff(cfg, DOCK))
    assert at_standoff(cfg, DOCK, at(84.3, 3.0, away), backoff_standoff(cfg, DOCK))


def test_the_checks_at_the_mouth_judge_the_nose() -> None:
    # the reported position 0.4 m before the mouth plane, 0.62 m to the side of the axis
    # (inside the funnel wall's line there, 0.65 m): the nose, 0.6 m ahead, is already
    # through the plane off the mouth (radius 0.6 m)
    def crossing(nose_m: float) -> list:
        rig = tracking_rig(nose_ahead_m=nose_m)
        rig.north, rig.east = 99.0, 0.62  # where the plan (1 m/s north) is at this time
        rig.t = rig.request().t_start_s + 99.0 - rig.request().problem.start.position_ned_m[0]
        got = changes(rig.step())
        rig.north = 99.6
        rig.t += 0.6
        return got + changes(rig.step())

    got = crossing(0.6)
    assert got and got[-1][0] == S.ABORT, got
    assert got[-1][1].startswith("crossed the mouth plane 0.62 m off the axis"), got
    centre = crossing(0.0)  # the centre has not crossed, and keeps inside the wall's line
    assert centre and centre[-1][0] == S.TERMINAL, centre
