"""Closed loop in one process: the emulator's vehicle, autopilot, beacon and dock judge
stepped in lockstep with the companion's guidance, as fast as the CPU allows.

Each physics step (the vehicle file's ``step_s``, 100 Hz): the autopilot's target, one
vehicle step, the judge. Every ``TELEMETRY_PERIOD_S`` of simulated time the guidance gets
the fused state it would get over MAVLink (position, ground velocity, attitude, yaw rate,
mode, arming) and every beacon report (LANDING_TARGET); it steps every
``GUIDANCE_PERIOD_S`` with the simulated time as its wall clock (lockstep: rate 1). Its
actions are executed in-process: setpoints, mode and arm commands go to the autopilot with
the decoding the MAVLink server does; a plan request is planned synchronously and its
answer is given at the next guidance step, so the run is deterministic (the plan latency
the guidance sees is one guidance period, whatever the CPU). The guidance may be started
with the campaign's own plan of the scenario as its preflight plan (``preflight``), which
saves one plan per run.
The run ends at the judge's verdict (docked, missed, collision), when the guidance fails,
or at ``max_time_s`` (timeout).

Metrics: outcome, mouth offset, approach angle and entry speed at the crossing, replans
(plans after the first), the flown-against-planned RMSD (the RMS distance of the flown
positions, sampled with the telemetry while a plan is followed, to the path of that plan:
the nearest point, so a lag along the path does not count; as the daemon's loop tests
measure it), flown time (s of simulated time to the verdict), wall time.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from companion.config import Scenario
from companion.guidance import Guidance
from companion.guidance_types import (
    Arm,
    DockSeen,
    GuidanceConfig,
    GuidanceState,
    PlanDone,
    RequestPlan,
    SendSetpoint,
    SetMode,
    Telemetry,
)
from companion.planner import PlanResult, plan
from companion.telemetry import VehicleState
from sitl_sim.autopilot import Autopilot, AutopilotConfig, hold_in
from sitl_sim.autopilot_messages import MAV_CMD_COMPONENT_ARM_DISARM, CommandLong, PositionTarget
from sitl_sim.beacon import Beacon
from sitl_sim.dock_judge import DockJudge, DockResult, Outcome
from sitl_sim.parts import make_vehicle
from sitl_sim.physics import TruthState
from sitl_sim.sim_config import SimConfig, sim_config_of

TELEMETRY_PERIOD_S = 0.1
GUIDANCE_PERIOD_S = 0.05
BASE_TIME_S = 120.0
TIME_FACTOR = 3.0


def default_max_time_s(sc: Scenario) -> float:
    """Generous: three times the straight distance at the slowest approach, plus 2 min."""
    dist = math.dist(sc.start.position_ned_m, sc.dock.position_ned_m)
    slow = max(min(sc.dock.approach_speed_mps, sc.vehicle.surge_max_mps),
               sc.vehicle.surge_min_mps, 0.1)
    return BASE_TIME_S + TIME_FACTOR * dist / slow


def _vehicle_state(truth: TruthState, mode: int, mode_name: str, armed: bool) -> VehicleState:
    t = truth.time_s
    return VehicleState(t_boot_s=t, position_t_boot_s=t, attitude_t_boot_s=t,
                        position_ned_m=truth.position_ned_m,
                        velocity_ned_mps=truth.velocity_ned_mps, roll_rad=truth.roll_rad,
                        pitch_rad=truth.pitch_rad, yaw_rad=truth.yaw_rad,
                        yaw_rate_rad_s=truth.rates_body_rad_s[2], custom_mode=mode,
                        mode_name=mode_name, armed=armed)


def _position_target(a: SendSetpoint) -> PositionTarget:
    sp = a.setpoint
    zero = (0.0, 0.0, 0.0)
    return PositionTarget(sp.frame, sp.type_mask, sp.position_ned_m,
                          sp.velocity_ned_mps or zero, sp.accel_ned_mps2 or zero,
                          sp.yaw_rad if sp.yaw_rad is not None else 0.0,
                          sp.yaw_rate_rad_s if sp.yaw_rate_rad_s is not None else 0.0)


def path_distances(points_ned_m: np.ndarray, path_ned_m: np.ndarray) -> np.ndarray:
    """Distance (M,) of each point (M, 3) to the polyline ``path_ned_m`` (N, 3)."""
    pts = np.asarray(points_ned_m, dtype=float).reshape(-1, 3)
    path = np.asarray(path_ned_m, dtype=float).reshape(-1, 3)
    if path.shape[0] == 1:
        return np.linalg.norm(pts - path[0], axis=1)
    a, ab = path[:-1], np.diff(path, axis=0)
    ab2 = np.maximum(np.einsum("nd,nd->n", ab, ab), 1e-18)
    ap = pts[:, None, :] - a[None]
    t = np.clip(np.einsum("mnd,nd->mn", ap, ab) / ab2, 0.0, 1.0)
    gap = ap - t[..., None] * ab
    return np.sqrt(np.einsum("mnd,mnd->mn", gap, gap).min(axis=1))


def path_deviation_rmsd(points_ned_m: np.ndarray, path_ned_m: np.ndarray) -> float:
    """RMS of the points' distances to the path (metres)."""
    d = path_distances(points_ned_m, path_ned_m)
    return float(np.sqrt(np.mean(d * d))) if d.size else float("nan")


