"""Closed-loop checks of the inner loops through the facade, in simulated time."""

from __future__ import annotations

import math

import pytest

from sitl_sim.control import GuidedTarget, sqrt_controller
from sitl_sim.ocean import Ocean, OceanParams
from sitl_sim.physics import VehicleSim
from sitl_sim.vehicle_params import VehicleParams, load_vehicle_params


@pytest.fixture(scope="module")
def params() -> VehicleParams:
    return load_vehicle_params()


def test_sqrt_controller_is_linear_near_zero_and_continuous() -> None:
    assert sqrt_controller(0.1, 0.5, 0.08) == pytest.approx(0.05)
    edge = 0.08 / 0.25
    assert sqrt_controller(edge - 1e-9, 0.5, 0.08) == pytest.approx(
        sqrt_controller(edge + 1e-9, 0.5, 0.08))
    assert sqrt_controller(-30.0, 0.5, 0.08) == pytest.approx(-math.sqrt(0.16 * (30 - 0.16)))


@pytest.mark.parametrize("current", [(0.0, 0.0), (0.3, math.pi)], ids=["still", "head-current"])
def test_reaches_a_point_30_m_away_and_holds_it(params: VehicleParams,
                                                current: tuple[float, float]) -> None:
    sim = VehicleSim(params, Ocean(OceanParams.constant(*current)), (0.0, 0.0, 10.0), 0.0)
    goal = (30.0, 0.0, 12.0)
    target = GuidedTarget(position_ned_m=goal)
    reached = None
    worst = 0.0
    for _ in range(round(150.0 / sim.dt_s)):
        s = sim.step(target, armed=True)
        err = math.dist(s.position_ned_m, goal)
        if reached is None and err < 1.0:
            reached = s.time_s
        if reached is not None:
            worst = max(worst, err)
    assert reached is not None and reached < 60.0, f"want reached within 60 s, got {reached}"
    assert worst < 1.0, f"want held within 1 m once reached, got {worst:.2f} m"
    assert abs(s.velocity_body_mps[0]) < 0.05 + current[0]


def _arc_tracking_rms(params: VehicleParams, radius_m: float, speed_mps: float,
                      current_mps: float) -> tuple[float, float]:
    """Clockwise circle arc (3/4 turn) at a constant ground speed with a slow descent, a
    current towards east; setpoints at 10 Hz (position + velocity + yaw along the velocity
    through the water). Returns (RMS, max) of the 3-D position error after 10 s."""
    ocean = Ocean(OceanParams.constant(current_mps, math.pi / 2))

    def ref(t: float) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
        a = speed_mps * t / radius_m
        pos = (radius_m * math.sin(a), radius_m * (1.0 - math.cos(a)), 10.0 + 0.05 * t)
        vel = (speed_mps * math.cos(a), speed_mps * math.sin(a), 0.05)
        return pos, vel, math.atan2(vel[1] - current_mps, vel[0])

    p0, v0, yaw0 = ref(0.0)
    sim = VehicleSim(params, ocean, p0, yaw0, speed_mps=math.hypot(v0[0], v0[1] - current_mps))
    target = None
    sq, worst, n = 0.0, 0.0, 0
    steps = round(1.5 * math.pi * radius_m / speed_mps / sim.dt_s)
    for k in range(steps):
        if k % 10 == 0:
            p, v, yaw = ref(k * sim.dt_s)
            target = GuidedTarget(position_ned_m=p, velocity_ned_mps=v, yaw_rad=yaw)
        s = sim.step(target, armed=True)
        if s.time_s > 10.0:
            e = math.dist(ref(s.time_s)[0], s.position_ned_m)
            sq, worst, n = sq + e * e, max(worst, e), n + 1
    return math.sqrt(sq / n), worst


@pytest.mark.parametrize(("radius_m", "speed_mps", "current_mps", "rms_max"), [
    (9.0, 1.5, 0.35, 1.0),    # 9.5 deg/s over ground; got RMS 0.34 m
    (15.0, 1.5, 0.35, 0.5),   # 5.7 deg/s; got 0.15 m
    (20.0, 1.0, 0.5, 1.0),    # water speed from 0.5 to 1.5 m/s; got 0.28 m
])
def test_tracks_a_curved_path_in_a_cross_current(params: VehicleParams, radius_m: float,
                                                 speed_mps: float, current_mps: float,
                                                 rms_max: float) -> None:
    rms, worst = _arc_tracking_rms(params, radius_m, speed_mps, current_mps)
    assert rms < rms_max, f"want RMS < {rms_max} m, got {rms:.2f} m (max {worst:.2f} m)"


def test_velocity_only_target_sets_the_ground_velocity(params: VehicleParams) -> None:
    sim = VehicleSim(params, Ocean(OceanParams.constant(0.3, 0.0)), (0.0, 0.0, 10.0), 0.0,
                     speed_mps=1.0)
    want = (0.0, 1.2, 0.1)
    for _ in range(round(60.0 / sim.dt_s)):
        s = sim.step(GuidedTarget(velocity_ned_mps=want), armed=True)
    assert math.dist(s.velocity_ned_mps, want) < 0.05, f"want {want}, got {s.velocity_ned_mps}"
    # a torpedo crabs into the current: its nose points along the velocity through the water
    assert math.degrees(s.yaw_rad) == pytest.approx(math.degrees(math.atan2(1.2, -0.3)), abs=3)


def test_position_only_target_without_yaw_steers_the_course_to_it(
        params: VehicleParams) -> None:
    sim = VehicleSim(params, Ocean(OceanParams()), (0.0, 0.0, 10.0), 0.0, speed_mps=1.0)
    for _ in range(round(30.0 / sim.dt_s)):
        s = sim.step(GuidedTarget(position_ned_m=(-40.0, 60.0, 10.0)), armed=True)
    course = math.atan2(60.0 - s.position_ned_m[1], -40.0 - s.position_ned_m[0])
    assert abs(math.remainder(s.yaw_rad - course, 2 * math.pi)) < math.radians(5.0)
    assert s.velocity_body_mps[0] > 1.2


def test_depth_change_at_speed_keeps_pitch_within_limit(params: VehicleParams) -> None:
    sim = VehicleSim(params, Ocean(OceanParams()), (0.0, 0.0, 5.0), 0.0, speed_mps=1.5)
    pitch_max = 0.0
    for k in range(round(80.0 / sim.dt_s)):
        t = k * sim.dt_s
        s = sim.step(GuidedTarget(position_ned_m=(1.5 * t + 5.0, 0.0, 25.0),
                                  velocity_ned_mps=(1.5, 0.0, 0.0), yaw_rad=0.0), armed=True)
        pitch_max = max(pitch_max, abs(s.pitch_rad))
    assert s.position_ned_m[2] == pytest.approx(25.0, abs=0.5)
    assert pitch_max <= params.control.pitch_max_rad + math.radians(3.0)
