"""The pure guidance state machine: every state change with its reason, streaming rules,
pause, link loss, abort and retries, infeasible scenarios, the vehicle clock."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
import pytest

from companion.config import parse_scenario
from companion.guidance import Guidance
from companion.guidance_checks import zone_crossed
from companion.guidance_clock import clock_at, clock_on_telemetry, run_time_s
from companion.guidance_reference import sample
from companion.guidance_types import (
    Action,
    Arm,
    DockEstimate,
    DockSeen,
    GuidanceConfig,
    GuidanceInput,
    GuidanceState,
    LogEvent,
    Memory,
    PlanDone,
    RequestPlan,
    SendSetpoint,
    SetMode,
    StateChanged,
    StatusSeen,
    Telemetry,
    VehicleClock,
)
from companion.planner import PlanResult, PlanStatus, Trajectory
from companion.telemetry import VehicleState

S = GuidanceState
SCENARIO = {
    "name": "unit",
    "vehicle": {"length": 1.6, "diameter": 0.19, "surge_min": 0.5, "surge_max": 2.0,
                "sway_max": 0.3, "heave_max": 0.5, "pitch_max_deg": 20.0,
                "yaw_rate_max_deg": 10.0, "accel_max": 0.25, "depth_min": 1.0,
                "depth_max": 100.0},
    "start": {"position": [0.0, 0.0, 10.0], "yaw_deg": 0.0, "speed": 1.0},
    "dock": {"position": [100.0, 0.0, 10.0], "yaw_deg": 0.0, "length": 1.2,
             "mouth_radius": 0.6, "throat_radius": 0.15, "entrance_angle_deg": 40.0,
             "approach_speed": 1.0, "approach_length": 15.0},
}


def straight_plan(start_n: float, end_n: float = 100.0, speed: float = 1.0,
                  ok: bool = True) -> PlanResult:
    """A straight plan north at ``speed`` (what a feasible planner answer looks like)."""
    n = 200
    dur = (end_n - start_n) / speed
    t = np.linspace(0.0, dur, n)
    pos = np.column_stack([start_n + speed * t, np.zeros(n), np.full(n, 10.0)])
    vel = np.tile([speed, 0.0, 0.0], (n, 1))
    z = np.zeros(n)
    traj = Trajectory(t, pos, vel, np.zeros((n, 3)), z, z, z, vel.copy())
    if not ok:
        return PlanResult(PlanStatus.INFEASIBLE, "test", None, {"no_fly": 1.0}, math.inf, 1, 1,
                          0.1, message="violated: no_fly")
    return PlanResult(PlanStatus.FEASIBLE, "test", traj, {}, 1.0, 1, 1, 0.1)


@dataclass
class Rig:
    """Feeds the guidance like the daemon does: telemetry at 20 Hz of vehicle time."""

    guidance: Guidance
    memory: Memory = field(default_factory=Memory)
    t: float = 10.0
    wall: float = 100.0
    speedup: float = 1.0
    north: float = 0.0
    east: float = 0.0
    mode: int = 19
    armed: bool = False
    velocity: tuple[float, float, float] = (1.0, 0.0, 0.0)
    yaw: float = 0.0
    yaw_rate: float = 0.0
    log: list[Action] = field(default_factory=list)
    # (time, north) of the last position sample when positions stop and attitudes go on
    position_frozen: tuple[float, float] | None = None

    def state(self) -> VehicleState:
        pos_t, north = self.position_frozen or (self.t, self.north)
        return VehicleState(self.t, pos_t, self.t, (north, self.east, 10.0), self.velocity,
                            0.0, 0.0, self.yaw, self.yaw_rate, self.mode,
                            "GUIDED" if self.mode == 4
                            else f"MODE_{self.mode}", self.armed)

    def step(self, *inputs: GuidanceInput, telemetry: bool = True) -> list[Action]:
        items = [Telemetry(self.state()), *inputs] if telemetry else list(inputs)
        self.memory, actions = self.guidance.step(self.memory, self.wall, items)
        self.log.extend(actions)
        return actions

    def advance(self, vehicle_s: float, *, telemetry: bool = True, move: bool = True
                ) -> list[Action]:
        out: list[Action] = []
        for _ in range(round(vehicle_s / 0.05)):
            self.t += 0.05
            self.wall += 0.05 / self.speedup
            if move:
                self.north += 0.05
            out += self.step(telemetry=telemetry)
        return out

    def request(self) -> RequestPlan:
        reqs = [a for a in self.log if isinstance(a, RequestPlan)]
        assert reqs, "want a plan request, got none"
        return reqs[-1]

    def answer(self, result: PlanResult) -> list[Action]:
        return self.step(PlanDone(self.request().request_id, result))


def changes(actions: list[Action]) -> list[tuple[S, str]]:
    return [(a.state, a.reason) for a in actions if isinstance(a, StateChanged)]


def setpoints(actions: list[Action]) -> list[SendSetpoint]:
    return [a for a in actions if isinstance(a, SendSetpoint)]


def make(auto_start: bool = True, no_fly: tuple[dict, ...] = (), **kw: object) -> Rig:
    sc = parse_scenario({**SCENARIO, "no_fly": list(no_fly)})
    cfg = replace(GuidanceConfig.from_scenario(sc, auto_start=auto_start), **kw)
    return Rig(Guidance(cfg))


FAR = 50.0  # a preflight plan that starts away from the vehicle: it is not joined


def planning_rig(**kw: object) -> Rig:
    """Preflight done, the vehicle in GUIDED and armed: planning its first plan, the coast
    line streaming."""
    rig = make(**kw)
    rig.step()
    rig.answer(straight_plan(FAR))
    rig.mode, rig.armed = 4, True
    rig.step()
    return rig


def tracking_rig(speedup: float = 1.0, no_fly: tuple[dict, ...] = (), **kw: object) -> Rig:
    rig = make(no_fly=no_fly, **kw)
    rig.speedup = speedup
    rig.step()
    rig.answer(straight_plan(FAR))
    rig.mode, rig.armed = 4, True
    rig.step()
    req = rig.request()
    rig.advance(req.t_start_s - rig.t)  # the planner takes the latency planned for
    rig.answer(straight_plan(req.problem.start.position_ned_m[0]))
    assert rig.memory.state == S.TRACKING, changes(rig.log)
    return rig


def test_first_telemetry_leaves_waiting_link_and_asks_for_a_preflight_plan() -> None:
    rig = make()
    acts = rig.step()
    assert changes(acts) == [(S.WAITING_GUIDED, "telemetry received (mode MODE_19, disarmed)")]
    req = [a for a in acts if isinstance(a, RequestPlan)]
    assert len(req) == 1 and req[0].trigger == "preflight"
    assert req[0].problem.dock.position_ned_m == (100.0, 0.0, 10.0)
    assert not setpoints(acts)


def test_infeasible_scenario_fails_with_the_reason_and_streams_nothing() -> None:
    rig = make()
    rig.step()
    acts = rig.answer(straight_plan(0.0, ok=False))
    assert changes(acts) == [(S.FAILED, "no feasible plan for this scenario: violated: no_fly")]
    assert rig.memory.exit_code == 3
    rig.mode, rig.armed = 4, True
    rig.advance(5.0)
    assert not setpoints(rig.log)
    assert rig.memory.state == S.FAILED


def test_auto_start_asks_for_guided_then_arms_then_plans_and_streams() -> None:
    rig = make()
    rig.step()
    acts = rig.answer(straight_plan(FAR))
    assert [a for a in acts if isinstance(a, SetMode)] == [SetMode(4)]
    rig.mode = 4
    acts = rig.advance(0.1)
    assert [a for a in acts if isinstance(a, Arm)] == [Arm()]
    assert not setpoints(rig.log), "nothing is streamed before GUIDED and armed"
    rig.armed = True
    acts = rig.step()
    assert changes(acts) == [(S.PLANNING, "vehicle in GUIDED and armed")]
    assert rig.request().trigger == "start"
    sps = setpoints(acts)
    assert len(sps) == 1 and sps[0].setpoint.type_mask == 2496
    assert sps[0].setpoint.velocity_ned_mps == pytest.approx((1.0, 0.0, 0.0))


def test_without_auto_start_it_waits_for_the_operator() -> None:
    rig = make(auto_start=False)
    rig.step()
    rig.answer(straight_plan(FAR))
    acts = rig.advance(10.0)
    assert not [a for a in acts if isinstance(a, SetMode | Arm)]
    assert rig.memory.state == S.WAITING_GUIDED
    rig.mode, rig.armed = 4, True
    assert changes(rig.step())[0][0] == S.PLANNING


def test_plan_ready_starts_tracking_at_a_fixed_rate_on_vehicle_time() -> None:
    rig = tracking_rig(retime_gain=0.0)
    assert changes(rig.log)[-1][1].startswith("plan ready (start)")
    req = rig.request()
    rig.log.clear()
    rig.advance(2.0)
    sps = [a.setpoint for a in setpoints(rig.log)]
    assert len(sps) == 20
    gaps = np.diff([s.t_boot_s for s in sps])
    assert gaps == pytest.approx(np.full(19, 0.1), abs=1e-6)
    want = req.t_start_s
    last = sps[-1]
    assert last.position_ned_m[0] == pytest.approx(req.problem.start.position_ned_m[0] + (
        last.t_boot_s - want), abs=1e-6)


def test_setpoints_continue_during_a_telemetry_gap_on_the_extrapolated_clock() -> None:
    rig = tracking_rig(speedup=20.0, link_timeout_s=2.0)
    rig.advance(6.0)  # learn the rate
    rig.log.clear()
    rig.advance(1.0, telemetry=False)
    assert len(setpoints(rig.log)) == 10
    assert rig.memory.state == S.TRACKING


def test_operator_leaving_guided_pauses_at_once_and_replans_on_return() -> None:
    rig = tracking_rig()
    rig.advance(1.0)
    rig.mode = 2  # ALT_HOLD
    acts = rig.step()
    assert changes(acts) == [(S.PAUSED, "operator took over (mode MODE_2): stop streaming")]
    assert not setpoints(acts)
    acts = rig.advance(5.0)
    assert not setpoints(acts)
    rig.mode = 4
    acts = rig.step()
    assert changes(acts) == [(S.TRACKING, "GUIDED and armed again, on the last plan (0.0 m off, "
                                          "6.0 s in): tracking it")]
    assert rig.request().trigger == "mode return"
    assert setpoints(acts)


def test_off_the_old_plan_after_a_pause_it_plans_from_the_coast_line() -> None:
    rig = tracking_rig()
    rig.mode = 2
    rig.step()
    rig.east = 5.0
    rig.mode = 4
    acts = rig.step()
    assert changes(acts) == [(S.PLANNING, "GUIDED and armed again: replan")]
    assert rig.request().trigger == "mode return"


def test_disarming_pauses_too() -> None:
    rig = tracking_rig()
    rig.armed = False
    assert changes(rig.step()) == [(S.PAUSED, "operator took over (disarmed): stop streaming")]


def test_stale_telemetry_is_link_loss_then_replan_when_it_returns() -> None:
    rig = tracking_rig(link_timeout_s=1.0)
    rig.advance(1.0)
    rig.log.clear()
    rig.advance(2.0, telemetry=False)
    got = changes(rig.log)
    assert got[0][0] == S.LINK_LOST and "no telemetry for 1.0" in got[0][1], got
    lost_at = next(i for i, a in enumerate(rig.log) if isinstance(a, StateChanged))
    assert not setpoints(rig.log[lost_at:]), "nothing streamed once the link is lost"
    acts = rig.step()
    assert changes(acts)[0][1].startswith("telemetry back in GUIDED, on the last plan")
    assert rig.request().trigger == "link return"


def test_a_position_that_stops_while_the_attitude_comes_is_link_loss() -> None:
    # each ATTITUDE made a new snapshot holding the last position: with LOCAL_POSITION_NED
    # stopped (an EKF that lost its position) the companion streamed on against it
    rig = tracking_rig(link_timeout_s=1.0)
    rig.advance(1.0)
    rig.log.clear()
    rig.position_frozen = (rig.t, rig.north)
    rig.advance(3.0)  # attitudes only, the vehicle moving on
    got = changes(rig.log)
    assert [c[0] for c in got] == [S.LINK_LOST], got
    assert got[0][1].startswith("no position for 1.0 s of vehicle time (the attitude still "
                                "comes)"), got
    lost_at = next(i for i, a in enumerate(rig.log) if isinstance(a, StateChanged))
    assert not setpoints(rig.log[lost_at:]), "nothing streamed against a frozen position"
    rig.position_frozen = None
    acts = rig.step()
    assert changes(acts)[0][1].startswith("telemetry back in GUIDED"), changes(acts)
    assert rig.request().trigger == "link return"


def test_a_position_loss_never_takes_the_clock_back_on_the_attitudes() -> None:
    # the clock's resync after a silence ran on every attitude sample through a position's
    # loss: each one a little behind the estimate took the clock back and said "the
    # vehicle's clock stood still" (25 times in 10 s at 20x with 0-5 ms of arrival jitter)
    rig = tracking_rig(speedup=20.0, link_timeout_s=1.0)
    rig.advance(1.0)
    rig.position_frozen = (rig.t, rig.north)
    rng = np.random.default_rng(1)
    for _ in range(200):  # 10 s of attitudes, late by up to 5 ms of wall time, and a step
        rig.t += 0.05     # of the loop between them
        rig.wall += 0.05 / rig.speedup + float(rng.uniform(0.0, 0.005))
        rig.step()
        rig.wall += 0.001
        rig.step(telemetry=False)
    assert rig.memory.state == S.LINK_LOST
    went_back = [a.message for a in rig.log if isinstance(a, LogEvent)
                 and "taken back" in a.message]
    assert not went_back, went_back[:3]


def test_a_paused_vehicle_clock_is_one_link_loss_and_one_replan() -> None:
    # at 10x the emulator is paused for 4 s of wall time: no telemetry, and its clock
    # stands still; the estimate runs 40 s of vehicle time ahead meanwhile. Resumed, its
    # samples are 40 s behind that estimate: the clock must come back to them, or every
    # sample would look 40 s old and the link be lost again at each one
    rig = tracking_rig(speedup=10.0)
    rig.advance(10.0)  # 1 s of wall time: the clock has learnt the rate
    assert rig.memory.clock.rate == pytest.approx(10.0, rel=0.01)
    rig.log.clear()
    for _ in range(400):  # 4 s of wall time, vehicle time standing still
        rig.wall += 0.01
        rig.step(telemetry=False)
    assert [c[0] for c in changes(rig.log)] == [S.LINK_LOST]
    paused_at = rig.t
    rig.advance(0.5)
    rig.answer(straight_plan(rig.north))
    rig.advance(2.0)
    got = changes(rig.log)
    # back on the last plan at once, its replan asked for once
    assert [c[0] for c in got] == [S.LINK_LOST, S.TRACKING], got
    assert "telemetry back in GUIDED, on the last plan (0.0 m off" in got[1][1]
    requests = [a for a in rig.log if isinstance(a, RequestPlan)]
    assert [r.trigger for r in requests] == ["link return"]
    # the replan starts a planning lead after the vehicle's time, not 40 s on
    assert paused_at < requests[0].t_start_s < paused_at + 5.0, requests[0].t_start_s
    assert rig.memory.clock.now_t_boot_s == pytest.approx(rig.t, abs=0.2)
    assert rig.memory.clock.rate == pytest.approx(10.0, rel=0.05)  # the stall is no rate
    sent = [sp.setpoint.t_boot_s for sp in setpoints(rig.log)]
    assert len(sent) >= 19 and sent[-1] == pytest.approx(rig.t, abs=0.2)  # 10 Hz again
    assert any("clock stood still" in a.message for a in rig.log if isinstance(a, LogEvent))


@pytest.mark.parametrize(("speedup", "pause_wall_s", "timeout_s"), [
    (20.0, 0.15, 2.0),  # just past the link timeout's 0.1 s of wall time
    (1.0, 4.0, 0.5),    # a short link timeout in real time
])
def test_a_pause_of_any_length_past_the_link_timeout_is_one_link_loss(
        speedup: float, pause_wall_s: float, timeout_s: float) -> None:
    rig = tracking_rig(speedup=speedup, link_timeout_s=timeout_s)
    rig.advance(20.0 if speedup > 1.0 else 2.0)  # a second or more of wall time
    rig.log.clear()
    for _ in range(round(pause_wall_s / 0.005)):  # vehicle time standing still
        rig.wall += 0.005
        rig.step(telemetry=False)
    rig.advance(1.0)
    got = changes(rig.log)
    assert [c[0] for c in got] == [S.LINK_LOST, S.TRACKING], got
    assert [a.trigger for a in rig.log if isinstance(a, RequestPlan)] == ["link return"]


def test_no_plan_times_out_on_vehicle_time_nobody_saw_pass() -> None:
    # at 20x the preflight plan is out when the emulator pauses for 3 s of wall time (60 s
    # of vehicle time at the learnt rate, the plan timeout): the estimate stops a little
    # past the link timeout, so the plan is not declared lost on time that never passed
    rig = make()
    rig.speedup = 20.0
    rig.step()
    assert rig.request().trigger == "preflight"
    rig.advance(20.0)  # 1 s of wall time, the plan still out
    for _ in range(300):
        rig.wall += 0.01
        rig.step(telemetry=False)
    assert rig.memory.state == S.LINK_LOST, changes(rig.log)
    assert rig.memory.clock.now_t_boot_s - rig.t == pytest.approx(2.5)  # timeout + 0.5 s
    rig.advance(0.5)
    assert rig.memory.exit_code is None, changes(rig.log)
    rig.answer(straight_plan(FAR))
    assert rig.memory.preflight_ok


def test_samples_late_in_a_burst_are_a_delay_not_a_stalled_clock() -> None:
    # at 20x the companion's loop is held up for 60 ms: the samples queued meanwhile come
    # in one burst, the first 1.2 s of vehicle time behind the estimate; the clock keeps
    # going forward (only a silence of wall time between samples is a stall)
    c = VehicleClock()
    wall, t = 0.0, 0.0
    for _ in range(400):  # 2 s of wall time at 20x, a sample every 5 ms
        wall += 0.005
        t += 0.1
        c = clock_at(clock_on_telemetry(c, t, wall), wall)
    late_wall = wall + 0.06
    c = clock_at(c, late_wall)
    before = c.now_t_boot_s
    for _k in range(12):  # the 12 samples sent during the hold-up, read at once
        t += 0.1
        c = clock_on_telemetry(c, t, late_wall)
        assert c.now_t_boot_s >= before
    assert c.now_t_boot_s == pytest.approx(t, abs=0.25)


def test_large_tracking_error_aborts_then_retries_then_gives_up() -> None:
    rig = tracking_rig(max_retries=1, abort_error_m=8.0, replan_error_m=3.0)
    rig.east = 9.0
    acts = rig.step()
    got = changes(acts)
    assert got[0][0] == S.ABORT and got[0][1].startswith("tracking error 9.0 m > 8 m")
    assert rig.memory.retries == 1
    sp = setpoints(rig.advance(0.1, move=False))[-1].setpoint
    assert sp.position_ned_m == pytest.approx((85.0, 0.0, 10.0))  # stand-off, 15 m out
    rig.north, rig.east = 84.0, 0.0
    acts = rig.step()
    assert changes(acts) == [(S.PLANNING, "at the stand-off point: retry 1 of 1: replan")]
    rig.east = 0.0
    rig.advance(rig.request().t_start_s - rig.t, move=False)  # the planner takes its time
    rig.answer(straight_plan(rig.north))
    assert rig.memory.state == S.TRACKING
    rig.east = 20.0
    acts = rig.step()
    got = changes(acts)
    assert got[-1][0] == S.FAILED and "gave up after 1 retries" in got[-1][1]
    assert rig.memory.exit_code == 4
    assert setpoints(acts)[-1].hold and setpoints(acts)[-1].setpoint.type_mask == 2552


def test_a_retry_from_across_the_axis_is_planned_on_a_loiter_circle_turning_away() -> None:
    # back at the stand-off point (85 m north, the dock at 100) coming in from the escape
    # point across the axis, heading west at 1.8 m/s: the retry's plan starts on a circle
    # at the cruise speed turning away from the dock (to port), the longest lead ahead,
    # and the vehicle flies the circle meanwhile; a plan
    # back so late that the vehicle has gone round half of it is asked for once more
    # from the circle, which the vehicle keeps flying
    rig = tracking_rig(max_retries=1, abort_error_m=3.0, replan_error_m=2.0)
    rig.east = 9.0
    rig.step()
    rig.north, rig.east, rig.yaw, rig.velocity = 85.0, 1.0, -math.pi / 2, (0.0, -1.8, 0.0)
    assert changes(rig.step())[0][1] == "at the stand-off point: retry 1 of 1: replan"
    ref = rig.memory.reference
    assert ref is not None and ref.kind == "line" and ref.turn_rate_rad_s < 0.0
    req = rig.request()
    start = req.problem.start
    lead = req.t_start_s - rig.t
    assert lead == pytest.approx(rig.guidance.config.plan_lead_max_s)  # on the circle
    rate = 0.8 * rig.guidance.config.problem.limits.yaw_rate_max_rad_s
    assert start.yaw_rad == pytest.approx(-math.pi / 2 - rate * lead)
    cruise = rig.guidance.config.cruise_speed_mps
    assert math.dist(start.position_ned_m, (85.0, 1.0, 10.0)) <= 2.0 * cruise / rate
    assert start.position_ned_m[0] < 85.0  # turning away from the dock
    half = math.pi / rate
    rig.advance(half, move=False)
    far = sample(ref, rig.t).position_ned_m
    assert far[0] == pytest.approx(85.0 - 2.0 * cruise / rate, abs=0.01)  # the far side
    rig.north, rig.east = far[0], far[1]
    rig.answer(straight_plan(start.position_ned_m[0]))
    assert rig.memory.state == S.PLANNING and rig.request().trigger == "retry 1 (again)"
    again = rig.memory.reference
    assert again is not None and again.kind == "line" and again.turn_s == ref.turn_s


@pytest.mark.parametrize(("north_m", "current_mps", "zone", "want"), [
    (85.0, 0.0, False, "away"), (85.0, 0.15, False, "away"), (85.0, 0.6, False, "coast"),
    (70.0, 0.0, True, "toward"), (85.0, 0.0, True, "coast")])
def test_the_loiter_circle_keeps_back_from_the_dock_and_out_of_the_zones(
        north_m: float, current_mps: float, zone: bool, want: str) -> None:
    # back at the stand-off point (85 m north, the dock at 100) or past it, heading west
    # with the dock to starboard: in still water the circle turns away (to port); a
    # current setting north towards the dock carries it that way, and one that would come
    # nearer the mouth plane than half the stand-off distance is not flown; nor one
    # through a zone (here one on the circle to port): the other way round if that keeps
    # back, else the coast line
    from companion.guidance_planning import LOITER_DOCK_SHARE, retry_line  # noqa: PLC0415

    radius = 1.0 / (0.8 * math.radians(10.0))  # the circle at cruise speed, 7.2 m
    zones = [{"center": [north_m - radius, 1.0 - radius, 10.0], "radius": 2.0}] if zone else []
    sc = parse_scenario({**SCENARIO, "no_fly": zones,
                         "current": {"speed": current_mps, "direction_deg": 0.0}})
    cfg = GuidanceConfig.from_scenario(sc, auto_start=True)
    v = VehicleState(10.0, 10.0, 10.0, (north_m, 1.0, 10.0), (current_mps, -1.8, 0.0), 0.0,
                     0.0, -math.pi / 2, 0.0, 4, "GUIDED", True)
    ref = retry_line(cfg, v, (100.0, 0.0, 10.0))
    assert ref.kind == "line"
    got = "coast" if ref.turn_s < 1000.0 else ("away" if ref.turn_rate_rad_s < 0.0
                                                 else "toward")
    assert got == want, ref
    if want != "coast":
        span = 2.0 * math.pi / abs(ref.turn_rate_rad_s) + 20.0
        p = np.array([sample(ref, ref.t0_s + t).position_ned_m
                      for t in np.linspace(0.0, span, 400)])
        assert p[:, 0].max() <= 100.0 - LOITER_DOCK_SHARE * cfg.standoff_m, p[:, 0].max()
        for z in cfg.problem.sphere_centers_ned_m:
            assert np.linalg.norm(p - z, axis=1).min() > cfg.problem.sphere_radii_m[0]


def test_a_plan_ready_far_from_the_vehicle_is_asked_for_once_more() -> None:
    # the first plan comes back 12 m from where the vehicle is (it left the coast line the
    # plan started on): adopted, it would abort at once; it is asked for again, once
    rig = planning_rig(abort_error_m=8.0)
    rig.east = 12.0
    acts = rig.answer(straight_plan(rig.north))
    assert not changes(acts), changes(acts)  # still planning
    assert rig.memory.state == S.PLANNING
    assert rig.request().trigger == "start (again)"
    assert setpoints(rig.advance(0.2))  # the coast line from the vehicle streams meanwhile
    acts = rig.answer(straight_plan(rig.north))  # far again: adopted this time
    assert changes(acts)[0][0] == S.TRACKING


def test_a_plan_back_before_its_start_is_taken_up_at_its_start() -> None:
    # the plan starts one planning latency ahead on the coast line; back at once (a
    # latency learnt long), it waits there while the coast line streams: judged against
    # the vehicle now it would be the whole lead off
    rig = make()
    rig.step()
    rig.advance(4.0, move=False)  # the preflight plan takes 4 s: the lead learnt is 5.1 s
    rig.answer(straight_plan(FAR))
    rig.mode, rig.armed = 4, True
    rig.step()
    req = rig.request()
    assert req.t_start_s - rig.t == pytest.approx(5.1)
    acts = rig.answer(straight_plan(req.problem.start.position_ned_m[0]))
    assert not changes(acts) and rig.memory.state == S.PLANNING
    assert any("before its start: taken up there" in a.message for a in acts
               if isinstance(a, LogEvent))
    before = rig.advance(req.t_start_s - rig.t - 0.1)
    assert setpoints(before) and not changes(before)  # the coast line meanwhile
    got = changes(rig.advance(0.2))
    assert got and got[0][0] == S.TRACKING and got[0][1].startswith("plan ready (start)"), got
    assert rig.request() is req  # asked once: not again from the vehicle


def test_a_waiting_plan_keeps_its_place_when_the_vehicle_clock_restarts() -> None:
    # its start was on the old clock, which the restarted one would take ~1000 s to reach,
    # and a plan already back has no timeout: its start moves back with the clock, and it
    # is taken up as many seconds on as it had to wait
    rig = make()
    rig.step()
    rig.advance(4.0, move=False)
    rig.answer(straight_plan(FAR))
    rig.mode, rig.armed = 4, True
    rig.step()
    req = rig.request()
    rig.answer(straight_plan(req.problem.start.position_ned_m[0]))
    assert rig.memory.pending is not None and rig.memory.pending.result is not None
    wait_s = req.t_start_s - rig.t
    rig.t = 1.0  # the autopilot's clock restarts
    acts = rig.step()
    assert any("restarted" in a.message for a in acts if isinstance(a, LogEvent))
    assert rig.memory.pending is not None
    assert rig.memory.pending.t_start_s == pytest.approx(1.0 + wait_s, abs=0.1)
    got = changes(rig.advance(wait_s + 0.2))
    assert got and got[0][0] == S.TRACKING, got


def test_an_infeasible_first_plan_fails_holding() -> None:
    rig = planning_rig()
    assert rig.memory.state == S.PLANNING  # the coast line streams
    acts = rig.answer(straight_plan(0.0, ok=False))
    got = changes(acts)
    assert got[-1] == (S.FAILED, "no feasible plan (start): violated: no_fly: holding")
    assert rig.memory.exit_code == 3
    assert setpoints(acts)[-1].hold and setpoints(acts)[-1].setpoint.type_mask == 2552


def test_an_infeasible_retry_fails_holding_without_spending_the_other_retries() -> None:
    rig = tracking_rig(max_retries=2, abort_error_m=8.0, replan_error_m=3.0)
    rig.east = 9.0
    rig.step()
    rig.north, rig.east = 84.0, 0.0
    assert changes(rig.step())[0][1] == "at the stand-off point: retry 1 of 2: replan"
    acts = rig.answer(straight_plan(rig.north, ok=False))
    got = changes(acts)
    assert got[-1] == (S.FAILED, "no feasible plan (retry 1): violated: no_fly: holding "
                                 "(1 retries left unused)")
    assert rig.memory.exit_code == 4
    assert setpoints(acts)[-1].hold and setpoints(acts)[-1].setpoint.type_mask == 2552


# a zone beside the plan (north 80, 4.5 m east; grown by the hull radius and the margin to
# 2.6 m), clear of the straight plan down east = 0 and of the dock's corridor
BESIDE = ({"center": [80.0, 4.5, 10.0], "radius": 2.0},)


def test_an_abort_whose_way_back_crosses_a_zone_fails_holding() -> None:
    rig = tracking_rig(no_fly=BESIDE, abort_error_m=8.0, replan_error_m=3.0)
    rig.north, rig.east = 75.0, 9.0  # the straight way to the stand-off point (85, 0)
    acts = rig.step()                # runs through the zone's centre
    got = changes(acts)
    assert got[-1][0] == S.FAILED, got
    assert got[-1][1].startswith("tracking error ")
    assert got[-1][1].endswith("; the straight way back to the stand-off point "
                               "[85.0, 0.0, 10.0] crosses no-fly zone 0: holding")
    assert rig.memory.exit_code == 4
    assert setpoints(acts)[-1].hold
    clear = tracking_rig(no_fly=BESIDE, abort_error_m=8.0, replan_error_m=3.0)
    clear.north, clear.east = 75.0, -9.0  # the other side: the way back is clear
    assert changes(clear.step())[0][0] == S.ABORT
    # inside the zone's margin (2.4 m from its centre: grown 2.6 m, real 2 m), the way back
    # leading out of it: the vehicle backs off
    margin = tracking_rig(no_fly=BESIDE, abort_error_m=8.0, replan_error_m=3.0)
    margin.north, margin.east = 80.0, 2.1
    assert changes(margin.step())[0][0] == S.ABORT
    cfg = margin.guidance.config  # a leg out of the margin that stops short of leaving
    assert zone_crossed(cfg, [((80.0, 2.1, 10.0), (80.0, 1.95, 10.0))]) == 0
    assert zone_crossed(cfg, [((80.0, 2.1, 10.0), (80.0, 2.1, 10.0))]) == 0
    assert zone_crossed(cfg, [((80.0, 2.1, 10.0), (85.0, 0.0, 10.0))]) is None
    deeper = tracking_rig(no_fly=BESIDE, abort_error_m=8.0, replan_error_m=3.0)
    deeper.north, deeper.east = 80.0, 6.9  # in the margin on the far side: the way back
    assert changes(deeper.step())[-1][0] == S.FAILED  # runs through the zone's middle


def test_the_run_down_the_axis_to_a_dock_moved_into_a_zone_aborts() -> None:
    # the dock estimate moves 6 m east, into a zone there: the plan no longer fits, and the
    # run down the axis to the estimate would end inside the zone
    rig = tracking_rig(no_fly=({"center": [100.0, 6.0, 10.0], "radius": 1.5},))
    rig.north = 86.0
    rig.t = rig.request().t_start_s + 86.0 - rig.request().problem.start.position_ned_m[0]
    assert changes(rig.step())[0][0] == S.TERMINAL
    for _ in range(40):
        rig.step(DockSeen(rig.t, (100.0, 6.0, 10.0)))
        if rig.memory.state != S.TERMINAL:
            break
    got = changes(rig.log)
    assert got[-1][0] == S.ABORT, got
    assert "the run down the dock axis to" in got[-1][1] and "crosses no-fly zone 0" in got[-1][1]
    assert all(a.message.find("down the dock axis to") != 0 for a in rig.log
               if isinstance(a, LogEvent))  # never streamed


def test_a_first_plan_that_never_comes_back_fails_holding_not_coasting_on() -> None:
    rig = planning_rig(plan_timeout_s=20.0)
    assert rig.memory.state == S.PLANNING  # streaming the coast line, a plan requested
    assert setpoints(rig.advance(19.0))  # the coast line streams while the plan is out
    assert rig.memory.state == S.PLANNING
    acts = rig.advance(1.5)
    got = changes(acts)
    assert got and got[-1][0] == S.FAILED, got
    assert "is not back after 20 s (plan_timeout_s 20): holding" in got[-1][1]
    assert rig.memory.exit_code == 4
    assert setpoints(acts)[-1].hold and setpoints(acts)[-1].setpoint.type_mask == 2552
    assert not setpoints(rig.advance(1.0))  # nothing after failing


def test_a_replan_that_never_comes_back_is_dropped_and_the_plan_streams_on() -> None:
    rig = tracking_rig(plan_timeout_s=20.0, replan_period_s=5.0)
    rig.advance(5.5)
    late = rig.request()
    assert late.trigger == "period" and rig.memory.pending is not None
    ref = rig.memory.reference
    acts = rig.advance(20.5)
    warned = [a for a in acts if isinstance(a, LogEvent) and a.level == "warning"]
    assert any("plan (period) is not back after 20 s" in w.message and "dropped" in w.message
               for w in warned), warned
    assert rig.memory.state == S.TRACKING and rig.memory.pending is None
    assert setpoints(rig.advance(0.5))  # the plan streams on
    # asked again a replan period after the drop, not at once
    dropped_at = warned[-1].t_boot_s
    while rig.request().request_id == late.request_id:
        rig.advance(0.05)
        assert rig.t - dropped_at < 6.0, "want another replan within a period"
    assert rig.t - dropped_at == pytest.approx(5.0, abs=0.1)
    acts = rig.step(PlanDone(late.request_id, straight_plan(rig.north)))  # too late
    assert rig.memory.reference.plan is ref.plan  # the late plan was not taken
    assert any(isinstance(a, LogEvent) and "no longer wanted" in a.message for a in acts)


def test_a_preflight_check_that_never_comes_back_fails_without_streaming() -> None:
    rig = make(plan_timeout_s=20.0)
    rig.step()
    assert rig.request().trigger == "preflight"
    rig.mode, rig.armed = 4, True
    acts = rig.advance(21.0)
    got = changes(acts)
    assert got and got[-1][0] == S.FAILED, got
    assert "plan (preflight) is not back after 20 s" in got[-1][1]
    assert rig.memory.exit_code == 3
    assert not setpoints(rig.log)  # nothing was ever streamed


def with_max_time(rig: Rig, max_time_s: float) -> Rig:
    rig.guidance = Guidance(replace(rig.guidance.config, max_time_s=max_time_s))
    return rig


def run_s(rig: Rig) -> float:
    """The run's time, as the guidance counts it for the max time."""
    return run_time_s(rig.memory.clock, rig.wall)


