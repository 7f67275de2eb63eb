"""What the emulated ArduSub streams, and when: per-link schedules on simulated time and
the message builders (MAVLink encoding at this edge only).

``time_boot_ms`` is simulated time. Positions are reported only once the EKF has an origin
(``AutopilotStatus.position_ok``), like ArduPilot.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from sitl_sim.autopilot import AutopilotStatus
from sitl_sim.autopilot_messages import MavResult
from sitl_sim.physics import TruthState

MSG_HEARTBEAT = 0
MSG_SYS_STATUS = 1
MSG_SYSTEM_TIME = 2
MSG_ATTITUDE = 30
MSG_LOCAL_POSITION_NED = 32
MSG_GLOBAL_POSITION_INT = 33
MSG_NAV_CONTROLLER_OUTPUT = 62

# ArduSub-like default rates, Hz of simulated time (heartbeat 1 Hz, attitude fast, position
# and status slower).
DEFAULT_RATES_HZ = MappingProxyType({
    MSG_HEARTBEAT: 1.0,
    MSG_SYS_STATUS: 2.0,
    MSG_SYSTEM_TIME: 1.0,
    MSG_ATTITUDE: 10.0,
    MSG_LOCAL_POSITION_NED: 5.0,
    MSG_GLOBAL_POSITION_INT: 5.0,
    MSG_NAV_CONTROLLER_OUTPUT: 2.0,
})

# REQUEST_DATA_STREAM groups, as ArduPilot maps them.
_DATA_STREAMS = MappingProxyType({
    2: (MSG_SYS_STATUS, MSG_NAV_CONTROLLER_OUTPUT),  # EXTENDED_STATUS
    6: (MSG_GLOBAL_POSITION_INT, MSG_LOCAL_POSITION_NED),  # POSITION
    10: (MSG_ATTITUDE,),  # EXTRA1
    12: (MSG_SYSTEM_TIME,),  # EXTRA3
})

MAV_TYPE_SUBMARINE = 12
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_STATE_CRITICAL = 5
EARTH_RADIUS_M = 6378137.0


class StreamSchedule:
    """Per-link message intervals in simulated seconds (``None``: not streamed)."""

    def __init__(self) -> None:
        self._interval_s: dict[int, float | None] = {
            k: 1.0 / hz for k, hz in DEFAULT_RATES_HZ.items()}
        self._next_s: dict[int, float] = dict.fromkeys(DEFAULT_RATES_HZ, 0.0)

    def interval_s(self, msg_id: int) -> float | None:
        return self._interval_s.get(msg_id)

    def set_interval_us(self, msg_id: int, interval_us: float, now_s: float) -> MavResult:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 stops, 0 restores the default."""
        if msg_id not in DEFAULT_RATES_HZ or not math.isfinite(interval_us):
            return MavResult.FAILED
        if interval_us < 0:
            self._interval_s[msg_id] = None
        elif interval_us == 0:
            self._interval_s[msg_id] = 1.0 / DEFAULT_RATES_HZ[msg_id]
        else:
            self._interval_s[msg_id] = interval_us * 1e-6
        self._next_s[msg_id] = now_s
        return MavResult.ACCEPTED

    def request_data_stream(self, stream_id: int, rate_hz: int, start: bool,
                            now_s: float) -> None:
        """REQUEST_DATA_STREAM: a ground station's group rate overrides per-message ones."""
        groups = _DATA_STREAMS.values() if stream_id == 0 else (
            _DATA_STREAMS.get(stream_id, ()),)
        for group in groups:
            for msg_id in group:
                on = start and rate_hz > 0
                self._interval_s[msg_id] = 1.0 / rate_hz if on else None
                self._next_s[msg_id] = now_s

    def due(self, now_s: float) -> Iterator[int]:
        """Message ids due at ``now_s``; each is rescheduled one interval on (no drift)."""
        for msg_id, interval in self._interval_s.items():
            if interval is None or now_s + 1e-9 < self._next_s[msg_id]:
                continue
            nxt = self._next_s[msg_id] + interval
            self._next_s[msg_id] = nxt if nxt > now_s else now_s + interval
            yield msg_id


@dataclass(frozen=True, slots=True)
class Snapshot:
    """Everything a telemetry message is built from, at one simulated instant."""

    time_s: float
    truth: TruthState
    status: AutopilotStatus
    reported_position_ned_m: tuple[float, float, float]
    origin_lat_deg: float
    origin_lon_deg: float
    origin_alt_m: float
    unix_time_s: float

    @property
    def time_boot_ms(self) -> int:
        return int(self.time_s * 1000.0) & 0xFFFFFFFF


