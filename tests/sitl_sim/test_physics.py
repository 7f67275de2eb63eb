"""Physics checks of the REMUS 100 model, in simulated time (no wall-clock assertions)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sitl_sim.actuators import Actuators
from sitl_sim.control import GuidedTarget, Hold, InnerLoops
from sitl_sim.dynamics import make_stepper, steady_speed_mps
from sitl_sim.ocean import Ocean, OceanParams
from sitl_sim.physics import TruthState, VehicleSim
from sitl_sim.vehicle_params import VehicleParams, load_vehicle_params

TRIM_THRUST_N = 3.86


@pytest.fixture(scope="module")
def params() -> VehicleParams:
    return load_vehicle_params()


def _fixed_thrust_run(params: VehicleParams, seconds: float, rudder_rad: float | None,
                      rudder_from_s: float = 0.0) -> list[float]:
    """Propeller at the trim thrust; stern planes and vertical thruster hold depth and pitch
    (the model is open-loop unstable in pitch); the rudder fixed from ``rudder_from_s`` on,
    the lateral thruster off. Returns the final 12-float state."""
    dt = params.step_s
    loops, act, step = InnerLoops(params, dt), Actuators(params, dt), make_stepper(params)
    x = [0.0] * 12
    x[2], x[6] = 10.0, 1.0
    act.set_thrust(TRIM_THRUST_N)
    for k in range(round(seconds / dt)):
        target = GuidedTarget(velocity_ned_mps=(math.cos(x[5]), math.sin(x[5]), 0.0))
        cmd = dataclasses.replace(loops.update(target, x, 0.0, 0.0), thrust_n=TRIM_THRUST_N,
                                  lateral_n=0.0)
        if rudder_rad is not None and k * dt >= rudder_from_s:
            cmd = dataclasses.replace(cmd, rudder_rad=rudder_rad)
        act.update(cmd)
        step(x, act.thrust_n, act.rudder_rad, act.stern_plane_rad, act.lateral_n,
             act.vertical_n, 0.0, 0.0, 0.0, dt)
    return x


def test_trim_thrust_gives_published_trim_speed(params: VehicleParams) -> None:
    assert steady_speed_mps(params, TRIM_THRUST_N) == pytest.approx(1.544, abs=0.005)
    x = _fixed_thrust_run(params, 80.0, rudder_rad=None)
    # got 1.544 m/s; published 1.54 m/s at 1500 rpm
    assert x[6] == pytest.approx(1.54, abs=0.03), f"want surge 1.54 m/s, got {x[6]:.3f}"
    assert abs(x[7]) < 0.01 and abs(x[8]) < 0.01


def test_four_degree_rudder_turns_at_published_rate(params: VehicleParams) -> None:
    x = _fixed_thrust_run(params, 120.0, rudder_rad=math.radians(4.0), rudder_from_s=20.0)
    rate = abs(math.degrees(x[11]))
    # got 9.3 deg/s at 1.37 m/s (the speed drops in the turn); published about 9 deg/s
    assert 7.5 <= rate <= 11.0, f"want about 9 deg/s, got {rate:.2f} deg/s"
    assert x[11] < 0.0, "a positive rudder (Prestero's sign) turns to port"


def test_the_rudder_turns_the_other_way_when_the_vehicle_backs(params: VehicleParams) -> None:
    # fin lift goes with the flow (u |u|): the same rudder, moving ahead and astern at the
    # same speed, gives opposite yaw accelerations of the same size
    step = make_stepper(params)
    rates = []
    for u in (1.0, -1.0):
        x = [0.0] * 12
        x[2], x[6] = 10.0, u
        step(x, 0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01)
        rates.append(x[11])
    assert rates[0] < 0.0 < rates[1]  # ahead: to port (Prestero's sign); astern: starboard
    # (to 1 %: within the step the sway the fin starts feeds back through the hull terms)
    assert rates[1] == pytest.approx(-rates[0], rel=0.01)


def test_unpowered_vehicle_drifts_with_the_current(params: VehicleParams) -> None:
    current = OceanParams.constant(0.4, math.radians(60.0))
    sim = VehicleSim(params, Ocean(current), (0.0, 0.0, 20.0), yaw_rad=0.0, speed_mps=1.5)
    for _ in range(round(120.0 / sim.dt_s)):
        s = sim.step(None, armed=False)
    want = (0.4 * math.cos(math.radians(60.0)), 0.4 * math.sin(math.radians(60.0)))
    got = s.velocity_ned_mps
    assert math.hypot(got[0] - want[0], got[1] - want[1]) < 0.03, f"want {want}, got {got}"
    assert s.current_ned_mps[:2] == pytest.approx(want)
    assert s.propeller_thrust_n == pytest.approx(0.0, abs=1e-6)


def test_disarmed_at_rest_rises_at_the_buoyancy_terminal_speed(params: VehicleParams) -> None:
    sim = VehicleSim(params, Ocean(OceanParams()), (0.0, 0.0, 30.0), yaw_rad=1.0)
    for _ in range(round(60.0 / sim.dt_s)):
        s = sim.step(None, armed=False)
    h = params.hull
    terminal = math.sqrt((h.buoyancy_n - h.weight_n) / -params.coefficients.Z_ww)
    assert s.position_ned_m[2] < 30.0 - 2.0, "a positively buoyant vehicle rises"
    assert -s.velocity_ned_mps[2] == pytest.approx(terminal, rel=0.05)
    # the heave-pitch added-mass coupling (Z_qdot, M_wdot) tilts it a little
    assert math.hypot(s.position_ned_m[0], s.position_ned_m[1]) < 0.5


def test_surface_stops_the_rise(params: VehicleParams) -> None:
    sim = VehicleSim(params, Ocean(OceanParams()), (0.0, 0.0, 0.5), yaw_rad=0.0)
    for _ in range(round(30.0 / sim.dt_s)):
        s = sim.step(None, armed=False)
    assert s.position_ned_m[2] == 0.0


def _energy(params: VehicleParams, x: list[float]) -> float:
    """Kinetic energy through the water (rigid body + added mass) + the righting potential."""
    h, c = params.hull, params.coefficients
    m, zg = h.mass_kg, h.z_g_m
    M = np.array([
        [m - c.X_udot, 0, 0, 0, m * zg, 0],
        [0, m - c.Y_vdot, 0, -m * zg, 0, -c.Y_rdot],
        [0, 0, m - c.Z_wdot, 0, -c.Z_qdot, 0],
        [0, -m * zg, 0, h.I_xx - c.K_pdot, 0, 0],
        [m * zg, 0, -c.M_wdot, 0, h.I_yy - c.M_qdot, 0],
        [0, -c.N_vdot, 0, 0, 0, h.I_zz - c.N_rdot]])
    nu = np.asarray(x[6:12])
    righting = zg * h.weight_n * (1.0 - math.cos(x[3]) * math.cos(x[4]))
    return 0.5 * float(nu @ M @ nu) + righting


def test_an_hour_unpowered_stays_bounded_and_loses_energy(params: VehicleParams) -> None:
    """Neutral buoyancy, a violent start (1.5 m/s, 30 deg roll, 20 deg pitch, rates), no
    thrust, an hour at the configured step: finite, bounded, and the energy decays."""
    neutral = dataclasses.replace(
        params, hull=dataclasses.replace(params.hull, buoyancy_n=params.hull.weight_n))
    step = make_stepper(neutral)
    x = [0.0, 0.0, 50.0, math.radians(30), math.radians(20), 0.0, 1.5, 0.2, -0.1, 0.5, 0.2,
         0.3]
    e0 = _energy(neutral, x)
    dt = neutral.step_s
    worst = 0.0
    for k in range(round(3600.0 / dt)):
        step(x, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, dt)
        if k % 100 == 0:
            worst = max(worst, _energy(neutral, x))
    assert all(math.isfinite(v) for v in x)
    assert worst <= 1.05 * e0, f"energy grew: start {e0:.3f} J, max {worst:.3f} J"
    assert _energy(neutral, x) < 1e-3 * e0
    assert abs(x[3]) < 0.01 and abs(x[4]) < 0.01
    assert -math.pi <= x[5] < math.pi


def test_facade_state_and_time(params: VehicleParams) -> None:
    sim = VehicleSim(params, Ocean(OceanParams.constant(0.2, 0.0)), (1.0, 2.0, 3.0), 0.5,
                     pitch_rad=0.1, speed_mps=1.0, dt_s=0.02)
    s0 = sim.state
    assert isinstance(s0, TruthState)
    assert s0.time_s == 0.0 and s0.position_ned_m == (1.0, 2.0, 3.0)
    assert s0.yaw_rad == 0.5 and s0.pitch_rad == 0.1
    assert s0.propeller_thrust_n == pytest.approx(1.62)  # the thrust that holds 1 m/s
    assert s0.velocity_ned_mps[0] == pytest.approx(math.cos(0.1) * math.cos(0.5) + 0.2)
    for _ in range(50):
        s = sim.step(GuidedTarget(velocity_ned_mps=(1.0, 0.0, 0.0)), armed=True)
    assert sim.dt_s == 0.02 and s.time_s == pytest.approx(1.0) and sim.state is s


def test_disarmed_actuators_decay_to_zero(params: VehicleParams) -> None:
    sim = VehicleSim(params, Ocean(OceanParams()), (0.0, 0.0, 10.0), 0.0, speed_mps=1.5)
    for _ in range(200):
        sim.step(GuidedTarget(position_ned_m=(0.0, 50.0, 12.0)), armed=True)
    assert abs(sim.state.rudder_rad) > 0.01
    for _ in range(round(10.0 / sim.dt_s)):
        s = sim.step(GuidedTarget(position_ned_m=(0.0, 50.0, 12.0)), armed=False)
    for value in (s.propeller_thrust_n, s.rudder_rad, s.stern_plane_rad, s.lateral_thrust_n,
                  s.vertical_thrust_n):
        assert abs(value) < 1e-3


def test_hold_latches_a_stopping_point_and_holds_it(params: VehicleParams) -> None:
    sim = VehicleSim(params, Ocean(OceanParams()), (0.0, 0.0, 10.0), 0.3, speed_mps=1.5)
    ahead = sim.hold_target()
    assert ahead.position_ned_m is not None and ahead.velocity_ned_mps is None
    assert ahead.yaw_rad == 0.3 and ahead.position_ned_m[2] == 10.0
    assert math.hypot(*ahead.position_ned_m[:2]) > 5.0  # the stopping point lies ahead
    sim.step(None, armed=True)
    hold = sim.hold_target()
    worst = 0.0
    for _ in range(round(120.0 / sim.dt_s)):
        s = sim.step(None, armed=True)
        if s.time_s > 60.0:
            worst = max(worst, math.dist(s.position_ned_m, hold.position_ned_m))
    assert sim.hold_target() == hold
    assert worst < 1.0, f"want within 1 m of the hold point, got {worst:.2f} m"
    assert abs(math.remainder(s.yaw_rad - 0.3, 2 * math.pi)) < math.radians(10.0)


def test_an_armed_vehicle_without_a_pilot_gives_no_thrust(params: VehicleParams) -> None:
    # MANUAL and STABILIZE: nothing holds the depth or the position; as disarmed, the
    # vehicle coasts to a stop and rises
    sim = VehicleSim(params, Ocean(OceanParams()), (0.0, 0.0, 20.0), 0.0, speed_mps=1.5)
    for _ in range(round(60.0 / sim.dt_s)):
        s = sim.step(None, armed=True, hold=Hold.NONE)
    for value in (s.propeller_thrust_n, s.lateral_thrust_n, s.vertical_thrust_n):
        assert value == pytest.approx(0.0, abs=1e-6)  # spun down
    assert s.position_ned_m[2] < 20.0 - 1.0, "a positively buoyant vehicle rises"
    assert s.position_ned_m[0] > 5.0 and s.velocity_body_mps[0] < 0.5  # coasted, slowed


def test_a_depth_hold_keeps_depth_and_heading_and_drifts_with_the_current(
        params: VehicleParams) -> None:
    # ALT_HOLD: the depth and heading of the moment the hold began, no water speed kept:
    # in a 0.3 m/s current across the heading the vehicle goes with the water, where a
    # position hold stays within a metre of its point
    current = OceanParams.constant(0.3, math.radians(90.0))
    sim = VehicleSim(params, Ocean(current), (0.0, 0.0, 20.0), 0.0, speed_mps=1.0)
    deepest = shallowest = 20.0
    for _ in range(round(120.0 / sim.dt_s)):
        s = sim.step(None, armed=True, hold=Hold.DEPTH)
        if s.time_s > 30.0:
            deepest = max(deepest, s.position_ned_m[2])
            shallowest = min(shallowest, s.position_ned_m[2])
    assert deepest - 20.0 < 0.3 and 20.0 - shallowest < 0.3, (shallowest, deepest)
    assert s.velocity_ned_mps[1] == pytest.approx(0.3, abs=0.05)
    assert math.hypot(*s.velocity_body_mps[:2]) < 0.1  # no speed through the water
    assert abs(math.remainder(s.yaw_rad, 2 * math.pi)) < math.radians(10.0)
    held = VehicleSim(params, Ocean(current), (0.0, 0.0, 20.0), 0.0, speed_mps=1.0)
    point = held.hold_target().position_ned_m
    for _ in range(round(120.0 / held.dt_s)):
        h = held.step(None, armed=True)
    assert point is not None and s.position_ned_m[1] - h.position_ned_m[1] > 20.0


@pytest.mark.parametrize("bad", [{"position_ned_m": (0.0, math.nan, 1.0)},
                                 {"yaw_rad": math.inf}, {"dt_s": 0.5}])
def test_facade_rejects_bad_input(params: VehicleParams, bad: dict[str, object]) -> None:
    kwargs: dict[str, object] = {"position_ned_m": (0.0, 0.0, 1.0), "yaw_rad": 0.0}
    kwargs.update(bad)
    with pytest.raises(ValueError, match="VehicleSim"):
        VehicleSim(params, Ocean(OceanParams()), **kwargs)  # type: ignore[arg-type]