def test_max_time_while_streaming_fails_holding_with_the_reason() -> None:
    rig = tracking_rig()
    mt = math.ceil(run_s(rig)) + 1.0
    with_max_time(rig, mt)
    assert setpoints(rig.advance(mt - 0.2 - run_s(rig))) and rig.memory.state == S.TRACKING
    acts = rig.advance(0.5)
    got = changes(acts)
    assert got == [(S.FAILED, f"max time {mt:g} s of vehicle time reached: holding")]
    assert rig.memory.exit_code == 4 and rig.memory.reason == got[0][1]
    sps = setpoints(acts)
    assert sps[-1].hold and sps[-1].setpoint.type_mask == 2552
    assert rig.memory.vehicle is not None  # where the vehicle was when the time ran out
    assert sps[-1].setpoint.position_ned_m == rig.memory.vehicle.position_ned_m
    # the hold goes out before the state change, and nothing after it
    assert acts.index(sps[-1]) < next(i for i, a in enumerate(acts)
                                      if isinstance(a, StateChanged))
    assert not setpoints(rig.advance(1.0)) and rig.memory.state == S.FAILED


def test_the_max_time_counts_from_the_run_start_not_the_autopilot_boot() -> None:
    # an autopilot up for an hour when the companion starts: --max-time 20 gave up at the
    # first telemetry, 3600 s of vehicle time being past 20
    rig = make(auto_start=False, max_time_s=20.0)
    rig.t = 3600.0
    rig.step()
    rig.answer(straight_plan(FAR))
    rig.advance(19.0)
    assert rig.memory.state == S.WAITING_GUIDED, changes(rig.log)
    got = changes(rig.advance(1.5))
    assert got == [(S.FAILED, "max time 20 s of vehicle time reached")]


