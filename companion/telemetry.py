"""Telemetry samples from the autopilot, in NED with units in the names.

Each sample is decoded once from a pymavlink message by :class:`TelemetryDecoder`
(``companion.decoder``), which drops and counts impossible values. :class:`TelemetryFuser`
folds samples into the :class:`VehicleState` snapshot that the guidance uses.

Times: ``t_boot_s`` is the autopilot's time since boot (``time_boot_ms / 1000``), the clock
every guidance timer runs on. Positions are local NED metres from the EKF origin, velocities
NED m/s, angles radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

from companion.config import Vec3

MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_GUIDED_ENABLED = 8
MAV_MODE_FLAG_SAFETY_ARMED = 128


class ArduSubMode(IntEnum):
    """ArduSub flight mode numbers (HEARTBEAT ``custom_mode``)."""

    STABILIZE = 0
    ACRO = 1
    ALT_HOLD = 2
    AUTO = 3
    GUIDED = 4
    CIRCLE = 7
    SURFACE = 9
    POSHOLD = 16
    MANUAL = 19
    MOTOR_DETECT = 20
    SURFTRAK = 21


def ardusub_mode_name(custom_mode: int) -> str:
    """ArduSub's name for a mode number, ``MODE_<n>`` for numbers it does not define."""
    try:
        return ArduSubMode(custom_mode).name
    except ValueError:
        return f"MODE_{custom_mode}"


class MavResult(IntEnum):
    """MAV_RESULT of a COMMAND_ACK."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    CANCELLED = 6


@dataclass(frozen=True, slots=True)
class AutopilotHeartbeat:
    """HEARTBEAT of the autopilot; ``t_boot_s`` is the latest vehicle time seen, if any.

    ``mode_name`` is ArduSub's name for ``custom_mode``; ``armed`` and ``guided`` are the
    SAFETY_ARMED and GUIDED_ENABLED flags of ``base_mode``.
    """

    t_boot_s: float | None
    system_id: int
    component_id: int
    vehicle_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int
    mode_name: str
    armed: bool
    guided: bool


@dataclass(frozen=True, slots=True)
class Attitude:
    """ATTITUDE: Euler angles (rad) and body rates (rad/s)."""

    t_boot_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    roll_rate_rad_s: float
    pitch_rate_rad_s: float
    yaw_rate_rad_s: float


@dataclass(frozen=True, slots=True)
class LocalPosition:
    """LOCAL_POSITION_NED: EKF position (m) and velocity (m/s) in local NED."""

    t_boot_s: float
    position_ned_m: Vec3
    velocity_ned_mps: Vec3


@dataclass(frozen=True, slots=True)
class GlobalPosition:
    """GLOBAL_POSITION_INT in SI units; ``heading_rad`` is None when the autopilot sends none."""

    t_boot_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_msl_m: float
    relative_altitude_m: float
    velocity_ned_mps: Vec3
    heading_rad: float | None


@dataclass(frozen=True, slots=True)
class SystemTime:
    """SYSTEM_TIME: vehicle boot time and its UNIX time (0 when it has none)."""

    t_boot_s: float
    unix_time_us: int


@dataclass(frozen=True, slots=True)
class LandingTarget:
    """LANDING_TARGET with a valid LOCAL_NED position: the dock position estimate.

    ``orientation_wxyz`` is the target's attitude quaternion when the sender filled one in.
    """

    t_boot_s: float
    system_id: int
    component_id: int
    target_num: int
    position_ned_m: Vec3
    distance_m: float
    orientation_wxyz: tuple[float, float, float, float] | None


@dataclass(frozen=True, slots=True)
class StatusText:
    """STATUSTEXT (one chunk); ``severity`` 0 emergency .. 7 debug."""

    t_boot_s: float | None
    system_id: int
    component_id: int
    severity: int
    text: str
    chunk_id: int
    chunk_seq: int

    @property
    def level(self) -> str:
        """The log level of the severity (MAV_SEVERITY): emergency and alert are fatal,
        critical and error error, warning warning, notice and info info, debug debug (an
        unknown severity is info)."""
        return SEVERITY_LEVELS.get(self.severity, "info")


SEVERITY_LEVELS = {0: "fatal", 1: "fatal", 2: "error", 3: "error", 4: "warning", 5: "info",
                   6: "info", 7: "debug"}


@dataclass(frozen=True, slots=True)
class CommandAck:
    """COMMAND_ACK; ``result`` is a :class:`MavResult` value (kept as int if unknown)."""

    t_boot_s: float | None
    command: int
    result: int
    progress: int
    result_param2: int
    target_system: int
    target_component: int


TelemetrySample = (
    AutopilotHeartbeat
    | Attitude
    | LocalPosition
    | GlobalPosition
    | SystemTime
    | LandingTarget
    | StatusText
    | CommandAck
)


@dataclass(frozen=True, slots=True)
class VehicleState:
    """The fused snapshot the guidance reads.

    ``t_boot_s`` is the newer of the position and attitude sample times; ``position_t_boot_s``
    and ``attitude_t_boot_s`` say how old each part is.
    """

    t_boot_s: float
    position_t_boot_s: float
    attitude_t_boot_s: float
    position_ned_m: Vec3
    velocity_ned_mps: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    yaw_rate_rad_s: float
    custom_mode: int
    mode_name: str
    armed: bool


class TelemetryFuser:
    """Builds :class:`VehicleState` from samples; no I/O, no clock.

    A snapshot is produced on every position or attitude sample once a position, an attitude
    and an autopilot heartbeat have all been seen, and on a heartbeat that changes the mode
    or the arming state. Samples older than the part they would replace are ignored.
    """

    __slots__ = ("_attitude", "_heartbeat", "_position")

    def __init__(self) -> None:
        self._position: LocalPosition | None = None
        self._attitude: Attitude | None = None
        self._heartbeat: AutopilotHeartbeat | None = None

    def reset(self) -> None:
        """Forget everything (after a vehicle reboot)."""
        self._position = None
        self._attitude = None
        self._heartbeat = None

    def update(self, sample: TelemetrySample) -> VehicleState | None:
        """Fold one sample in; return the new snapshot, or None when nothing changed."""
        if isinstance(sample, LocalPosition):
            if self._position is not None and sample.t_boot_s < self._position.t_boot_s:
                return None
            self._position = sample
        elif isinstance(sample, Attitude):
            if self._attitude is not None and sample.t_boot_s < self._attitude.t_boot_s:
                return None
            self._attitude = sample
        elif isinstance(sample, AutopilotHeartbeat):
            previous = self._heartbeat
            self._heartbeat = sample
            if previous is not None and (previous.custom_mode, previous.armed) == (
                sample.custom_mode,
                sample.armed,
            ):
                return None
        else:
            return None
        return self.snapshot()

    def snapshot(self) -> VehicleState | None:
        """The current fused state, or None until position, attitude and heartbeat are known."""
        pos, att, hb = self._position, self._attitude, self._heartbeat
        if pos is None or att is None or hb is None:
            return None
        return VehicleState(
            t_boot_s=max(pos.t_boot_s, att.t_boot_s),
            position_t_boot_s=pos.t_boot_s,
            attitude_t_boot_s=att.t_boot_s,
            position_ned_m=pos.position_ned_m,
            velocity_ned_mps=pos.velocity_ned_mps,
            roll_rad=att.roll_rad,
            pitch_rad=att.pitch_rad,
            yaw_rad=att.yaw_rad,
            yaw_rate_rad_s=att.yaw_rate_rad_s,
            custom_mode=hb.custom_mode,
            mode_name=hb.mode_name,
            armed=hb.armed,
        )
