"""The dock judge on synthetic crossing paths, and the beacon's reports."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.config import Dock
from sitl_sim.beacon import Beacon, axis_quaternion_ned
from sitl_sim.dock_judge import DockJudge, Outcome, true_dock_pose
from sitl_sim.sim_config import BeaconConfig, DockTruthConfig

DOCK = Dock(position_ned_m=(100.0, 50.0, 10.0), yaw_rad=math.radians(30.0), pitch_rad=0.0,
            length_m=1.2, mouth_radius_m=0.6, throat_radius_m=0.15,
            entrance_angle_rad=math.radians(40.0), approach_speed_mps=1.0,
            approach_length_m=15.0)
HULL = 0.095


def fly(judge: DockJudge, start: np.ndarray, velocity: np.ndarray, seconds: float,
        dt: float = 0.05, *, yaw_rad: float | None = None, pitch_rad: float = 0.0):
    """Straight-line flight, one judge update per step; the first verdict."""
    for k in range(int(seconds / dt) + 1):
        t = k * dt
        p = start + velocity * t
        r = judge.update(t, tuple(p), tuple(velocity), yaw_rad, pitch_rad)
        if r is not None:
            return r
    return None


def along_axis(offset_lateral: float = 0.0, angle_deg: float = 0.0, speed: float = 1.0, *,
               truth: DockTruthConfig | None = None, hull_yaw_deg: float | None = None,
               nose_m: float = 0.0):
    judge = DockJudge(DOCK, truth or DockTruthConfig(), HULL, max_entry_speed_mps=1.5,
                      nose_m=nose_m)
    axis = DOCK.axis_ned
    lateral = np.array([-axis[1], axis[0], 0.0])
    a = math.radians(angle_deg)
    direction = math.cos(a) * axis + math.sin(a) * lateral
    mouth = np.asarray(DOCK.position_ned_m) + offset_lateral * lateral
    start = mouth - 10.0 * direction
    yaw = None if hull_yaw_deg is None else DOCK.yaw_rad + math.radians(hull_yaw_deg)
    return fly(judge, start, speed * direction, 30.0, yaw_rad=yaw)


def test_straight_down_the_axis_docks_with_exact_figures() -> None:
    r = along_axis()
    assert r is not None and r.outcome == Outcome.DOCKED
    assert r.mouth_offset_m == pytest.approx(0.0, abs=1e-9)
    assert r.approach_angle_deg == pytest.approx(0.0, abs=1e-6)
    assert r.speed_mps == pytest.approx(1.0)
    assert r.sim_time_s == pytest.approx(10.0)  # 10 m at 1 m/s, interpolated between steps
    assert r.crossing_position_ned_m == pytest.approx(DOCK.position_ned_m)


def test_inside_the_mouth_less_hull_radius_docks_and_beyond_collides() -> None:
    inside = along_axis(offset_lateral=0.6 - HULL - 0.01)
    assert inside is not None and inside.outcome == Outcome.DOCKED
    rim = along_axis(offset_lateral=0.6 - HULL + 0.01)
    assert rim is not None and rim.outcome == Outcome.COLLISION
    assert rim.mouth_offset_m == pytest.approx(0.6 - HULL + 0.01)


def test_clear_of_the_mouth_is_missed() -> None:
    r = along_axis(offset_lateral=2.0)
    assert r is not None and r.outcome == Outcome.MISSED
    assert r.mouth_offset_m == pytest.approx(2.0)


def test_steeper_than_half_the_entrance_angle_collides() -> None:
    ok = along_axis(angle_deg=19.0)
    assert ok is not None and ok.outcome == Outcome.DOCKED
    assert ok.approach_angle_deg == pytest.approx(19.0)
    steep = along_axis(angle_deg=21.0)
    assert steep is not None and steep.outcome == Outcome.COLLISION
    assert steep.approach_angle_deg == pytest.approx(21.0)


def test_a_hull_crabbed_past_the_funnel_wall_collides() -> None:
    # course down the axis, the hull headed off it (crabbing into a cross current)
    ok = along_axis(hull_yaw_deg=-19.0)
    assert ok is not None and ok.outcome == Outcome.DOCKED
    assert ok.hull_yaw_deg == pytest.approx(19.0)
    crab = along_axis(hull_yaw_deg=21.0)
    assert crab is not None and crab.outcome == Outcome.COLLISION
    assert "yawed" in crab.reason and crab.hull_yaw_deg == pytest.approx(21.0)
    assert math.isnan(along_axis().hull_yaw_deg)  # not judged without a heading


def test_the_nose_is_judged_where_it_crosses_the_mouth() -> None:
    # the centre 0.4 m off the axis on a course down it, the hull crabbed 10 deg: the nose
    # is 0.611 sin(10 deg) = 0.106 m further out, past the mouth less the hull radius
    # (0.505 m), and it reaches the plane 0.611 cos(10 deg) m (0.60 s at 1 m/s) earlier
    nose = 0.611
    centre = along_axis(offset_lateral=-0.4, hull_yaw_deg=-10.0)
    judged = along_axis(offset_lateral=-0.4, hull_yaw_deg=-10.0, nose_m=nose)
    assert centre is not None and centre.outcome == Outcome.DOCKED
    assert judged is not None and judged.outcome == Outcome.COLLISION and "rim" in judged.reason
    assert judged.mouth_offset_m == pytest.approx(0.4 + nose * math.sin(math.radians(10.0)))
    assert judged.sim_time_s == pytest.approx(10.0 - nose * math.cos(math.radians(10.0)))
    assert judged.nose_m == nose and centre.nose_m == 0.0
    # crabbed towards the axis, the nose is nearer it; along the axis it is on it
    inward = along_axis(offset_lateral=-0.4, hull_yaw_deg=10.0, nose_m=nose)
    assert inward is not None and inward.outcome == Outcome.DOCKED
    assert inward.mouth_offset_m == pytest.approx(0.4 - nose * math.sin(math.radians(10.0)))
    straight = along_axis(hull_yaw_deg=0.0, nose_m=nose)
    assert straight is not None and straight.mouth_offset_m == pytest.approx(0.0, abs=1e-9)
    assert straight.sim_time_s == pytest.approx(10.0 - nose)
    # without a heading the judge has no nose to place: the position is judged
    assert along_axis(offset_lateral=-0.4, nose_m=nose).sim_time_s == pytest.approx(10.0)


def test_a_nose_pitched_up_crosses_above_the_centre() -> None:
    judge = DockJudge(DOCK, DockTruthConfig(), HULL, max_entry_speed_mps=1.5, nose_m=0.611)
    axis = np.asarray(DOCK.axis_ned)
    start = np.asarray(DOCK.position_ned_m) - 10.0 * axis
    r = fly(judge, start, axis, 30.0, yaw_rad=DOCK.yaw_rad, pitch_rad=math.radians(20.0))
    assert r is not None and r.crossing_position_ned_m is not None
    # pitched up 20 deg, the nose is 0.611 sin(20 deg) m above the centre's path (up is -d)
    assert r.crossing_position_ned_m[2] == pytest.approx(
        DOCK.position_ned_m[2] - 0.611 * math.sin(math.radians(20.0)))
    assert r.mouth_offset_m == pytest.approx(0.611 * math.sin(math.radians(20.0)))


def test_too_fast_collides() -> None:
    r = along_axis(speed=1.6)
    assert r is not None and r.outcome == Outcome.COLLISION and "faster" in r.reason


def test_crossing_backwards_does_not_count_and_timeout_reports_closest_approach() -> None:
    judge = DockJudge(DOCK, DockTruthConfig(), HULL, 1.5)
    start = np.asarray(DOCK.position_ned_m) + 5.0 * DOCK.axis_ned
    assert fly(judge, start, -DOCK.axis_ned, 10.0) is None
    r = judge.timeout(10.0)
    assert r.outcome == Outcome.TIMEOUT
    assert r.closest_approach_m == pytest.approx(0.0, abs=0.06)
    d = r.to_dict()
    assert d["outcome"] == "timeout" and d["crossing_position_ned_m"] is None
    # no crossing, so no crossing figures (the contract's mouth offset is at the crossing)
    assert d["mouth_offset_m"] is None and d["approach_angle_deg"] is None
    assert d["speed_mps"] is None


def test_the_true_dock_is_offset_from_the_scenario_dock() -> None:
    truth = DockTruthConfig(offset_m=(0.0, 0.0, 1.0))  # one metre deeper than believed
    r = along_axis(truth=truth)  # flown at the believed dock
    assert r is not None and r.outcome == Outcome.MISSED
    assert r.mouth_offset_m == pytest.approx(1.0)


def test_dock_drift_moves_the_mouth() -> None:
    pose = true_dock_pose(DOCK, DockTruthConfig(drift_mps=(0.1, 0.0, 0.0)), 10.0)
    assert pose.mouth_ned_m == pytest.approx((101.0, 50.0, 10.0))


def test_beacon_rate_bias_noise_and_dropout() -> None:
    pose = true_dock_pose(DOCK, DockTruthConfig(), 0.0)
    cfg = BeaconConfig(rate_hz=2.0, noise_m=0.5, bias_m=(1.0, 0.0, 0.0), dropout=0.25)
    beacon = Beacon(cfg, np.random.default_rng(3))
    reports = [r for k in range(20000) if (r := beacon.report(k * 0.1, pose, (0.0, 0.0, 10.0)))]
    attempts = beacon.sent + beacon.dropped
    assert attempts == 4000  # 2 Hz over 2000 s
    assert beacon.dropped / attempts == pytest.approx(0.25, abs=0.03)
    err = np.array([r.position_ned_m for r in reports]) - pose.mouth_ned_m
    assert err.mean(axis=0) == pytest.approx((1.0, 0.0, 0.0), abs=0.05)
    assert err.std(axis=0) == pytest.approx((0.5, 0.5, 0.5), rel=0.1)


def test_beacon_out_of_range_is_silent() -> None:
    pose = true_dock_pose(DOCK, DockTruthConfig(), 0.0)
    beacon = Beacon(BeaconConfig(max_range_m=50.0), np.random.default_rng(0))
    assert beacon.report(0.0, pose, (0.0, 0.0, 10.0)) is None
    r = beacon.report(1.0, pose, (90.0, 50.0, 10.0))
    assert r is not None and r.distance_m == pytest.approx(10.0)


def test_axis_quaternion_rotates_north_onto_the_axis() -> None:
    axis = np.array([math.cos(0.3) * math.cos(1.0), math.cos(0.3) * math.sin(1.0),
                     -math.sin(0.3)])
    w, x, y, z = axis_quaternion_ned(axis)
    # rotate (1, 0, 0) by q
    rot = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])
    assert rot == pytest.approx(axis)


def test_crossing_the_mouth_plane_far_from_the_dock_is_not_judged() -> None:
    # manoeuvring behind the dock (20 m to the side) must not end the run as "missed"
    far = along_axis(offset_lateral=20.0)
    assert far is None
    near = along_axis(offset_lateral=2.0)  # within a few mouth radii: a missed attempt
    assert near is not None and near.outcome == Outcome.MISSED


def test_the_emulators_judge_lets_a_vehicle_come_round_after_a_miss() -> None:
    # a pass clear of the rim is no verdict for the emulator: it is kept as a miss, and the
    # next crossing is judged (the first verdict ended the run, so a retry was never flown)
    judge = DockJudge(DOCK, DockTruthConfig(), HULL, max_entry_speed_mps=1.5,
                      again_after_miss=True)
    axis = DOCK.axis_ned
    lateral = np.array([-axis[1], axis[0], 0.0])
    mouth = np.asarray(DOCK.position_ned_m)
    miss = fly(judge, mouth + 2.0 * lateral - 10.0 * axis, axis, 30.0)
    assert miss is not None and miss.outcome == Outcome.MISSED
    assert judge.result is None and judge.misses == [miss]
    # back out behind the mouth plane, then in down the axis
    for k in range(40):
        judge.update(30.0 + 0.5 * k, tuple(mouth - (1.0 + k) * axis), tuple(-axis))
    docked = None
    for k in range(400):
        t = 60.0 + 0.05 * k
        docked = judge.update(t, tuple(mouth - (10.0 - 0.05 * k) * axis), tuple(axis))
        if docked is not None:
            break
    assert docked is not None and docked.outcome == Outcome.DOCKED
    assert judge.result is docked and judge.misses == [miss]


def test_time_running_out_after_a_miss_gives_the_miss_and_without_it_the_miss_is_final(
        ) -> None:
    again = DockJudge(DOCK, DockTruthConfig(), HULL, max_entry_speed_mps=1.5,
                      again_after_miss=True)
    axis = DOCK.axis_ned
    lateral = np.array([-axis[1], axis[0], 0.0])
    start = np.asarray(DOCK.position_ned_m) + 2.0 * lateral - 10.0 * axis
    miss = fly(again, start, axis, 30.0)
    assert again.timeout(40.0) is miss and again.result is miss
    once = DockJudge(DOCK, DockTruthConfig(), HULL, max_entry_speed_mps=1.5)
    first = fly(once, start, axis, 30.0)
    assert first is not None and first.outcome == Outcome.MISSED and once.result is first


def test_a_beacon_report_is_a_radio_beacon_in_local_ned() -> None:
    # its type was 0, which MAVLink calls a light beacon
    from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: PLC0415

    pose = true_dock_pose(DOCK, DockTruthConfig(), 0.0)
    r = Beacon(BeaconConfig(), np.random.default_rng(0)).report(1.0, pose, (90.0, 50.0, 10.0))
    msg = r.encode(mavlink.MAVLink(None, srcSystem=1, srcComponent=1))
    assert msg.type == mavlink.LANDING_TARGET_TYPE_RADIO_BEACON
    assert msg.frame == mavlink.MAV_FRAME_LOCAL_NED and msg.position_valid == 1