@pytest.mark.parametrize("speedup", [1.0, 20.0])
def test_max_time_with_the_link_lost_for_good_fails_holding(speedup: float) -> None:
    # the timers' clock stops 0.5 s past the link timeout with no telemetry; the run's time
    # goes on at the rate last seen (vehicle seconds per wall second), so the max time ends
    # a daemon that never hears from the vehicle again
    rig = tracking_rig(speedup=speedup, link_timeout_s=1.0)
    rig.advance(6.0)  # the rate of the vehicle's clock is seen (windows of 0.25 wall s)
    assert rig.memory.clock.rate == pytest.approx(speedup, rel=0.01)
    mt = run_s(rig) + 10.0
    with_max_time(rig, mt)
    rig.advance(9.5, telemetry=False)
    assert rig.memory.state == S.LINK_LOST, changes(rig.log)
    stopped = rig.memory.clock.now_t_boot_s
    acts = rig.advance(1.0, telemetry=False)
    got = changes(acts)
    assert len(got) == 1 and got[0][0] == S.FAILED
    # the reason says the vehicle time is estimated, and from when (it read as a
    # contradiction: "600 s reached" stamped at the last telemetry's 56 s)
    last = rig.memory.vehicle.t_boot_s  # type: ignore[union-attr]
    assert got[0][1] == (f"max time {mt:g} s of vehicle time reached (on the vehicle clock "
                         f"estimated since the last telemetry, at {last:.1f} s): holding")
    assert setpoints(acts)[-1].hold and rig.memory.exit_code == 4
    assert rig.memory.clock.now_t_boot_s == stopped  # the timers' clock stood still