class _Tracker:
    """The flown positions while a plan is followed, per plan: at the end, the RMS of
    their distances to that plan's path (the nearest point of it)."""

    def __init__(self) -> None:
        self.plans: dict[int, PlanResult] = {}
        self.points: dict[int, list[tuple[float, float, float]]] = {}

    def add(self, memory: Any, position_ned_m: tuple[float, float, float]) -> None:
        ref = memory.reference
        if ref is None or ref.kind != "plan" or ref.plan is None or ref.plan.trajectory is None:
            return
        key = id(ref.plan)
        self.plans[key] = ref.plan
        self.points.setdefault(key, []).append(position_ned_m)

    def rmsd(self) -> float:
        sq: list[np.ndarray] = []
        for key, pts in self.points.items():
            traj = self.plans[key].trajectory
            assert traj is not None
            sq.append(path_distances(np.asarray(pts), traj.position_ned_m) ** 2)
        return math.sqrt(float(np.mean(np.concatenate(sq)))) if sq else float("nan")


def _lockstep(result: PlanResult) -> PlanResult:
    """The plan as the guidance sees it here: computed in one guidance period of vehicle
    time (the clock stands still while it plans), whatever the CPU took, so that the lead
    the guidance learns, and so the run, is the same on any machine."""
    return dataclasses.replace(result, wall_time_s=GUIDANCE_PERIOD_S)


