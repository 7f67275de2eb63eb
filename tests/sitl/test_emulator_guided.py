"""GUIDED setpoints move the emulated vehicle like ArduSub's rules say (real physics)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from tests.sitl.emulator_harness import Client, client, emulator, scenario_text

pytestmark = pytest.mark.sitl

POS_VEL_YAW = 2496
VEL_ONLY = 3527
SPEEDUP = "25"


def local(msgs: list) -> list:
    return [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"]


def guided_armed(c: Client, mode: int = 4) -> None:
    assert c.command(176, 1, mode).result == 0
    assert c.command(400, 1).result == 0
    c.autopilot_heartbeat(lambda m: m.custom_mode == mode and m.base_mode & 128,
                          want=f"mode {mode} and armed", vehicle_s=3.0)


class Streamer:
    """Sends a setpoint every 0.1 s of vehicle time from ``make(t_since_start)``."""

    def __init__(self, c: Client, make) -> None:
        self.c, self.make = c, make
        self.t0 = c.vehicle_s
        self.next_s = c.vehicle_s

    def __call__(self) -> None:
        if self.c.vehicle_s >= self.next_s:
            self.next_s = self.c.vehicle_s + 0.1
            mask, pos, vel, yaw = self.make(self.c.vehicle_s - self.t0)
            self.c.mav.set_position_target_local_ned_send(
                int(self.c.vehicle_s * 1000), 1, 1, 1, mask, *pos, *vel, 0, 0, 0, yaw, 0)


def trapezoid(t: float, length_m: float = 30.0, v_max: float = 1.0, a: float = 0.1
              ) -> tuple[float, float]:
    """Distance and speed along a straight line: accelerate, cruise, decelerate, stop."""
    ta = v_max / a
    da = 0.5 * a * ta * ta
    tc = (length_m - 2.0 * da) / v_max
    if t < ta:
        return 0.5 * a * t * t, a * t
    if t < ta + tc:
        return da + v_max * (t - ta), v_max
    td = t - ta - tc
    if td < ta:
        return da + v_max * tc + v_max * td - 0.5 * a * td * td, v_max - a * td
    return length_m, 0.0


def test_reaches_a_point_30_m_away_within_1_m_and_holds_it(tmp_path: Path) -> None:
    bearing = math.radians(20.0)
    goal = (30.0 * math.cos(bearing), 30.0 * math.sin(bearing), 10.0)

    def setpoint(t: float):
        s, v = trapezoid(t)
        pos = (s * math.cos(bearing), s * math.sin(bearing), 10.0)
        vel = (v * math.cos(bearing), v * math.sin(bearing), 0.0)
        return POS_VEL_YAW, pos, vel, bearing

    with emulator(tmp_path, scenario_text(), speedup=float(SPEEDUP)) as (_p, ports), \
            client(ports[0]) as c:
        guided_armed(c)
        stream = Streamer(c, setpoint)

        def dist(m) -> float:
            return math.dist((m.x, m.y, m.z), goal)

        c.run_for(40.0, each=stream)  # the trajectory: 10 s accelerating, 20 s, 10 s braking
        c.wait("LOCAL_POSITION_NED within 0.5 m of the goal after the trajectory",
               lambda m: m.get_type() == "LOCAL_POSITION_NED" and dist(m) < 0.5,
               vehicle_s=20.0, each=stream)
        held = local(c.run_for(15.0, each=stream))
        worst = max(dist(m) for m in held)
        assert len(held) > 50
        assert worst < 1.0, f"want the goal held within 1 m for 15 s, got up to {worst:.2f} m"


def test_setpoints_outside_guided_are_ignored(tmp_path: Path) -> None:
    with emulator(tmp_path, scenario_text(), speedup=float(SPEEDUP)) as (_p, ports), \
            client(ports[0]) as c:
        guided_armed(c, mode=2)  # ALT_HOLD
        stream = Streamer(c, lambda _t: (POS_VEL_YAW, (30.0, 0.0, 10.0), (1.0, 0.0, 0.0), 0.0))
        msgs = local(c.run_for(15.0, each=stream))
        moved = max(math.dist((m.x, m.y, m.z), (0.0, 0.0, 10.0)) for m in msgs)
        assert moved < 1.0, f"want the vehicle to stay put in ALT_HOLD, moved {moved:.2f} m"


def test_velocity_only_target_stops_3_s_after_the_last_update(tmp_path: Path) -> None:
    with emulator(tmp_path, scenario_text(), speedup=float(SPEEDUP)) as (_p, ports), \
            client(ports[0]) as c:
        guided_armed(c)
        stream = Streamer(c, lambda _t: (VEL_ONLY, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.0))
        moving = local(c.run_for(20.0, each=stream))
        assert moving[-1].vx > 0.7, f"want ~1 m/s north while streaming, got {moving[-1].vx}"
        coast = local(c.run_for(2.0))  # no more updates: still the old target for 3 s
        assert min(m.vx for m in coast) > 0.6, "want the velocity kept until the timeout"
        c.run_for(12.0)
        stopped = local(c.run_for(3.0))
        speed = max(math.hypot(m.vx, m.vy) for m in stopped)
        assert speed < 0.15, f"want the vehicle stopped after the 3 s timeout, got {speed:.2f}"