def test_max_time_without_any_telemetry_counts_the_wall_clock() -> None:
    rig = make(max_time_s=5.0)
    rig.step(telemetry=False)
    rig.wall += 4.9
    rig.step(telemetry=False)
    assert rig.memory.state == S.WAITING_LINK
    rig.wall += 0.2
    assert changes(rig.step(telemetry=False)) == [  # it said "of vehicle time": none came
        (S.FAILED, "max time 5 s reached on the wall clock: no telemetry received")]
    assert not setpoints(rig.log) and rig.memory.exit_code == 4


def test_the_run_time_goes_on_across_an_autopilot_reboot() -> None:
    rig = tracking_rig()
    before = run_s(rig)
    rig.t = 0.5  # the autopilot rebooted: its clock starts again
    rig.wall += 0.05
    rig.step()
    assert run_s(rig) == pytest.approx(before + 0.05, abs=0.06)
    rig.advance(3.0)
    assert run_s(rig) == pytest.approx(before + 3.05, abs=0.1)


def test_max_time_sends_no_hold_when_the_operator_has_the_vehicle_or_nothing_streamed(
        ) -> None:
    paused = tracking_rig()
    paused.mode = 2  # ALT_HOLD: the operator took over
    paused.step()
    mt = math.ceil(run_s(paused)) + 1.0
    with_max_time(paused, mt)
    acts = paused.advance(2.0)
    assert changes(acts) == [(S.FAILED, f"max time {mt:g} s of vehicle time reached")]
    assert not setpoints(acts) and paused.memory.exit_code == 4
    waiting = make(auto_start=False, max_time_s=5.0)
    waiting.step()
    waiting.answer(straight_plan(FAR))
    acts = waiting.advance(6.0)
    assert changes(acts) == [(S.FAILED, "max time 5 s of vehicle time reached")]
    assert not setpoints(waiting.log) and waiting.memory.exit_code == 4