class LockstepRun:
    """One flight; :meth:`run` returns the row's closed-loop columns."""

    def __init__(self, scenario: Scenario, *, solver: str | None = None,
                 max_time_s: float | None = None, sim: SimConfig | None = None,
                 preflight: PlanResult | None = None,
                 observe: Callable[[TruthState, GuidanceState], None] | None = None) -> None:
        self.scenario = scenario
        self.observe = observe  # called after every physics step: the truth, the state
        self.solver = solver
        self.preflight = preflight
        self.sim = sim or sim_config_of(scenario)
        self.max_time_s = max_time_s if max_time_s is not None else default_max_time_s(
            scenario)
        self.vehicle = make_vehicle(scenario, self.sim)
        rng = np.random.default_rng(self.sim.seed)
        self.beacon = Beacon(self.sim.beacon, rng)
        self.autopilot = Autopilot(AutopilotConfig.from_sim(self.sim))
        self.judge = DockJudge.for_scenario(scenario, self.sim, self.vehicle.params.hull.nose_m)
        self.guidance = Guidance(GuidanceConfig.from_scenario(scenario, auto_start=True))
        self.plans: list[tuple[str, PlanResult]] = []

    def _execute(self, actions: list[Any], now: float, truth: TruthState,
                 answers: list[Any]) -> None:
        ap = self.autopilot
        for a in actions:
            if isinstance(a, SendSetpoint):
                ap.handle_setpoint(_position_target(a), now, truth)
            elif isinstance(a, SetMode):
                ap.set_mode(a.custom_mode, now, truth)
            elif isinstance(a, Arm):
                ap.handle_command(CommandLong(MAV_CMD_COMPONENT_ARM_DISARM,
                                              (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)), now, truth)
            elif isinstance(a, RequestPlan):
                result = plan(a.problem, warm_start=a.warm_start, solver=self.solver)
                self.plans.append((a.trigger, result))
                answers.append(PlanDone(a.request_id, _lockstep(result)))

    def run(self) -> dict[str, Any]:
        t_wall = time.perf_counter()
        dt = self.vehicle.dt_s
        tel_every = max(1, round(TELEMETRY_PERIOD_S / dt))
        gui_every = max(1, round(GUIDANCE_PERIOD_S / dt))
        pre = None if self.preflight is None else _lockstep(self.preflight)
        memory = self.guidance.initial(preflight=pre)
        pending: list[Any] = []
        tracker = _Tracker()
        verdict: DockResult | None = None
        truth = self.vehicle.state
        k = 0
        max_steps = math.ceil(self.max_time_s / dt)
        while k < max_steps:
            now = k * dt
            if k % gui_every == 0:
                if k % tel_every == 0:
                    st = self.autopilot.status(now)
                    pending.append(Telemetry(_vehicle_state(truth, int(st.mode), st.mode.name,
                                                            st.armed)))
                    report = self.beacon.report(now, self.judge.pose(now), truth.position_ned_m)
                    if report is not None:
                        pending.append(DockSeen(now, report.position_ned_m))
                    tracker.add(memory, truth.position_ned_m)
                inputs, pending = pending, []
                memory, actions = self.guidance.step(memory, now, inputs)
                self._execute(actions, now, truth, pending)
                if memory.state is GuidanceState.FAILED:
                    break
            target = self.autopilot.update(now, truth)
            status = self.autopilot.status(now)
            truth = self.vehicle.step(target, status.armed, hold_in(status.mode))
            if self.observe is not None:
                self.observe(truth, memory.state)
            k += 1
            verdict = self.judge.update(k * dt, truth.position_ned_m, truth.velocity_ned_mps,
                                       truth.yaw_rad, truth.pitch_rad)
            if verdict is not None:
                break
        end = k * dt
        if verdict is None and memory.state is GuidanceState.FAILED:
            outcome = "no_plan" if memory.exit_code == 3 else "gave_up"
            reason = memory.reason
        else:
            if verdict is None:
                verdict = self.judge.timeout(end)
            outcome, reason = str(verdict.outcome), verdict.reason
        # plans made: those asked for in flight, and the preflight plan if it was flown
        made = sum(1 for trig, _ in self.plans if trig != "preflight") + (
            pre is not None and id(pre) in tracker.plans)
        return {
            "outcome": outcome,
            "flight_reason": reason,
            "docked": verdict is not None and verdict.outcome == Outcome.DOCKED,
            "mouth_offset_m": verdict.mouth_offset_m if verdict else float("nan"),
            "approach_angle_deg": verdict.approach_angle_deg if verdict else float("nan"),
            "entry_speed_mps": verdict.speed_mps if verdict else float("nan"),
            "replans": max(made - 1, 0),
            "flown_rmsd_m": tracker.rmsd(),
            "flown_time_s": end,
            "closed_loop_wall_s": time.perf_counter() - t_wall,
        }


def fly(scenario: Scenario, *, solver: str | None = None, udp: bool = False,
        max_time_s: float | None = None, preflight: PlanResult | None = None
        ) -> dict[str, Any]:
    """Fly ``scenario`` closed loop; the row's closed-loop columns."""
    if udp:
        from companion.montecarlo.udp_loop import fly_udp  # noqa: PLC0415

        return fly_udp(scenario, solver=solver, max_time_s=max_time_s)
    return LockstepRun(scenario, solver=solver, max_time_s=max_time_s,
                       preflight=preflight).run()


def udp_unavailable() -> str:
    """Why ``--udp`` cannot run here ('' when it can)."""
    import importlib.util  # noqa: PLC0415

    if importlib.util.find_spec("companion.daemon") is None or importlib.util.find_spec(
            "companion.montecarlo.udp_loop") is None:
        return "--closed-loop --udp is not available yet (the companion daemon is not built)"
    return ""
