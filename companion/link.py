"""The companion's MAVLink link: identity, heartbeat, telemetry in, setpoints and commands out.

Non-blocking: :meth:`Link.poll` reads whatever is queued (waiting at most ``timeout_s``),
decodes it and does the link's timed duties (its own heartbeat, command retries, message
interval requests); it returns the events in arrival order. Nothing else reads the socket.

Identity (``companion.identity``): the system id is configured, or learnt from the first
autopilot heartbeat; until then heartbeats go out as ``provisional_system_id`` (a udpout
peer hears from us only if we send).

Clocks: the heartbeat runs at 1 Hz of vehicle time (the autopilot's ``time_boot_ms``), on the
wall clock while no vehicle time has arrived for ``vehicle_time_stale_s``. Command retries
run on the wall clock. ``monotonic_ns`` (timers) and ``wall_time_ns`` (frame hook stamps) can
be injected.

Raw frames: ``on_frame_in(frame, wall_time_ns)`` gets every frame that parsed (from any
source, before any filtering), ``on_frame_out`` every frame sent, both as the exact bytes
on the wire; ``on_bad_data(data, wall_time_ns, reason)`` gets what did not parse.
"""

from __future__ import annotations

import logging
import os
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

os.environ["MAVLINK20"] = "1"

from companion.commands import (
    MAV_CMD_SET_MESSAGE_INTERVAL,
    CommandOutcome,
    CommandRetryPolicy,
    CommandSender,
)
from companion.decoder import DecoderLimits, TelemetryDecoder
from companion.errors import LinkError
from companion.framing import FrameReader
from companion.heartbeat import HeartbeatSchedule
from companion.identity import (
    AUTOPILOT_COMPONENT_ID,
    COMPANION_COMPONENT_ID,
    MAV_AUTOPILOT_INVALID,
    MAV_STATE_ACTIVE,
    MAV_TYPE_ONBOARD_CONTROLLER,
    is_autopilot_heartbeat,
)
from companion.link_events import LinkEvent, LinkStats, VehicleIdentified, VehicleRebooted
from companion.setpoint import Setpoint
from companion.signing import SigningConfig, apply_signing, signing_timestamp_now
from companion.streams import DEFAULT_STREAMS, StreamKeeper, StreamPolicy, StreamRequest
from companion.telemetry import (
    Attitude,
    AutopilotHeartbeat,
    CommandAck,
    LandingTarget,
    LocalPosition,
    SystemTime,
    TelemetryFuser,
)

__all__ = ["Link", "LinkEvent", "LinkStats", "VehicleIdentified", "VehicleRebooted"]

logger = logging.getLogger(__name__)

_AUTOPILOT_CLOCK_TYPES = frozenset(
    {"ATTITUDE", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "SYSTEM_TIME"}
)
_ANY_COMPONENT_TYPES = frozenset({"LANDING_TARGET", "STATUSTEXT"})
_SIGNING_REFRESH_NS = 5_000_000_000

FrameHook = Callable[[bytes, int], None]
BadDataHook = Callable[[bytes, int, str], None]