def test_moderate_tracking_error_replans_from_the_vehicle() -> None:
    rig = tracking_rig(min_replan_gap_s=0.0)
    n_before = len([a for a in rig.log if isinstance(a, RequestPlan)])
    rig.east = 4.0
    rig.step()
    reqs = [a for a in rig.log if isinstance(a, RequestPlan)]
    assert len(reqs) == n_before + 1 and reqs[-1].trigger.startswith("tracking error 4.0")
    assert rig.memory.state == S.TRACKING


def test_a_moved_dock_estimate_triggers_a_replan_to_the_new_dock() -> None:
    rig = tracking_rig()
    for _ in range(6):
        acts = rig.step(DockSeen(rig.t, (100.0, 3.0, 10.0)))
    assert any(isinstance(a, DockEstimate) for a in acts)
    req = rig.request()
    assert req.trigger.startswith("dock moved")
    assert req.problem.dock.position_ned_m[1] > 2.0


def test_periodic_replan_warm_starts_from_the_plan() -> None:
    rig = tracking_rig(replan_period_s=5.0)
    rig.advance(6.0)
    req = rig.request()
    assert req.trigger == "period" and req.warm_start is not None


def test_terminal_run_then_docked_on_the_dock_report() -> None:
    rig = tracking_rig()
    rig.north = 86.0
    rig.t = rig.request().t_start_s + 86.0 - rig.request().problem.start.position_ned_m[0]
    acts = rig.step()
    assert changes(acts)[0][0] == S.TERMINAL
    acts = rig.step(StatusSeen("Dock: docked off 0.05m ang 2.0deg v 1.00"))
    assert changes(acts) == [(S.DOCKED, "dock reports: Dock: docked off 0.05m ang 2.0deg v 1.00")]
    assert rig.memory.exit_code == 0
    assert rig.step() == []


