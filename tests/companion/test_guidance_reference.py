"""The planner's start state taken from the reference the vehicle flies."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from companion.guidance_reference import (
    COAST_CLEAR_S,
    LEAD_IN_MAX_S,
    adopt,
    coast_line,
    is_loiter,
    loiter_circle,
    loiter_path,
    retime,
    sample,
    start_of,
)
from companion.guidance_types import Reference
from companion.planner import PlanResult, PlanStatus, Trajectory
from companion.telemetry import VehicleState


def circle_plan(radius_m: float = 20.0, speed_mps: float = 1.0) -> PlanResult:
    """A plan round a horizontal circle, counter-clockwise seen from above in NED (north
    then east): its acceleration points to the centre."""
    t = np.linspace(0.0, 60.0, 601)
    w = speed_mps / radius_m
    pos = np.column_stack([radius_m * np.sin(w * t), radius_m * (1 - np.cos(w * t)),
                           np.full(t.size, 10.0)])
    vel = np.column_stack([speed_mps * np.cos(w * t), speed_mps * np.sin(w * t),
                           np.zeros(t.size)])
    acc = np.column_stack([-speed_mps * w * np.sin(w * t), speed_mps * w * np.cos(w * t),
                           np.zeros(t.size)])
    yaw = w * t
    z = np.zeros(t.size)
    traj = Trajectory(t, pos, vel, acc, yaw, z, np.full(t.size, w), vel.copy())
    return PlanResult(PlanStatus.FEASIBLE, "test", traj, {}, 1.0, 1, 1, 0.1)


def test_a_start_from_the_plan_carries_its_turn() -> None:
    plan = circle_plan()
    ref = Reference("plan", 100.0, plan=plan)
    start = start_of(ref, 110.0)
    w = 1.0 / 20.0
    np.testing.assert_allclose(start.accel_ned_mps2,
                               (-w * math.sin(w * 10.0), w * math.cos(w * 10.0), 0.0),
                               atol=1e-4)
    assert math.isclose(start.yaw_rate_rad_s, w)


def test_a_start_from_a_line_has_no_acceleration() -> None:
    ref = Reference("line", 0.0, origin_ned_m=(0.0, 0.0, 10.0), velocity_ned_mps=(1.0, 0.0, 0.0))
    assert start_of(ref, 5.0).accel_ned_mps2 == (0.0, 0.0, 0.0)


def straight_north(start_n: float, speed_mps: float = 1.0) -> PlanResult:
    t = np.linspace(0.0, 50.0, 501)
    pos = np.column_stack([start_n + speed_mps * t, np.zeros(t.size), np.full(t.size, 10.0)])
    vel = np.tile([speed_mps, 0.0, 0.0], (t.size, 1))
    z = np.zeros(t.size)
    traj = Trajectory(t, pos, vel, np.zeros((t.size, 3)), z, z, z, vel.copy())
    return PlanResult(PlanStatus.FEASIBLE, "test", traj, {}, 1.0, 1, 1, 0.1)


def retimed_lags(behind_m: float) -> tuple[list[float], Reference]:
    """The vehicle comes up ``behind_m`` behind the plan's first point at 1 m/s, the plan's
    clock retimed on every telemetry sample (20 Hz) as the guidance does: how far the
    vehicle is ahead of the reference at each sample, 10 s of them, and the last
    reference."""
    ref = Reference("plan", 0.0, plan=straight_north(50.0))
    lags = []
    for k in range(200):
        t = 0.05 * k
        north = 50.0 - behind_m + t
        want = sample(ref, t)
        ref = retime(ref, want, (north, 0.0, 10.0), 0.2, t)
        assert ref.t0_s <= t + LEAD_IN_MAX_S  # never further back on the lead-in
        lags.append(north - sample(ref, t).position_ned_m[0])
    return lags, ref


def test_retiming_brings_the_reference_abreast_of_a_vehicle_just_short_of_the_start() -> None:
    # 0.8 m short: the reference runs back on the line leading into the start and comes
    # abreast (it used to hold on the start, 0.8 m ahead, until the vehicle got there)
    lags, ref = retimed_lags(0.8)
    assert lags[0] == pytest.approx(-0.64)  # the first slide: a fifth of the 0.8 m
    assert max(abs(x) for x in lags[20:]) < 0.01  # abreast after 1 s, across the start too
    assert ref.t0_s > 0.0  # the clock follows the vehicle: later than first set


def test_retiming_holds_a_vehicle_far_short_of_the_start_and_follows_it_past() -> None:
    # 5 m short: the reference goes back LEAD_IN_MAX_S of the start velocity (1 m), no
    # further, and holds there; 3 s after the vehicle has passed the start (north 53) it
    # is abreast of the vehicle again
    lags, _ = retimed_lags(5.0)
    assert lags[5] == pytest.approx(-(5.0 - LEAD_IN_MAX_S) + 0.25)  # held 1 m back
    assert abs(lags[160]) < 1.0, lags[160]
    assert abs(lags[-1]) < 0.5, lags[-1]


def test_a_plan_taken_up_short_of_its_start_begins_abreast_of_the_vehicle() -> None:
    # a replan starts where the reference was predicted to be; the vehicle, a little
    # slow, is 0.2 m short of it and 0.1 m to the side when the plan is taken up
    plan = straight_north(50.0, speed_mps=2.0)
    v = dataclasses.replace(heading_north(2.0, at=(49.8, 0.1, 10.0)), position_t_boot_s=32.0)
    ref, gap = adopt(v, plan, 32.0)
    assert gap == pytest.approx(math.hypot(0.2, 0.1))  # off the plan: to its start
    here = sample(ref, 32.0).position_ned_m
    assert here == pytest.approx((49.8, 0.0, 10.0))  # abreast, on the line leading in
    # a setpoint 0.1 s later: 0.2 m on, the vehicle's own progress (it was 0.6 m ahead)
    assert sample(ref, 32.1).position_ned_m[0] == pytest.approx(50.0)
    assert sample(ref, 32.2).velocity_ned_mps == pytest.approx((2.0, 0.0, 0.0))
    # further back than LEAD_IN_MAX_S, the reference is that far back on the lead-in
    back = dataclasses.replace(v, position_ned_m=(40.0, 0.0, 10.0))
    ref3, _ = adopt(back, plan, 32.0)
    assert sample(ref3, 32.0).position_ned_m[0] == pytest.approx(50.0 - 2.0 * LEAD_IN_MAX_S)
    # past the start it is the plan's nearest point, as before
    on = dataclasses.replace(v, position_ned_m=(60.0, 0.3, 10.0))
    ref2, gap2 = adopt(on, plan, 32.0)
    assert gap2 == pytest.approx(0.3)
    assert sample(ref2, 32.0).position_ned_m == pytest.approx((60.0, 0.0, 10.0))


# ----------------------------------------------------------------------- the coast line
NO_CURRENT = np.zeros(3)


def heading_north(speed_mps: float = 1.0, at: tuple[float, float, float] = (0.0, 0.0, 10.0)
                  ) -> VehicleState:
    return VehicleState(5.0, 5.0, 5.0, at, (speed_mps, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, 4,
                        "GUIDED", True)


YAW_RATE_MAX = math.radians(10.0)


def line_gap_m(ref: Reference, centers: np.ndarray, radii: np.ndarray, seconds: float
               ) -> float:
    """Least clearance of the reference from the spheres over ``seconds``, sampled as the
    setpoints sample it."""
    t = np.linspace(0.0, seconds, 2001)
    p = np.array([sample(ref, ref.t0_s + x).position_ned_m for x in t])
    return float(min((np.linalg.norm(p - c, axis=1) - r).min()
                     for c, r in zip(centers, radii, strict=True)))


def coast(v: VehicleState, centers: np.ndarray | None = None, radii: np.ndarray | None = None,
          current: np.ndarray = NO_CURRENT) -> Reference:
    return coast_line(v, current, 1.0, 2.0, yaw_rate_max_rad_s=YAW_RATE_MAX,
                      centers_ned_m=centers, radii_m=radii)


def test_the_coast_line_runs_straight_on_when_the_way_is_clear() -> None:
    centers, radii = np.array([[0.0, 30.0, 10.0]]), np.array([8.0])  # abeam, well clear
    ref = coast(heading_north(1.2), centers, radii)
    assert ref.kind == "line" and ref.yaw_rad == 0.0 and ref.turn_s == 0.0
    np.testing.assert_allclose(sample(ref, ref.t0_s + 10.0).position_ned_m, (12.0, 0.0, 10.0))


def test_the_coast_line_turns_out_of_the_way_of_a_zone_ahead_as_the_vehicle_can() -> None:
    # a grown sphere 12 m ahead, a little east of the track: the line turns west (more
    # room that side), at 0.8 of the heading-rate limit, and keeps 20 s of travel clear
    centers, radii = np.array([[20.0, 1.0, 10.0]]), np.array([8.6])
    v = heading_north()
    ref = coast(v, centers, radii)
    assert ref.kind == "line" and ref.yaw_rad < 0.0, ref
    assert line_gap_m(ref, centers, radii, COAST_CLEAR_S) > 0.0
    assert ref.turn_s > 0.0 and ref.yaw_rad > -math.radians(90.0)
    # it starts where the vehicle is, on its heading, and turns no faster than it may
    first = sample(ref, ref.t0_s)
    np.testing.assert_allclose(first.position_ned_m, v.position_ned_m, atol=1e-12)
    assert first.yaw_rad == pytest.approx(v.yaw_rad)
    mid = sample(ref, ref.t0_s + 0.5 * ref.turn_s)
    assert mid.yaw_rate_rad_s == pytest.approx(-0.8 * YAW_RATE_MAX)
    # the positions are the integral of the velocities, through the turn and after it
    t = np.linspace(0.0, 2.0 * ref.turn_s, 401)
    p = np.array([sample(ref, ref.t0_s + x).position_ned_m for x in t])
    vel = np.array([sample(ref, ref.t0_s + x).velocity_ned_mps for x in t])
    np.testing.assert_allclose(np.diff(p, axis=0) / np.diff(t)[:, None],
                               0.5 * (vel[1:] + vel[:-1]), atol=1e-4)
    straight = coast(v)  # without the zones
    assert straight.yaw_rad == 0.0


def test_in_a_current_the_turn_is_flown_through_the_water() -> None:
    current = np.array([0.0, 0.3, 0.0])
    centers, radii = np.array([[20.0, 1.0, 10.0]]), np.array([8.6])
    v = VehicleState(5.0, 5.0, 5.0, (0.0, 0.0, 10.0), (1.0, 0.3, 0.0), 0.0, 0.0, 0.0, 0.0, 4,
                     "GUIDED", True)
    ref = coast(v, centers, radii, current)
    assert ref.turn_s > 0.0
    for x in np.linspace(0.0, ref.turn_s * 1.5, 7):
        s = sample(ref, ref.t0_s + x)
        water = np.asarray(s.velocity_ned_mps) - current
        # zero sway: the heading is the water-relative velocity's, at the surge kept
        assert math.atan2(water[1], water[0]) == pytest.approx(s.yaw_rad, abs=1e-9)
        assert np.linalg.norm(water) == pytest.approx(1.0)
    assert line_gap_m(ref, centers, radii, COAST_CLEAR_S) > 0.0


def test_inside_a_grown_zone_the_coast_line_leaves_it() -> None:
    centers, radii = np.array([[3.0, 0.0, 10.0]]), np.array([5.0])  # centre 3 m ahead
    ref = coast(heading_north(), centers, radii)
    assert ref.kind == "line"
    end = sample(ref, ref.t0_s + ref.turn_s)
    away = np.asarray(end.velocity_ned_mps) @ (np.asarray(end.position_ned_m) - centers[0])
    assert away > 0.0, ref


def test_too_close_to_turn_clear_the_coast_line_leaves_on_a_clear_heading_at_once() -> None:
    # 1.5 m from a grown zone dead ahead: no turn the vehicle can fly keeps clear, so the
    # line starts on the nearest clear heading (the first plan then starts clear of it)
    centers, radii = np.array([[10.0, 0.5, 10.0]]), np.array([8.5])
    ref = coast(heading_north(), centers, radii)
    assert ref.kind == "line" and ref.turn_s == 0.0 and ref.yaw_rad != 0.0
    assert line_gap_m(ref, centers, radii, COAST_CLEAR_S) > 0.0
    flyable = dataclasses.replace(ref, turn_rate_rad_s=math.copysign(0.8 * YAW_RATE_MAX,
                                                                     ref.yaw_rad),
                                  turn_s=abs(ref.yaw_rad) / (0.8 * YAW_RATE_MAX))
    assert line_gap_m(flyable, centers, radii, COAST_CLEAR_S) <= 0.0


def test_boxed_in_the_coast_line_turns_for_the_most_room() -> None:
    angles = np.radians(np.arange(0.0, 360.0, 30.0))
    centers = np.column_stack([12.0 * np.cos(angles), 12.0 * np.sin(angles),
                               np.full(angles.size, 10.0)])
    radii = np.full(angles.size, 6.0)
    v = heading_north()
    ref = coast(v, centers, radii)
    assert ref.kind == "line" and ref.turn_s > 0.0
    got = line_gap_m(ref, centers, radii, COAST_CLEAR_S)
    assert line_gap_m(coast(v), centers, radii, COAST_CLEAR_S) < got < 0.0


def loiter(v: VehicleState, away: tuple[float, float, float], *, toward: bool = False
           ) -> Reference | None:
    return loiter_circle(v, NO_CURRENT, 1.0, 2.0, yaw_rate_max_rad_s=YAW_RATE_MAX,
                         away_from_ned_m=away, toward=toward)


def test_the_loiter_circle_turns_away_from_the_dock_and_comes_back_round() -> None:
    # heading north at 1.5 m/s with the dock to starboard (east): the circle turns to
    # port at 0.8 of the heading-rate limit at the cruise speed (1 m/s), and a revolution
    # later is back where it began, never nearer the dock than the start
    v = heading_north(1.5)
    dock = (0.0, 15.0, 10.0)
    ref = loiter(v, dock)
    assert ref is not None and is_loiter(ref) and not is_loiter(coast(v))
    rate = 0.8 * YAW_RATE_MAX
    first = sample(ref, ref.t0_s)
    np.testing.assert_allclose(first.position_ned_m, v.position_ned_m, atol=1e-9)
    np.testing.assert_allclose(first.velocity_ned_mps, (1.0, 0.0, 0.0), atol=1e-9)
    assert first.yaw_rad == pytest.approx(0.0, abs=1e-9)
    assert first.yaw_rate_rad_s == pytest.approx(-rate)
    t = np.linspace(0.0, 2.0 * math.pi / rate, 721)
    p = np.array([sample(ref, ref.t0_s + x).position_ned_m for x in t])
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(t)
    np.testing.assert_allclose(speed, 1.0, rtol=1e-4)
    np.testing.assert_allclose(p[-1], v.position_ned_m, atol=1e-6)
    radius = 1.0 / rate
    assert p[:, 1].min() == pytest.approx(-2.0 * radius, rel=1e-3)  # all on the west side
    assert (np.linalg.norm(p - dock, axis=1) >= 15.0 - 1e-6).all()
    # to starboard when the dock is to port, and towards the dock when asked
    for other in (loiter(v, (0.0, -15.0, 10.0)), loiter(v, dock, toward=True)):
        assert other is not None
        assert sample(other, other.t0_s).yaw_rate_rad_s == pytest.approx(rate)


def test_the_loiter_path_is_a_revolution_and_20_s_more() -> None:
    # what must keep clear (the zones, the dock) for the circle to be flown
    ref = loiter(heading_north(1.0), (0.0, 15.0, 10.0))
    assert ref is not None
    path = loiter_path(ref)
    span = 2.0 * math.pi / (0.8 * YAW_RATE_MAX) + COAST_CLEAR_S
    np.testing.assert_allclose(path[-1], sample(ref, ref.t0_s + span).position_ned_m,
                               atol=1e-9)
    assert np.linalg.norm(np.diff(path, axis=0), axis=1).max() < 0.5  # dense enough


def test_no_loiter_circle_without_a_heading_rate_limit() -> None:
    free = loiter_circle(heading_north(1.0), NO_CURRENT, 1.0, 2.0, yaw_rate_max_rad_s=math.inf,
                         away_from_ned_m=(0.0, 15.0, 10.0))
    assert free is None