class Link:
    """The companion's side of one MAVLink connection (see the module docstring)."""

    def __init__(
        self,
        connection: Any,
        *,
        system_id: int = 0,
        provisional_system_id: int = 1,
        autopilot_component_id: int = AUTOPILOT_COMPONENT_ID,
        signing: SigningConfig | None = None,
        streams: tuple[StreamRequest, ...] = DEFAULT_STREAMS,
        stream_policy: StreamPolicy | None = None,
        command_policy: CommandRetryPolicy | None = None,
        decoder_limits: DecoderLimits | None = None,
        on_frame_in: FrameHook | None = None,
        on_frame_out: FrameHook | None = None,
        on_bad_data: BadDataHook | None = None,
        monotonic_ns: Callable[[], int] = time.monotonic_ns,
        wall_time_ns: Callable[[], int] = time.time_ns,
        heartbeat_period_s: float = 1.0,
        vehicle_time_stale_s: float = 2.0,
    ) -> None:
        for name, sid in (("system_id", system_id), ("provisional_system_id",
                                                     provisional_system_id)):
            if not 0 <= sid <= 254 or (name == "provisional_system_id" and sid == 0):
                raise LinkError(f"{name} must be 1..254 (255 is the ground station), got {sid}")
        self._conn = connection
        self._system_id: int | None = system_id or None
        self._identified = False
        self._autopilot_comp = autopilot_component_id
        conn_mav = connection.mav
        conn_mav.srcSystem = system_id or provisional_system_id
        conn_mav.srcComponent = COMPANION_COMPONENT_ID
        self._reader = FrameReader(connection)
        self.on_frame_in = on_frame_in
        self.on_frame_out = on_frame_out
        self.on_bad_data = on_bad_data
        self._monotonic_ns = monotonic_ns
        self._wall_time_ns = wall_time_ns
        self._stale_ns = int(vehicle_time_stale_s * 1e9)
        self._decoder = TelemetryDecoder(decoder_limits)
        self._fuser = TelemetryFuser()
        self._commands = CommandSender(command_policy)
        self._streams = StreamKeeper(streams, stream_policy)
        self._counts: Counter[str] = Counter()
        self._by_type: Counter[str] = Counter()
        self._pending_events: list[LinkEvent] = []
        self._vehicle_t_s: float | None = None
        self._vehicle_t_wall_ns = 0
        self._heartbeat = HeartbeatSchedule(heartbeat_period_s)
        self._autopilot_hb_wall_ns: int | None = None
        self._signing = signing
        self._signing_refresh_ns = monotonic_ns()
        self._closed = False
        if signing is not None:
            apply_signing(connection, signing)

    # -- identity and clocks -------------------------------------------------------------
    @property
    def connection(self) -> Any:
        """The pymavlink connection (read only the attributes; do not read its socket)."""
        return self._conn

    @property
    def system_id(self) -> int | None:
        """The vehicle's (and so the companion's) system id, once configured or learnt."""
        return self._system_id

    @property
    def component_id(self) -> int:
        return COMPANION_COMPONENT_ID

    @property
    def identified(self) -> bool:
        """True once a heartbeat of the autopilot has arrived."""
        return self._identified

    @property
    def vehicle_time_s(self) -> float | None:
        """The newest autopilot ``time_boot_ms`` in seconds (None before any)."""
        return self._vehicle_t_s

    @property
    def local_address(self) -> tuple[str, int] | None:
        """The local socket address of a UDP/TCP link (useful with port 0)."""
        port = getattr(self._conn, "port", None)
        try:
            return port.getsockname() if port is not None else None
        except (OSError, AttributeError):
            return None

    def vehicle_time_fresh(self) -> bool:
        """True when vehicle time arrived within ``vehicle_time_stale_s`` of wall time."""
        return self._vehicle_t_s is not None and (
            self._monotonic_ns() - self._vehicle_t_wall_ns < self._stale_ns
        )

    def seconds_since_autopilot_heartbeat(self) -> float | None:
        """Wall seconds since the last autopilot heartbeat (link-loss detection)."""
        if self._autopilot_hb_wall_ns is None:
            return None
        return (self._monotonic_ns() - self._autopilot_hb_wall_ns) * 1e-9

    # -- polling --------------------------------------------------------------------------
    def poll(self, max_messages: int = 256, timeout_s: float = 0.0) -> list[LinkEvent]:
        """Read up to ``max_messages`` frames (waiting up to ``timeout_s`` for the first,
        and reading no more once ``timeout_s`` has passed, so that whatever the caller has
        due then is not kept waiting behind a burst), decode them, do the timed duties, and
        return the events in order."""
        if self._closed:
            raise LinkError("link is closed")
        events, self._pending_events = self._pending_events, []
        deadline = time.monotonic() + timeout_s
        for i in range(max_messages):
            if i and time.monotonic() >= deadline:
                break
            msg = self._read_one()
            if msg is None and i == 0 and timeout_s > 0 and self._conn.select(timeout_s):
                msg = self._read_one()
            if msg is None:
                break
            self._handle(msg, events)
        self._duties(events)
        return events

    def _read_one(self) -> Any | None:
        try:
            return self._reader.read()
        except OSError as exc:
            self._counts["read_errors"] += 1
            logger.debug("read error: %s", exc)
            return None

    def _bad_data(self, data: bytes, reason: str) -> None:
        if "signature" in reason:
            self._counts["rejected_signatures"] += 1
        else:
            self._counts["bad_data"] += 1
        if self.on_bad_data is not None:
            self.on_bad_data(data, self._wall_time_ns(), reason)

    def _handle(self, msg: Any, events: list[LinkEvent]) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self._bad_data(bytes(msg.get_msgbuf()), str(msg.reason))
            return
        self._counts["frames_in"] += 1
        self._by_type[kind] += 1
        if self.on_frame_in is not None:
            self.on_frame_in(bytes(msg.get_msgbuf()), self._wall_time_ns())
        if msg.get_msgId() < 0:
            self._counts["unknown_messages"] += 1
            return
        if self._signing is not None and not msg.get_signed():
            self._counts["unsigned_accepted"] += 1
        src_sys, src_comp = msg.get_srcSystem(), msg.get_srcComponent()
        if kind == "HEARTBEAT":
            self._handle_heartbeat(msg, events)
            return
        if not self._identified or src_sys != self._system_id or (
            kind not in _ANY_COMPONENT_TYPES and src_comp != self._autopilot_comp
        ):
            self._counts["ignored_frames"] += 1
            return
        reboots = self._decoder.reboots
        sample = self._decoder.decode(msg)
        if self._decoder.reboots != reboots:
            self._on_reboot(events)
        if sample is None:
            return
        if isinstance(sample, CommandAck):
            if sample.target_system not in (0, self._system_id) or (
                sample.target_component not in (0, COMPANION_COMPONENT_ID)
            ):
                self._counts["ignored_frames"] += 1
                return
            events.append(sample)
            events.extend(self._commands.on_ack(sample, self._monotonic_ns()))
            return
        if kind in _AUTOPILOT_CLOCK_TYPES:
            self._vehicle_t_s = self._decoder.latest_t_boot_s
            self._vehicle_t_wall_ns = self._monotonic_ns()
        if isinstance(sample, Attitude | LocalPosition | SystemTime | LandingTarget):
            self._streams.observe(kind, sample.t_boot_s)
        events.append(sample)
        state = self._fuser.update(sample)
        if state is not None:
            events.append(state)

    def _handle_heartbeat(self, msg: Any, events: list[LinkEvent]) -> None:
        if not is_autopilot_heartbeat(msg, self._autopilot_comp, self._system_id):
            self._counts["ignored_frames"] += 1
            return
        if not self._identified:
            self._identified = True
            self._system_id = msg.get_srcSystem()
            self._conn.mav.srcSystem = self._system_id
            self._streams.reset()
            logger.info("autopilot found: system %d component %d", self._system_id,
                        msg.get_srcComponent())
            events.append(VehicleIdentified(self._system_id, msg.get_srcComponent(),
                                            int(msg.type), int(msg.autopilot)))
        heartbeat = self._decoder.decode(msg)
        assert isinstance(heartbeat, AutopilotHeartbeat)
        self._autopilot_hb_wall_ns = self._monotonic_ns()
        events.append(heartbeat)
        events.extend(self._commands.on_heartbeat(heartbeat))
        state = self._fuser.update(heartbeat)
        if state is not None:
            events.append(state)

    def _on_reboot(self, events: list[LinkEvent]) -> None:
        self._fuser.reset()
        self._streams.reset()
        self._heartbeat.restart()
        t = self._decoder.latest_t_boot_s
        logger.warning("autopilot rebooted (vehicle time back to %s s)", t)
        events.append(VehicleRebooted(t if t is not None else 0.0, self._decoder.reboots))

    # -- timed duties -------------------------------------------------------------------------
    def _duties(self, events: list[LinkEvent]) -> None:
        now = self._monotonic_ns()
        if self._signing is not None and now - self._signing_refresh_ns >= _SIGNING_REFRESH_NS:
            self._signing_refresh_ns = now
            sig = self._conn.mav.signing
            sig.timestamp = max(sig.timestamp, signing_timestamp_now())
        fresh = self.vehicle_time_fresh()
        self._heartbeat_duty(now, self._vehicle_t_s if fresh else None)
        if self._identified and self._system_id is not None:
            for cmd in self._commands.due(now):
                self._send_command_long(cmd.command, cmd.confirmation, cmd.params)
                self._counts["commands_sent"] += 1
            for req in self._streams.due(self._vehicle_t_s if fresh else None, now):
                self._send_command_long(
                    MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                    (float(req.message_id), float(req.interval_us), 0, 0, 0, 0, 0),
                )
                self._counts["interval_requests_sent"] += 1
        events.extend(self._commands.tick(now))

    def _heartbeat_duty(self, now_ns: int, vehicle_t: float | None) -> None:
        if not self._heartbeat.due(now_ns, vehicle_t):
            return
        self.send(self._conn.mav.heartbeat_encode(
            MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE))
        self._counts["heartbeats_sent"] += 1

    # -- sending ---------------------------------------------------------------------------
    def send(self, msg: Any) -> bytes:
        """Pack (and sign) ``msg``, write it, hand the frame to ``on_frame_out``; the frame."""
        if self._closed:
            raise LinkError("link is closed")
        self._conn.mav.send(msg)
        frame = bytes(msg.get_msgbuf())
        self._counts["frames_out"] += 1
        self._counts["bytes_out"] += len(frame)
        if self.on_frame_out is not None:
            self.on_frame_out(frame, self._wall_time_ns())
        return frame

    def _send_command_long(self, command: int, confirmation: int,
                           params: tuple[float, ...]) -> None:
        assert self._system_id is not None
        self.send(self._conn.mav.command_long_encode(
            self._system_id, self._autopilot_comp, command, confirmation, *params))

    def send_setpoint(self, setpoint: Setpoint) -> bool:
        """Send a SET_POSITION_TARGET_LOCAL_NED to the autopilot; False (not sent) until the
        vehicle is identified. No ACK exists for setpoints."""
        if not self._identified or self._system_id is None:
            return False
        self.send(setpoint.encode(self._conn.mav, self._system_id, self._autopilot_comp))
        self._counts["setpoints_sent"] += 1
        return True

    def _queue(self, result: tuple[int, list[CommandOutcome]]) -> int:
        rid, superseded = result
        self._pending_events.extend(superseded)
        return rid

    def request_mode(self, custom_mode: int) -> int:
        """Ask for a flight mode (ArduSub number); the outcome arrives from :meth:`poll`.
        Returns the request id. Sent once the vehicle is identified."""
        return self._queue(self._commands.request_mode(custom_mode))

    def request_arm(self, arm: bool = True, *, force: bool = False) -> int:
        """Ask to arm (or disarm); the outcome arrives from :meth:`poll`."""
        return self._queue(self._commands.request_arm(arm, force=force))

    def send_command(self, command: int, params: tuple[float, ...] = (), *,
                     label: str = "") -> int:
        """Any COMMAND_LONG with retries; its outcome (ACCEPTED on ACK) arrives from poll."""
        return self._queue(self._commands.request(command, params, label=label))

    # -- stats and closing ---------------------------------------------------------------------
    def stats(self) -> LinkStats:
        return LinkStats.from_counts(
            self._counts, self._by_type, bytes_in=int(self._conn.mav.total_bytes_received),
            decoder=self._decoder.stats(), stream_rates_hz=self._streams.rates_hz(
                self._vehicle_t_s), system_id=self._system_id, vehicle_time_s=self._vehicle_t_s)

    def close(self) -> None:
        """Close the connection; idempotent."""
        if self._closed:
            return
        self._closed = True
        self._commands.cancel_all()
        try:
            self._conn.close()
        except OSError as exc:
            logger.debug("close: %s", exc)

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