def test_clock_learns_the_speedup_and_never_runs_backwards() -> None:
    c = VehicleClock()
    for i in range(40):
        c = clock_on_telemetry(c, 1.0 * i, 0.05 * i)  # 20x
    assert c.rate == pytest.approx(20.0, rel=0.01)
    ahead = clock_at(c, 0.05 * 39 + 0.01)
    assert ahead.now_t_boot_s == pytest.approx(39.2)
    back = clock_on_telemetry(ahead, 39.1, 0.05 * 39 + 0.011)
    assert back.now_t_boot_s >= ahead.now_t_boot_s


def late_stream_errors_ms(rate: float, period_wall_s: float, max_delay_s: float,
                          count: int, probe_after_s: float, *, seed: int) -> np.ndarray:
    """The clock's error (in wall ms) between samples of a stream at ``rate``: a sample
    every ``period_wall_s``, each late by 0 to ``max_delay_s``, probed ``probe_after_s``
    after each arrival once the first third of the stream has taught it the rate."""
    rng = np.random.default_rng(seed)
    c = VehicleClock()
    errors = []
    for i in range(count):
        true_wall = period_wall_s * i
        delay = rng.uniform(0.0, max_delay_s)
        c = clock_on_telemetry(c, rate * true_wall, true_wall + delay)
        if i > count // 3:
            probe = true_wall + delay + probe_after_s
            errors.append(clock_at(c, probe).now_t_boot_s / rate - probe)
    return 1e3 * np.asarray(errors)


