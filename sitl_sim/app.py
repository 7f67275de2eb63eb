"""The emulator's main loop: physics at its fixed step, the autopilot, telemetry on
simulated-time schedules, the beacon, the dock judge and the result file.

Each step: the autopilot's timers and target, one physics step, the judge, the per-step
hooks (``Emulator.on_step``: ``hook(truth, autopilot_status)``), then whatever telemetry is
due on each link. Links are read between batches of steps (a batch is ~10 ms of wall time).
"""

from __future__ import annotations

import json
import logging
import math
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from companion.atomic_write import write_text_atomic
from companion.config import Scenario
from sitl_sim import __version__
from sitl_sim.autopilot import Autopilot, AutopilotConfig, AutopilotStatus, hold_in
from sitl_sim.autopilot_messages import (
    MAV_CMD_REQUEST_MESSAGE,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    MSG_ID_SET_MODE,
    CommandLong,
    MavResult,
    PositionTarget,
)
from sitl_sim.beacon import Beacon
from sitl_sim.clock import SimClock
from sitl_sim.divergence import DivergedError, diverged
from sitl_sim.dock_judge import DockJudge, DockResult, Outcome
from sitl_sim.faults import Faults
from sitl_sim.links import Link
from sitl_sim.parts import make_vehicle, signing_key_of
from sitl_sim.physics import TruthState, VehicleSim
from sitl_sim.sim_config import SimConfig
from sitl_sim.telemetry_out import BUILDERS, Snapshot, build, statustext
from sitl_sim.truth_recorder import TruthRecorder

log = logging.getLogger(__name__)

StepHook = Callable[[TruthState, AutopilotStatus], None]
BATCH_WALL_S = 0.01
# the outcome's STATUSTEXT is the daemon's only word of a docking once the emulator exits
# (--exit-on-dock): sent this many times, each copy drawn for loss on its own, so that one
# lost datagram under [sim.faults] loss_out does not leave the daemon waiting for ever
OUTCOME_REPORTS = 3
FREE_RUN_BATCH = 50
IDLE_SLEEP_MAX_S = 0.002


@dataclass(frozen=True, slots=True)
class RunOptions:
    speedup: float | None = 1.0  # None: free-running, as fast as possible
    max_time_s: float | None = None
    exit_on_dock: bool = False
    result_path: Path | None = None
    truth_log_path: Path | None = None


def write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    """Write whole or not at all, as every output is (``companion.atomic_write``)."""
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


