"""The onboard daemon: the thin shell around the pure guidance.

One loop: ``link.poll`` -> decoded events -> :meth:`Guidance.step` -> execute the actions
(setpoints, mode and arming requests, plan requests, log records). Plans are computed in a
worker thread, so a replan never stalls the stream: the old plan (or the coast line) keeps
streaming until the new one is handed back. Everything is recorded in the session log: raw
frames both ways (link hooks), the vehicle state the guidance used, every plan, setpoint,
state change, event, dock estimate and the link counters.

Signals: SIGINT and SIGTERM set a flag the loop checks; the loop then stops streaming,
sends one hold setpoint (when the vehicle is in GUIDED and armed), closes the log and the
link and returns exit code 0. Exit codes: 0 docked or stopped by a signal, 3 no feasible
plan (nothing was streamed), 4 gave up (retries spent, or ``max_time_s`` reached). The max
time is the guidance's to act on (:attr:`GuidanceConfig.max_time_s`): like any other way
into ``failed`` it logs the state change and sends one hold setpoint first when anything
was streamed.
"""

from __future__ import annotations

import logging
import math
import signal
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

from companion import __version__
from companion.config import Scenario, Vec3
from companion.connection import check_link_settings, connect
from companion.errors import LinkSettingError
from companion.guidance import Guidance
from companion.guidance_checks import NO_TELEMETRY
from companion.guidance_types import (
    FINAL_STATES,
    STREAMING_STATES,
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
)
from companion.link import Link
from companion.plan_worker import PlanWorker
from companion.planner import PlanResult
from companion.scenario_files import beside_config
from companion.session_log import SessionLog
from companion.setpoint import Setpoint
from companion.signing import SigningKeyError
from companion.telemetry import LandingTarget, StatusText, VehicleState

log = logging.getLogger(__name__)

POLL_MAX_WAIT_S = 0.02
POLL_MAX_MESSAGES = 16  # small batches: a setpoint due is never behind a long burst
# the interpreter hands the lock between threads every 5 ms by default: with the log writer
# busy, the loop could wait that long to send a setpoint due (a period is 5 ms at 20x)
SWITCH_INTERVAL_S = 0.001
STATS_PERIOD_WALL_S = 1.0
Listener = Callable[[str, dict[str, Any]], None]


@dataclass(frozen=True, slots=True)
class DaemonOptions:
    url: str
    log_dir: Path | None = None
    auto_start: bool = False
    max_time_s: float | None = None  # seconds into the run; then the guidance gives up (4)
    signing_key_file: str = ""  # overrides [companion].signing_key_file
    socket_buffer_bytes: int = 4 << 20


@dataclass(frozen=True, slots=True)
class DaemonResult:
    exit_code: int
    state: GuidanceState
    reason: str
    log_path: Path | None
    frames_in: int
    frames_out: int
    setpoints_sent: int
    bad_data: int
    log_error: str = ""  # what stopped the session log's writing (a full disk), if anything


def check_companion_files(scenario: Scenario) -> None:
    """What the daemon refuses before it opens anything, for a command that starts one
    later (the demo, a two-process campaign): the companion's signing key, read. Raises
    ``LinkSettingError``."""
    Daemon(scenario, DaemonOptions(url="udpin:127.0.0.1:0")).check_settings()