def test_clock_extrapolates_from_the_least_delayed_samples() -> None:
    # 20x, a sample every 1 ms of wall time, each late by 0-2 ms (the autopilot's loop, the
    # link): the clock between samples must not carry each sample's delay
    err_ms = late_stream_errors_ms(20.0, 0.001, 0.002, 3000, 0.0005, seed=1)
    # taking the newest sample as it comes, the error would spread over the whole 2 ms
    assert err_ms.std() < 0.35
    assert np.percentile(np.abs(err_ms - np.median(err_ms)), 99) < 1.0


def test_clock_in_real_time_keeps_the_least_delayed_sample_over_a_jittery_link() -> None:
    # 1x, a sample every 20 ms, each late by 0-40 ms (a serial link): the rule that pulls
    # the base back from a sample far behind the extrapolation must not fire on these
    err_ms = late_stream_errors_ms(1.0, 0.02, 0.04, 1500, 0.005, seed=3)
    # pulled back on every late sample the estimate would lag by the delays (median
    # -19 ms, down to -40 ms); from the least-delayed one it is off by the rate's noise
    assert abs(float(np.median(err_ms))) < 5.0 and err_ms.min() > -25.0, (
        np.median(err_ms), err_ms.min())


Batches = list[tuple[float, list[float]]]  # (wall_s, the t_boot_s read in one poll)


def stream_20x(truth_s: Callable[[float], float], *, wall_s: float = 3.0,
               poll_wall_s: float | None = None, seed: int = 2) -> Batches:
    """A sample of ``truth_s(emitted)`` every 2 ms of wall time (25 Hz of vehicle time at
    20x), each late by 0-2 ms; with ``poll_wall_s``, read in one batch per poll instead."""
    emitted = np.arange(0.0, wall_s, 0.002)
    if poll_wall_s is None:
        arrival = emitted + np.random.default_rng(seed).uniform(0.0, 0.002, emitted.size)
    else:
        arrival = (np.floor(emitted / poll_wall_s) + 1.0) * poll_wall_s
    batches: dict[float, list[float]] = {}
    for e, a in sorted(zip(emitted, arrival, strict=True), key=lambda ea: ea[1]):
        batches.setdefault(float(a), []).append(truth_s(float(e)))
    return list(batches.items())


def clock_errors(batches: Batches, truth_s: Callable[[float], float], *,
                 rate: float | None = None, from_wall_s: float = 0.3) -> np.ndarray:
    """The clock's error against the true vehicle time (vehicle s), after each batch and
    1 ms later, from ``from_wall_s`` on. ``rate``: a rate estimate held there, learnt wrong."""
    c = VehicleClock()
    errors = []
    for wall_s, t_boots in batches:
        before = c.now_t_boot_s
        for t_boot_s in t_boots:
            if rate is not None:
                c = replace(c, rate=rate, rate_known=True)
            c = clock_on_telemetry(c, t_boot_s, wall_s)
        c = clock_at(c, wall_s)
        assert c.now_t_boot_s >= before
        if wall_s >= from_wall_s:
            errors += [clock_at(c, w).now_t_boot_s - truth_s(w) for w in (wall_s, wall_s + 1e-3)]
    return np.asarray(errors)


# at 20x a link timeout of 2 s is 0.1 s of wall time: the clock must stay well inside it
@pytest.mark.parametrize("rate", [21.0, 19.0])
def test_clock_stays_with_the_vehicle_when_the_rate_is_learnt_5_percent_off(rate: float) -> None:
    def truth(w: float) -> float:
        return 20.0 * w
    err = clock_errors(stream_20x(truth), truth, rate=rate)
    # too fast, the old base was never refreshed: 3 s ahead after 3 s of wall time
    assert err.max() < 0.25 and err.min() > -0.1, (err.max(), err.min())