def heartbeat(mav: Any, s: Snapshot) -> Any:
    st = s.status
    state = (MAV_STATE_CRITICAL if st.failsafe else
             MAV_STATE_ACTIVE if st.armed else MAV_STATE_STANDBY)
    return mav.heartbeat_encode(MAV_TYPE_SUBMARINE, MAV_AUTOPILOT_ARDUPILOTMEGA, st.base_mode,
                                int(st.mode), state)


def attitude(mav: Any, s: Snapshot) -> Any:
    t = s.truth
    p, q, r = t.rates_body_rad_s
    return mav.attitude_encode(s.time_boot_ms, t.roll_rad, t.pitch_rad, t.yaw_rad, p, q, r)


def local_position_ned(mav: Any, s: Snapshot) -> Any | None:
    if not s.status.position_ok:
        return None
    x, y, z = s.reported_position_ned_m
    vx, vy, vz = s.truth.velocity_ned_mps
    return mav.local_position_ned_encode(s.time_boot_ms, x, y, z, vx, vy, vz)


def global_position_int(mav: Any, s: Snapshot) -> Any | None:
    if not s.status.position_ok:
        return None
    x, y, z = s.reported_position_ned_m
    lat = s.origin_lat_deg + math.degrees(x / EARTH_RADIUS_M)
    lon = s.origin_lon_deg + math.degrees(
        y / (EARTH_RADIUS_M * math.cos(math.radians(s.origin_lat_deg))))
    vx, vy, vz = s.truth.velocity_ned_mps
    hdg = round(math.degrees(s.truth.yaw_rad) % 360.0 * 100.0) % 36000
    return mav.global_position_int_encode(
        s.time_boot_ms, round(lat * 1e7), round(lon * 1e7),
        round((s.origin_alt_m - z) * 1000.0), round(-z * 1000.0),
        round(vx * 100.0), round(vy * 100.0), round(vz * 100.0), hdg)


def sys_status(mav: Any, s: Snapshot) -> Any:
    sensors = 0x1 | 0x2 | 0x8 | 0x20 | 0x8000  # gyro, accel, pressure, gps, motor outputs
    return mav.sys_status_encode(sensors, sensors, sensors, 100, 16000, 100, 90,
                                 0, 0, 0, 0, 0, 0)


def system_time(mav: Any, s: Snapshot) -> Any:
    return mav.system_time_encode(int(s.unix_time_s * 1e6), s.time_boot_ms)


def nav_controller_output(mav: Any, s: Snapshot) -> Any:
    """Bearing and distance to the GUIDED position target (zeros without one)."""
    tgt = s.status.target
    here = np.asarray(s.truth.position_ned_m)
    if tgt is None or tgt.position_ned_m is None:
        return mav.nav_controller_output_encode(0.0, math.degrees(s.truth.pitch_rad), 0, 0, 0,
                                                0.0, 0.0, 0.0)
    d = np.asarray(tgt.position_ned_m) - here
    bearing = round(math.degrees(math.atan2(d[1], d[0]))) % 360
    if bearing > 180:
        bearing -= 360
    dist = min(round(float(np.hypot(d[0], d[1]))), 65535)
    nav_bearing = bearing if tgt.yaw_rad is None else round(math.degrees(tgt.yaw_rad))
    # alt_error as ArduPilot's: the target's altitude above the vehicle (up positive), so
    # a target deeper than the vehicle is negative
    return mav.nav_controller_output_encode(0.0, math.degrees(s.truth.pitch_rad), nav_bearing,
                                            bearing, dist, float(-d[2]), 0.0, 0.0)


BUILDERS: MappingProxyType[int, Callable[[Any, Snapshot], Any | None]] = MappingProxyType({
    MSG_HEARTBEAT: heartbeat,
    MSG_SYS_STATUS: sys_status,
    MSG_SYSTEM_TIME: system_time,
    MSG_ATTITUDE: attitude,
    MSG_LOCAL_POSITION_NED: local_position_ned,
    MSG_GLOBAL_POSITION_INT: global_position_int,
    MSG_NAV_CONTROLLER_OUTPUT: nav_controller_output,
})


def build(mav: Any, msg_id: int, snapshot: Snapshot) -> Any | None:
    """The message ``msg_id`` for ``snapshot``, or ``None`` when it cannot be sent yet."""
    return BUILDERS[msg_id](mav, snapshot)


def statustext(mav: Any, severity: int, text: str) -> Any:
    return mav.statustext_encode(severity, text.encode("utf-8")[:50])