class Daemon:
    """Connects, runs the guidance until a final state, a signal or ``max_time_s``."""

    def __init__(self, scenario: Scenario, options: DaemonOptions,
                 listener: Listener | None = None) -> None:
        self.scenario = scenario
        self.options = options
        self.listener = listener
        self.guidance = Guidance(GuidanceConfig.from_scenario(
            scenario, auto_start=options.auto_start, max_time_s=options.max_time_s))
        self.counts: Counter[str] = Counter()
        self._stop = threading.Event()
        self._slog: SessionLog | None = None
        self._link: Link | None = None
        self._blackouts = 0
        self._last_t = 0.0
        self._dock_ned_m: Vec3 | None = None  # the latest dock estimate the guidance logged
        self._plan_docks: dict[int, Vec3 | None] = {}  # request id -> the estimate then
        self.memory: Memory = self.guidance.initial()
        self.preflight: PlanResult | None = None
        self.latency_ns: list[int] = []  # telemetry-in to setpoint-out, per setpoint

    # ------------------------------------------------------------------ control
    def request_stop(self) -> None:
        self._stop.set()

    def install_signal_handlers(self) -> None:
        def _stop(_signum: int, _frame: FrameType | None) -> None:
            self._stop.set()

        signal.signal(signal.SIGINT, _stop)
        signal.signal(signal.SIGTERM, _stop)

    def _tell(self, kind: str, **data: Any) -> None:
        if self.listener is not None:
            self.listener(kind, data)

    # ------------------------------------------------------------------ set-up
    def _signing_key_path(self) -> str | None:
        """--signing-key is a path as the shell gave it; [companion].signing_key_file is
        relative to the config file's folder."""
        if self.options.signing_key_file:
            return self.options.signing_key_file
        c = self.scenario.companion
        return str(beside_config(self.scenario, c.signing_key_file)) if c.signing_key_file \
            else None

    def check_settings(self) -> None:
        """What :meth:`run` refuses before it opens or writes anything: the link's URL and
        system id, the signing key (read). Raises ``LinkSettingError``, naming the config
        file and ``[companion].signing_key_file`` for a bad key file the config names."""
        c = self.scenario.companion
        try:
            check_link_settings(self.options.url, system_id=c.system_id,
                                signing_key_path=self._signing_key_path(),
                                signing_required=c.signing_required)
        except SigningKeyError as exc:
            if exc.path is None or self.options.signing_key_file:  # not the config's
                raise
            raise LinkSettingError(f"{self.scenario.source_path}: [companion].signing_key_file: "
                                   f"{exc.path}: {exc.problem}") from None

    def _open(self) -> tuple[Link, SessionLog | None]:
        c = self.scenario.companion
        key = self._signing_key_path()
        # bad input is refused before the session log is made: nothing is written for it
        self.check_settings()
        slog = None
        if self.options.log_dir is not None:
            slog = SessionLog.open(self.options.log_dir, self.scenario.name, self.scenario.text,
                                   __version__, {"url": self.options.url,
                                                 "component": "191",
                                                 "system": str(c.system_id or "learnt")})
        try:
            link = connect(self.options.url, system_id=c.system_id,
                           signing_key_path=key,
                           signing_required=c.signing_required,
                           on_frame_in=self._frame_in, on_frame_out=self._frame_out)
        except BaseException as exc:
            if slog is not None:  # the log says why the session ended (no vehicle time yet)
                slog.event(0.0, "error", str(exc) or type(exc).__name__)
                slog.close()
            raise
        port = getattr(link.connection, "port", None)
        if port is not None and hasattr(port, "setsockopt"):
            import socket  # noqa: PLC0415

            try:
                port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF,
                                self.options.socket_buffer_bytes)
            except OSError:
                log.debug("cannot enlarge the socket buffer")
        if slog is not None:
            d, sc = self.scenario.dock, self.scenario
            slog.scene(d.position_ned_m, d.yaw_rad, d.pitch_rad, d.length_m, d.mouth_radius_m,
                       d.throat_radius_m, [(z.center_ned_m, z.radius_m) for z in sc.no_fly])
        return link, slog

    def _frame_in(self, frame: bytes, wall_ns: int) -> None:
        self.counts["/mavlink/in"] += 1
        if self._slog is not None:
            self._slog.mavlink_in(frame, wall_ns)

    def _frame_out(self, frame: bytes, wall_ns: int) -> None:
        self.counts["/mavlink/out"] += 1
        if self._slog is not None:
            self._slog.mavlink_out(frame, wall_ns)

    # ------------------------------------------------------------------ the loop
    def run(self) -> DaemonResult:
        planner = PlanWorker()
        self.preflight = planner.preflight(self.guidance.config.problem)
        self.memory = self.guidance.initial(self.preflight)
        if self.preflight.feasible:
            log.info("preflight plan feasible: %.1f s to the mouth (planned in %.2f s)",
                     self.preflight.flight_time_s, self.preflight.wall_time_s)
        try:
            link, slog = self._open()
        except BaseException:
            planner.close()
            raise
        self._link, self._slog = link, slog
        self._tell("ready", log_path=str(slog.path) if slog is not None else "")
        g = self.guidance
        next_stats = time.monotonic()
        code = 0
        preflight_logged = False
        switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        try:
            if not self.preflight.feasible:  # the log shows the plan that stopped the run
                self._log_plan(RequestPlan(0, g.config.problem, None, "preflight", 0.0),
                               self.preflight)
            while not self._stop.is_set():
                wait = self._wait_s()
                events = link.poll(max_messages=POLL_MAX_MESSAGES, timeout_s=wait)
                t_in = time.perf_counter_ns()
                inputs = self._inputs(events)
                for req, result in planner.done():
                    self._log_plan(req, result)
                    inputs.append(PlanDone(req.request_id, result))
                self.memory, actions = g.step(self.memory, time.monotonic(), inputs)
                self._execute(actions, planner, t_in)
                ref = self.memory.reference
                if not preflight_logged and ref is not None and ref.plan is self.preflight:
                    preflight_logged = True
                    self._log_plan(RequestPlan(0, self.guidance.config.problem, None,
                                               "preflight", ref.t0_s), self.preflight)
                if time.monotonic() >= next_stats:
                    next_stats = time.monotonic() + STATS_PERIOD_WALL_S
                    self._stats()
                if self.memory.state in FINAL_STATES:  # the max time too: the guidance's
                    code = self.memory.exit_code or 0
                    break
            else:
                self._shutdown_hold()
        finally:
            sys.setswitchinterval(switch_interval)
            planner.close()
            self._stats()
            link.close()
            if slog is not None:
                slog.close()
        st = link.stats()
        return DaemonResult(code, self.memory.state, self.memory.reason,
                            slog.path if slog is not None else None, st.frames_in,
                            st.frames_out, st.setpoints_sent, st.bad_data,
                            str(slog.error or "") if slog is not None else "")

    def _wait_s(self) -> float:
        m = self.memory
        if m.state not in STREAMING_STATES:
            return POLL_MAX_WAIT_S
        ahead = (m.next_setpoint_t_s - m.clock.now_t_boot_s) / max(m.clock.rate, 1e-3)
        return min(max(ahead, 0.0), POLL_MAX_WAIT_S)

    def _inputs(self, events: list[Any]) -> list[GuidanceInput]:
        out: list[GuidanceInput] = []
        for ev in events:
            if isinstance(ev, VehicleState):
                out.append(Telemetry(ev))
                self._last_t = ev.t_boot_s
                if self._slog is not None:
                    self._slog.vehicle_state(ev.t_boot_s, ev.position_ned_m, ev.velocity_ned_mps,
                                             ev.roll_rad, ev.pitch_rad, ev.yaw_rad,
                                             ev.yaw_rate_rad_s, ev.mode_name, ev.armed,
                                             ev.position_t_boot_s, ev.attitude_t_boot_s)
            elif isinstance(ev, LandingTarget):
                out.append(DockSeen(ev.t_boot_s, ev.position_ned_m))
            elif isinstance(ev, StatusText):
                out.append(StatusSeen(ev.text))
                self._event(ev.level, f"autopilot says: {ev.text}", name="autopilot")
                self._tell("statustext", text=ev.text)
        return out

    def _execute(self, actions: list[Any], planner: PlanWorker, t_in_ns: int) -> None:
        link = self._link
        assert link is not None
        for a in actions:
            if isinstance(a, SendSetpoint):
                self._send_setpoint(a.setpoint)
                self.latency_ns.append(time.perf_counter_ns() - t_in_ns)
            elif isinstance(a, RequestPlan):
                st = a.problem.start
                self._event("info", f"plan requested ({a.trigger}) from "
                            f"{[round(x, 2) for x in st.position_ned_m]} at "
                            f"{[round(x, 2) for x in st.velocity_ned_mps]} m/s, yaw "
                            f"{math.degrees(st.yaw_rad):.1f} deg, for t = {a.t_start_s:.1f} s")
                self._plan_docks[a.request_id] = self._dock_ned_m
                planner.submit(a)
            elif isinstance(a, SetMode):
                link.request_mode(a.custom_mode)
            elif isinstance(a, Arm):
                link.request_arm(True)
            elif isinstance(a, StateChanged):
                if a.state == GuidanceState.LINK_LOST and a.reason.startswith(NO_TELEMETRY):
                    self._blackouts += 1  # the link's silence, not the position's alone
                log.info("%s -> %s: %s", a.previous, a.state, a.reason)
                if self._slog is not None:
                    self._slog.guidance_state(a.t_boot_s, a.state.value, a.previous.value,
                                              a.reason)
                self._tell("state", t_boot_s=a.t_boot_s, state=a.state.value,
                           previous=a.previous.value, reason=a.reason)
            elif isinstance(a, LogEvent):
                self._event(a.level, a.message, a.t_boot_s)
            elif isinstance(a, DockEstimate):
                self._dock_ned_m = a.position_ned_m
                if self._slog is not None:
                    self._slog.dock_estimate(a.t_boot_s, a.position_ned_m, a.source)

    def _send_setpoint(self, sp: Setpoint) -> None:
        link = self._link
        assert link is not None
        if not link.send_setpoint(sp):
            return
        self.counts["setpoints"] += 1
        if self._slog is not None:
            self._slog.setpoint(sp.t_boot_s, sp.position_ned_m,
                                sp.velocity_ned_mps or (0.0, 0.0, 0.0), sp.accel_ned_mps2,
                                sp.yaw_rad or 0.0, sp.yaw_rate_rad_s, sp.type_mask, sp.frame)
        v = self.memory.vehicle
        if v is not None:
            self._tell("setpoint", t_boot_s=sp.t_boot_s, position_ned_m=v.position_ned_m)

    def _event(self, level: str, message: str, t_boot_s: float | None = None, *,
               name: str = "companion") -> None:
        """An event: to the Python logger and to ``/log`` as said by ``name`` (the
        companion, or the autopilot for its STATUSTEXT)."""
        getattr(log, {"debug": "debug", "warning": "warning", "error": "error",
                      "fatal": "critical"}.get(level, "info"))(message)
        if self._slog is not None:
            self._slog.event(self._last_t if t_boot_s is None else t_boot_s, level, message,
                             name=name)

    def _log_plan(self, req: RequestPlan, r: PlanResult) -> None:
        self._tell("plan", trigger=req.trigger, feasible=r.feasible, message=r.message,
                   flight_time_s=r.flight_time_s, wall_time_s=r.wall_time_s)
        if self._slog is None:
            return
        tr = r.trajectory
        traj: dict[str, Any] = {k: [] for k in ("t_s", "position_ned_m", "velocity_ned_mps",
                                                "yaw_rad", "pitch_rad", "yaw_rate_rad_s",
                                                "body_velocity_mps")}
        if tr is not None:
            traj = {"t_s": tr.t_s + req.t_start_s, "position_ned_m": tr.position_ned_m,
                    "velocity_ned_mps": tr.velocity_ned_mps, "yaw_rad": tr.yaw_rad,
                    "pitch_rad": tr.pitch_rad, "yaw_rate_rad_s": tr.yaw_rate_rad_s,
                    "body_velocity_mps": tr.body_velocity_mps}
        self._slog.plan(req.t_start_s, req.trigger, r.status.value, r.solver, r.flight_time_s,
                        r.path_length_m, r.cost, r.evaluations, r.iterations, r.wall_time_s,
                        r.violations, traj, dock_estimate_ned_m=self._plan_docks.pop(
                            req.request_id, None))

    def _stats(self) -> None:
        link = self._link
        if link is None or self._slog is None:
            return
        st = link.stats()
        self._slog.link_stats(self._last_t, st.frames_in, st.bad_data, st.rejected_signatures,
                              self._blackouts)

    def _shutdown_hold(self) -> None:
        """Stopped by a signal: one hold setpoint where the vehicle is, if it is guided."""
        v = self.memory.vehicle
        if v is None or not (v.armed and v.custom_mode == 4):
            self._event("info", "stop requested: the vehicle is not guided and armed: no "
                                "hold sent")
            return
        self._event("info", "stop requested: holding position and stopping the stream")
        t = max(self.memory.clock.now_t_boot_s, v.t_boot_s)
        if not math.isfinite(t):
            t = v.t_boot_s
        self._send_setpoint(Setpoint.hold(v.position_ned_m, v.yaw_rad, t))