class Emulator:
    """One emulated vehicle serving any number of links."""

    def __init__(self, scenario: Scenario, sim: SimConfig, urls: Sequence[str],
                 options: RunOptions, vehicle: VehicleSim | None = None) -> None:
        self.scenario = scenario
        self.sim = sim
        self.options = options
        self.vehicle = vehicle if vehicle is not None else make_vehicle(scenario, sim)
        self.clock = SimClock(self.vehicle.dt_s, options.speedup)
        rng = np.random.default_rng(sim.seed)
        self.faults = Faults(sim.faults, rng)
        self.beacon = Beacon(sim.beacon, rng)
        self.autopilot = Autopilot(AutopilotConfig.from_sim(sim))
        self.judge = DockJudge.for_scenario(scenario, sim, self.vehicle.params.hull.nose_m,
                                            again_after_miss=True)
        key = signing_key_of(scenario, sim)
        self.links: list[Link] = []
        try:
            for url in urls:
                self.links.append(Link(url, system_id=sim.system_id,
                                       component_id=sim.component_id, faults=self.faults,
                                       signing_key=key))
        except Exception:
            self.close()
            raise
        self.on_step: list[StepHook] = []
        self.result: DockResult | None = None
        self.write_errors: list[str] = []  # outputs the run could not write (a full disk)
        self.truth: TruthRecorder | None = None
        if options.truth_log_path is not None:
            try:
                self.truth = TruthRecorder(options.truth_log_path, scenario.text,
                                           self.judge.pose)
            except Exception:
                self.close()
                raise
            self.on_step.append(self.truth)
        self._stop = threading.Event()
        self._unix0 = time.time()

    # ------------------------------------------------------------------ control
    def request_stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        for link in self.links:
            link.close()

    def run(self) -> DockResult | None:
        """Run until stopped, ``max_time_s`` or (with ``exit_on_dock``) an outcome."""
        clock = self.clock
        clock.start()
        batch = (FREE_RUN_BATCH if clock.speedup is None
                 else max(1, int(BATCH_WALL_S * clock.speedup / clock.dt_s)))
        try:
            while not self._stop.is_set():
                now = clock.now_s
                for link in self.links:
                    for msg in link.poll(now):
                        self._handle(link, msg, now)
                n = clock.steps_due(batch)
                for _ in range(n):
                    self._step()
                    if self._stop.is_set():
                        break
                for link in self.links:
                    link.flush(clock.now_s)
                if n == 0:
                    time.sleep(min(clock.wall_until_next_s(), IDLE_SLEEP_MAX_S))
        finally:
            if self.result is None and self.judge.misses:  # stopped after a miss: the verdict
                self._decide(self.judge.timeout(clock.now_s), clock.now_s)
            for link in self.links:
                link.flush(math.inf)
            self.close()
            if self.truth is not None:
                self.truth.close(self.result_dict() if self.result is not None else None)
                err = self.truth.log.error
                if err is not None:
                    self.write_errors.append(f"--log {self.options.truth_log_path}: "
                                             f"cannot be written ({err})")
        return self.result

    # ------------------------------------------------------------------ one step
    def _step(self) -> None:
        t0 = self.clock.now_s
        truth = self.vehicle.state
        target = self.autopilot.update(t0, truth)
        before = self.autopilot.status(t0)
        truth = self.vehicle.step(target, before.armed, hold_in(before.mode))
        why = diverged(truth)
        if why:
            raise DivergedError(f"at {truth.time_s:.2f} s of simulation {why}: the vehicle "
                                "file's parameters do not make a vehicle this emulator can "
                                "fly ([sim].vehicle_file)")
        now = self.clock.advance()
        status = self.autopilot.status(now)
        verdict = self.judge.update(now, truth.position_ned_m, truth.velocity_ned_mps,
                                    truth.yaw_rad, truth.pitch_rad)
        for hook in self.on_step:
            hook(truth, status)
        for severity, text in self.autopilot.take_texts():
            self._broadcast(statustext(self.links[0].mav, severity, text) if self.links
                            else None, now)
        self._telemetry(now, truth, status)
        if verdict is not None:
            self._decide(verdict, now)
        elif self.options.max_time_s is not None and now >= self.options.max_time_s - 1e-9:
            self._decide(self.judge.timeout(now), now)
            self.request_stop()

    def _decide(self, verdict: DockResult, now: float) -> None:
        if self.result is not None:
            return
        severity = 6 if verdict.outcome == Outcome.DOCKED else 4
        text = verdict.status_text()
        log.info("%s (%s)", text, verdict.reason)
        if self.links:
            for _ in range(OUTCOME_REPORTS):
                self._broadcast(statustext(self.links[0].mav, severity, text), now)
        if self.judge.result is not verdict:  # a miss, not yet the verdict: the run goes on
            return
        self.result = verdict
        if self.options.result_path is not None:
            try:
                write_json_atomic(self.options.result_path, self.result_dict())
            except OSError as exc:  # a full disk, say: the run and its STATUSTEXT go on
                self.write_errors.append(f"--result {self.options.result_path}: cannot be "
                                         f"written ({exc.strerror or exc})")  # said at the end
        if self.truth is not None:
            self.truth.outcome(self.result_dict())
        if self.options.exit_on_dock and verdict.outcome != Outcome.TIMEOUT:
            self.request_stop()

    def result_dict(self) -> dict[str, Any]:
        """The result JSON: the verdict plus the run's counters."""
        truth = self.vehicle.state
        pose = self.judge.pose(self.clock.now_s)
        st = self.autopilot.status(self.clock.now_s)
        out: dict[str, Any] = self.result.to_dict() if self.result is not None else {}
        out["misses_before"] = [m.to_dict() for m in self.judge.misses
                                if m is not self.result]
        out.update({
            "scenario": self.scenario.name,
            "emulator_version": __version__,
            "ardusub_version": self.sim.ardusub_version,
            "seed": self.sim.seed,
            "speedup": self.options.speedup,
            "final_position_ned_m": list(truth.position_ned_m),
            "true_dock_position_ned_m": [float(x) for x in pose.mouth_ned_m],
            "armed": st.armed,
            "mode": st.mode.name,
            "setpoints_accepted": st.setpoints_accepted,
            "setpoints_dropped": st.setpoints_dropped,
            "beacon_reports": self.beacon.sent,
            "beacon_dropouts": self.beacon.dropped,
            "faults": {"dropped_in": self.faults.counters.dropped_in,
                       "dropped_out": self.faults.counters.dropped_out,
                       "blacked_out": self.faults.counters.blacked_out,
                       "drawn_in": self.faults.counters.drawn_in,
                       "drawn_out": self.faults.counters.drawn_out},
            "links": [link.stats() for link in self.links],
            "clock_lag_events": self.clock.lag_events,
        })
        return out

    # ------------------------------------------------------------------ telemetry
    def _broadcast(self, msg: Any, now: float) -> None:
        if msg is None:
            return
        for link in self.links:
            link.send(msg, now)

    def _snapshot(self, now: float, truth: TruthState, status: AutopilotStatus) -> Snapshot:
        sim = self.sim
        return Snapshot(now, truth, status, self.faults.noisy_position(truth.position_ned_m),
                        sim.origin_lat_deg, sim.origin_lon_deg, sim.origin_alt_m,
                        self._unix0 + now)

    def _telemetry(self, now: float, truth: TruthState, status: AutopilotStatus) -> None:
        snap: Snapshot | None = None
        for link in self.links:
            for msg_id in link.schedule.due(now):
                snap = snap or self._snapshot(now, truth, status)
                msg = build(link.mav, msg_id, snap)
                if msg is not None:
                    link.send(msg, now)
        if self.links:
            report = self.beacon.report(now, self.judge.pose(now), truth.position_ned_m)
            if report is not None:
                msg = report.encode(self.links[0].mav)
                for link in self.links:
                    saved = link.mav.srcComponent
                    link.mav.srcComponent = self.sim.beacon.component_id
                    try:
                        link.send(msg, now)
                    finally:
                        link.mav.srcComponent = saved

    # ------------------------------------------------------------------ inbound
    def _for_us(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.sim.system_id) and tc in (0, self.sim.component_id)

    def _ack(self, link: Link, msg: Any, command: int, result: MavResult, now: float) -> None:
        link.send(link.mav.command_ack_encode(command, int(result), 0, 0, msg.get_srcSystem(),
                                              msg.get_srcComponent()), now)

    def _handle(self, link: Link, msg: Any, now: float) -> None:
        kind = msg.get_type()
        truth = self.vehicle.state
        ap = self.autopilot
        if kind == "HEARTBEAT":
            if msg.get_srcSystem() != self.sim.system_id or msg.get_srcComponent() != \
                    self.sim.component_id:
                ap.handle_heartbeat(msg.get_srcSystem(), now)
        elif not self._for_us(msg):
            return
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            cmd = (CommandLong.from_mavlink(msg) if kind == "COMMAND_LONG" else CommandLong(
                int(msg.command), (float(msg.param1), float(msg.param2), float(msg.param3),
                                   float(msg.param4), float(msg.x), float(msg.y),
                                   float(msg.z))))
            self._command(link, msg, cmd, now, truth)
        elif kind == "SET_MODE":
            result = ap.handle_set_mode(int(msg.base_mode), int(msg.custom_mode), now, truth)
            self._ack(link, msg, MSG_ID_SET_MODE, result, now)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            ap.handle_setpoint(PositionTarget.from_mavlink(msg), now, truth)
        elif kind == "REQUEST_DATA_STREAM":
            link.schedule.request_data_stream(int(msg.req_stream_id), int(msg.req_message_rate),
                                              bool(msg.start_stop), now)

    def _command(self, link: Link, msg: Any, cmd: CommandLong, now: float,
                 truth: TruthState) -> None:
        log.debug("t=%.2f %s: command %d %s", now, link.url, cmd.command, cmd.params[:2])
        follow_up = None
        if cmd.command == MAV_CMD_SET_MESSAGE_INTERVAL:
            result = link.schedule.set_interval_us(int(cmd.params[0]), cmd.params[1], now)
        elif cmd.command == MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(cmd.params[0])
            if msg_id in BUILDERS:
                snap = self._snapshot(now, truth, self.autopilot.status(now))
                follow_up = build(link.mav, msg_id, snap)
            result = MavResult.ACCEPTED if follow_up is not None else MavResult.FAILED
        else:
            result = self.autopilot.handle_command(cmd, now, truth)
        self._ack(link, msg, cmd.command, result, now)
        if follow_up is not None:
            link.send(follow_up, now)
        for severity, text in self.autopilot.take_texts():
            self._broadcast(statustext(link.mav, severity, text), now)


def install_signal_handlers(emulator: Emulator) -> None:
    """SIGINT and SIGTERM stop the loop cleanly (links closed, result kept)."""
    def _stop(_signum: int, _frame: FrameType | None) -> None:
        emulator.request_stop()

    signal.signal(signal.SIGINT, _stop)
    signal.signal(signal.SIGTERM, _stop)