def test_clock_stays_with_the_vehicle_after_a_start_up_burst() -> None:
    def truth(w: float) -> float:  # 40x for 0.12 s, catching up with a schedule at 20x
        return min(40.0 * w, 20.0 * w + 2.4)
    err = clock_errors(stream_20x(truth), truth)  # the first rate window measures 29.6x
    assert err.max() < 0.35 and err.min() > -0.1, (err.max(), err.min())
    assert np.abs(err[len(err) // 2:]).max() < 0.25  # the rate learnt meanwhile


def test_clock_stays_with_the_vehicle_when_the_telemetry_comes_in_bursts() -> None:
    def truth(w: float) -> float:
        return 20.0 * w
    bursts = stream_20x(truth, poll_wall_s=0.025)  # 12 samples a poll, the oldest 25 ms late
    for rate in (None, 21.0):
        err = clock_errors(bursts, truth, rate=rate)
        assert err.max() < 0.25 and err.min() > -0.1, (rate, err.max(), err.min())


def test_on_the_preflight_plan_it_tracks_at_once_without_planning() -> None:
    rig = make()
    rig.step()
    rig.answer(straight_plan(-5.0))
    rig.mode, rig.armed = 4, True
    acts = rig.step()
    (state, reason), = changes(acts)
    assert state == S.TRACKING and reason.startswith(
        "vehicle in GUIDED and armed, on the preflight plan (0.3 m off, 4.7 s in)"), reason
    assert setpoints(acts)[0].setpoint.position_ned_m == pytest.approx((0.0, 0.0, 10.0), abs=0.5)
    assert not [a for a in acts if isinstance(a, RequestPlan)]


def test_preflight_given_at_start_fails_at_once_when_infeasible() -> None:
    rig = make()
    rig.memory = rig.guidance.initial(straight_plan(0.0, ok=False))
    rig.mode, rig.armed = 4, True
    acts = rig.step()
    assert changes(acts) == [(S.FAILED, "no feasible plan for this scenario: violated: no_fly")]
    assert not setpoints(acts) and rig.memory.exit_code == 3


def test_retiming_keeps_the_reference_abreast_of_a_late_vehicle() -> None:
    rig = tracking_rig()
    rig.advance(2.0, move=False)  # the vehicle stalls: the plan's clock waits for it
    rig.advance(0.5)
    sp = setpoints(rig.log)[-1].setpoint
    assert abs(sp.position_ned_m[0] - rig.north) < 0.5, (sp.position_ned_m, rig.north)
    assert rig.memory.state == S.TRACKING


def terminal_rig(north: float = 90.0, **kw: object) -> Rig:
    """On the terminal run, on the plan, ``100 - north`` metres from the mouth."""
    rig = tracking_rig(**kw)
    req = rig.request()
    rig.north = north
    rig.t = req.t_start_s + north - req.problem.start.position_ned_m[0]
    rig.step()
    assert rig.memory.state == S.TERMINAL, changes(rig.log)
    return rig


def pause_and_return(rig: Rig, *, east: float = 0.0, north: float | None = None,
                     yaw: float = 0.0) -> list[Action]:
    rig.mode = 2
    rig.step()
    rig.east, rig.yaw = east, yaw
    if north is not None:
        rig.north = north
    rig.log.clear()
    rig.mode = 4
    return rig.step()


def test_back_on_the_plan_on_the_terminal_run_it_flies_the_rest_without_planning() -> None:
    # a plan from inside the corridor was refused 3.9 m from the mouth (failed, where the
    # emulator judged docked) or came back after the coast line had run into the rim
    rig = terminal_rig()
    acts = pause_and_return(rig)
    assert changes(acts) == [(S.TRACKING, "GUIDED and armed again 10.0 m from the mouth, on "
                                          "the last plan (0.0 m off, 89.9 s in): tracking it")]
    assert not [a for a in rig.log if isinstance(a, RequestPlan)]
    assert setpoints(acts)
    assert changes(rig.step())[0][0] == S.TERMINAL
    # the link back there is the same
    rig = terminal_rig(link_timeout_s=1.0)
    rig.advance(2.0, telemetry=False, move=False)
    assert rig.memory.state == S.LINK_LOST
    rig.north = 92.0
    rig.log.clear()
    acts = rig.step()
    assert changes(acts)[0][1].startswith("telemetry back in GUIDED 8.0 m from the mouth, on "
                                          "the last plan"), changes(acts)
    assert not [a for a in rig.log if isinstance(a, RequestPlan)]


def test_off_the_plan_on_the_terminal_run_it_runs_down_the_axis() -> None:
    rig = terminal_rig(replan_error_m=0.2)
    acts = pause_and_return(rig, east=0.3)
    assert changes(acts) == [(S.TERMINAL, "GUIDED and armed again 10.0 m from the mouth, too "
                                          "near to plan: down the dock axis")]
    assert rig.memory.reference is not None and rig.memory.reference.kind == "axis"
    assert not [a for a in rig.log if isinstance(a, RequestPlan)]
    assert setpoints(acts)


@pytest.mark.parametrize(("north", "east", "yaw_deg", "why"), [
    (96.1, 2.0, 0.0, "2.00 m off the dock axis 3.9 m before the mouth: too near to line up"),
    (90.0, 0.3, 90.0, "heading 90 deg off the run down the dock axis"),
    (100.5, 2.0, 0.0, "past the mouth plane 2.00 m off the axis")])
def test_a_return_too_near_to_plan_or_line_up_backs_off(north: float, east: float,
                                                        yaw_deg: float, why: str) -> None:
    rig = terminal_rig(replan_error_m=0.2)
    acts = pause_and_return(rig, north=north, east=east, yaw=math.radians(yaw_deg))
    got = changes(acts)
    assert got[0][0] == S.ABORT, got
    assert got[0][1].startswith("GUIDED and armed again") and why in got[0][1], got
    assert rig.memory.retries == 1
    assert not [a for a in rig.log if isinstance(a, RequestPlan)]


def test_an_infeasible_plan_after_a_return_mid_run_gives_up_not_no_plan() -> None:
    # exit 3 is the scenario's "no feasible plan"; 342 setpoints had been streamed
    rig = tracking_rig(replan_error_m=3.0)
    acts = pause_and_return(rig, east=5.0)
    assert changes(acts) == [(S.PLANNING, "GUIDED and armed again: replan")]
    acts = rig.answer(straight_plan(rig.north, ok=False))
    assert changes(acts)[-1] == (S.FAILED, "no feasible plan (mode return): violated: no_fly: "
                                           "holding")
    assert rig.memory.exit_code == 4


@pytest.mark.parametrize("replan_error_m", [3.0, 0.2])  # on the plan; off it, the axis run
def test_a_return_on_the_terminal_run_still_turning_backs_off(replan_error_m: float) -> None:
    # after 4 s link cuts 8 m out the vehicle turned 7.5-7.8 deg/s in the autopilot's hold,
    # rejoined the plan 0.1 m off it and struck the rim 2 of 3 times
    rig = terminal_rig(replan_error_m=replan_error_m)
    rig.yaw_rate = math.radians(6.0)
    acts = pause_and_return(rig, east=0.3)
    got = changes(acts)
    assert got[0][0] == S.ABORT and "too near to plan: turning +6.0 deg/s" in got[0][1], got
    rig = terminal_rig(replan_error_m=replan_error_m)
    rig.yaw_rate = math.radians(4.0)  # within half the limit (10 deg/s): resumed
    assert changes(pause_and_return(rig, east=0.3))[0][0] in (S.TRACKING, S.TERMINAL)
