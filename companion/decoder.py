"""Decode pymavlink messages into telemetry samples, once, dropping impossible values.

The decoder is the validation boundary for everything the autopilot says: a sample with a
NaN or infinite field, an angle or position out of range, an absurd speed or a
``time_boot_ms`` that goes backwards for its message type is dropped and counted, never
passed on. A vehicle reboot (time going back and then running forward again for
``reboot_confirm_samples`` samples of one type) is accepted and counted.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from companion.telemetry import (
    Attitude,
    AutopilotHeartbeat,
    CommandAck,
    GlobalPosition,
    LandingTarget,
    LocalPosition,
    StatusText,
    SystemTime,
    TelemetrySample,
    ardusub_mode_name,
)

_LOG = logging.getLogger(__name__)
MAV_FRAME_LOCAL_NED = 1
_BOOT_TIME_USEC_MAX = 10**14  # ~3 years: larger LANDING_TARGET times are UNIX times


@dataclass(frozen=True, slots=True)
class DecoderLimits:
    """What the decoder accepts. Distances in metres, speeds m/s, rates rad/s, times s."""

    max_horizontal_m: float = 1.0e5
    max_depth_m: float = 1.2e4
    max_altitude_m: float = 1.0e4
    max_speed_mps: float = 30.0
    max_rate_rad_s: float = 30.0
    angle_margin_rad: float = 1.0e-3
    time_backwards_tolerance_s: float = 0.01
    reboot_confirm_samples: int = 3


@dataclass(frozen=True, slots=True)
class DecoderStats:
    """Counters of the decoder. ``dropped_by_type`` pairs a message type with its drops."""

    decoded: int
    dropped_non_finite: int
    dropped_out_of_range: int
    dropped_time_backwards: int
    dropped_unusable: int
    ignored: int
    reboots: int
    dropped_by_type: tuple[tuple[str, int], ...]

    @property
    def dropped(self) -> int:
        return (
            self.dropped_non_finite
            + self.dropped_out_of_range
            + self.dropped_time_backwards
            + self.dropped_unusable
        )


class _Drop(Exception):  # noqa: N818 - internal control flow, never escapes
    def __init__(self, reason: str) -> None:
        self.reason = reason


def _finite(*values: float) -> None:
    if not all(math.isfinite(v) for v in values):
        raise _Drop("non_finite")


def _within(limit: float, *values: float) -> None:
    if any(abs(v) > limit for v in values):
        raise _Drop("out_of_range")


class TelemetryDecoder:
    """Turns a pymavlink message from the autopilot into a sample, or None.

    Feed it only messages from the vehicle (the link filters by source). Messages of other
    types return None and count as ``ignored``.
    """

    def __init__(self, limits: DecoderLimits | None = None) -> None:
        self.limits = limits or DecoderLimits()
        self._last_t: dict[str, float] = {}
        self._reboot_run: dict[str, list[float]] = {}
        self._latest_t_boot_s: float | None = None
        self._counts: Counter[str] = Counter()
        self._drops_by_type: Counter[str] = Counter()
        self._frames_warned: set[int] = set()  # LANDING_TARGET frames said to be unusable

    @property
    def latest_t_boot_s(self) -> float | None:
        """The newest vehicle time any accepted sample carried."""
        return self._latest_t_boot_s

    @property
    def reboots(self) -> int:
        """How many vehicle reboots the decoder has accepted."""
        return self._counts["reboots"]

    def stats(self) -> DecoderStats:
        c = self._counts
        return DecoderStats(
            decoded=c["decoded"],
            dropped_non_finite=c["non_finite"],
            dropped_out_of_range=c["out_of_range"],
            dropped_time_backwards=c["time_backwards"],
            dropped_unusable=c["unusable"],
            ignored=c["ignored"],
            reboots=c["reboots"],
            dropped_by_type=tuple(sorted(self._drops_by_type.items())),
        )

    def decode(self, msg: Any) -> TelemetrySample | None:
        """Decode one message; None when it is of no interest or was dropped (and counted)."""
        kind = msg.get_type()
        handler = _HANDLERS.get(kind)
        if handler is None:
            self._counts["ignored"] += 1
            return None
        try:
            sample = handler(self, msg)
        except _Drop as drop:
            self._counts[drop.reason] += 1
            self._drops_by_type[kind] += 1
            return None
        self._counts["decoded"] += 1
        return sample

    def _check_time(self, kind: str, t_boot_s: float, *, autopilot_clock: bool = True) -> None:
        """Accept ``t_boot_s`` for ``kind`` or raise; detects reboots.

        ``autopilot_clock`` False: the time is another component's (LANDING_TARGET) and
        does not move :attr:`latest_t_boot_s`.
        """
        _finite(t_boot_s)
        last = self._last_t.get(kind)
        if last is not None and t_boot_s < last - self.limits.time_backwards_tolerance_s:
            run = self._reboot_run.setdefault(kind, [])
            if run and t_boot_s < run[-1]:
                run.clear()
            run.append(t_boot_s)
            if len(run) < self.limits.reboot_confirm_samples:
                raise _Drop("time_backwards")
            if autopilot_clock:
                self._counts["reboots"] += 1
                self._last_t.clear()
                self._reboot_run.clear()
                self._latest_t_boot_s = None
            else:
                self._last_t.pop(kind, None)
                self._reboot_run.pop(kind, None)
            last = None
        else:
            self._reboot_run.pop(kind, None)
        self._last_t[kind] = t_boot_s if last is None else max(last, t_boot_s)
        if not autopilot_clock:
            return
        if self._latest_t_boot_s is None or t_boot_s > self._latest_t_boot_s:
            self._latest_t_boot_s = t_boot_s

    def _heartbeat(self, msg: Any) -> AutopilotHeartbeat:
        return AutopilotHeartbeat(
            t_boot_s=self._latest_t_boot_s,
            system_id=msg.get_srcSystem(),
            component_id=msg.get_srcComponent(),
            vehicle_type=int(msg.type),
            autopilot=int(msg.autopilot),
            base_mode=int(msg.base_mode),
            custom_mode=int(msg.custom_mode),
            system_status=int(msg.system_status),
            mode_name=ardusub_mode_name(int(msg.custom_mode)),
            armed=bool(msg.base_mode & 128),
            guided=bool(msg.base_mode & 8),
        )

    def _attitude(self, msg: Any) -> Attitude:
        angles = (msg.roll, msg.pitch, msg.yaw)
        rates = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
        _finite(*angles, *rates)
        margin = self.limits.angle_margin_rad
        _within(math.pi + margin, msg.roll, msg.yaw)
        _within(math.pi / 2 + margin, msg.pitch)
        _within(self.limits.max_rate_rad_s, *rates)
        t = msg.time_boot_ms * 1e-3
        self._check_time("ATTITUDE", t)
        return Attitude(t, *(float(a) for a in angles), *(float(r) for r in rates))

    def _check_position(self, n: float, e: float, d: float) -> None:
        lim = self.limits
        _within(lim.max_horizontal_m, n, e)
        if not -lim.max_altitude_m <= d <= lim.max_depth_m:
            raise _Drop("out_of_range")

    def _check_velocity(self, vn: float, ve: float, vd: float) -> None:
        if math.sqrt(vn * vn + ve * ve + vd * vd) > self.limits.max_speed_mps:
            raise _Drop("out_of_range")

    def _local_position(self, msg: Any) -> LocalPosition:
        pos = (float(msg.x), float(msg.y), float(msg.z))
        vel = (float(msg.vx), float(msg.vy), float(msg.vz))
        _finite(*pos, *vel)
        self._check_position(*pos)
        self._check_velocity(*vel)
        t = msg.time_boot_ms * 1e-3
        self._check_time("LOCAL_POSITION_NED", t)
        return LocalPosition(t, pos, vel)

    def _global_position(self, msg: Any) -> GlobalPosition:
        lat, lon = msg.lat * 1e-7, msg.lon * 1e-7
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
            raise _Drop("out_of_range")
        vel = (msg.vx * 0.01, msg.vy * 0.01, msg.vz * 0.01)
        self._check_velocity(*vel)
        t = msg.time_boot_ms * 1e-3
        self._check_time("GLOBAL_POSITION_INT", t)
        heading = None if msg.hdg == 65535 else math.radians(msg.hdg * 0.01)
        return GlobalPosition(t, lat, lon, msg.alt * 1e-3, msg.relative_alt * 1e-3, vel, heading)

    def _warn_frame(self, msg: Any) -> None:
        """Once per frame: a dock sensor that reports positions in a frame this companion
        does not use (precision-landing sensors often send BODY_FRD) would else be ignored
        with nothing but a count to show for it."""
        frame = int(msg.frame)
        if frame not in self._frames_warned:
            self._frames_warned.add(frame)
            _LOG.warning("LANDING_TARGET from %d:%d in frame %d ignored: only MAV_FRAME_LOCAL_NED "
                         "positions are used (later ones counted as unusable)",
                         msg.get_srcSystem(), msg.get_srcComponent(), frame)

    def _system_time(self, msg: Any) -> SystemTime:
        t = msg.time_boot_ms * 1e-3
        self._check_time("SYSTEM_TIME", t)
        return SystemTime(t, int(msg.time_unix_usec))

    def _landing_target(self, msg: Any) -> LandingTarget:
        if not msg.position_valid or msg.frame != MAV_FRAME_LOCAL_NED:
            if msg.position_valid:
                self._warn_frame(msg)
            raise _Drop("unusable")
        pos = (float(msg.x), float(msg.y), float(msg.z))
        q = tuple(float(v) for v in msg.q)
        _finite(*pos, *q, msg.distance)
        self._check_position(*pos)
        if 0 < msg.time_usec < _BOOT_TIME_USEC_MAX:
            t = msg.time_usec * 1e-6
            self._check_time("LANDING_TARGET", t, autopilot_clock=False)
        elif self._latest_t_boot_s is not None:
            t = self._latest_t_boot_s
        else:
            raise _Drop("unusable")
        norm = math.sqrt(sum(v * v for v in q))
        orientation = None
        if abs(norm - 1.0) < 1e-3:
            orientation = (q[0], q[1], q[2], q[3])
        return LandingTarget(
            t_boot_s=t,
            system_id=msg.get_srcSystem(),
            component_id=msg.get_srcComponent(),
            target_num=int(msg.target_num),
            position_ned_m=pos,
            distance_m=float(msg.distance),
            orientation_wxyz=orientation,
        )

    def _status_text(self, msg: Any) -> StatusText:
        text = msg.text
        if isinstance(text, bytes):
            text = text.decode("utf-8", errors="replace")
        return StatusText(
            t_boot_s=self._latest_t_boot_s,
            system_id=msg.get_srcSystem(),
            component_id=msg.get_srcComponent(),
            severity=int(msg.severity),
            text=text.rstrip("\x00"),
            chunk_id=int(getattr(msg, "id", 0)),
            chunk_seq=int(getattr(msg, "chunk_seq", 0)),
        )

    def _command_ack(self, msg: Any) -> CommandAck:
        return CommandAck(
            t_boot_s=self._latest_t_boot_s,
            command=int(msg.command),
            result=int(msg.result),
            progress=int(getattr(msg, "progress", 0)),
            result_param2=int(getattr(msg, "result_param2", 0)),
            target_system=int(getattr(msg, "target_system", 0)),
            target_component=int(getattr(msg, "target_component", 0)),
        )


_HANDLERS: Mapping[str, Callable[[TelemetryDecoder, Any], TelemetrySample]] = MappingProxyType({
    "HEARTBEAT": TelemetryDecoder._heartbeat,
    "ATTITUDE": TelemetryDecoder._attitude,
    "LOCAL_POSITION_NED": TelemetryDecoder._local_position,
    "GLOBAL_POSITION_INT": TelemetryDecoder._global_position,
    "SYSTEM_TIME": TelemetryDecoder._system_time,
    "LANDING_TARGET": TelemetryDecoder._landing_target,
    "STATUSTEXT": TelemetryDecoder._status_text,
    "COMMAND_ACK": TelemetryDecoder._command_ack,
})
