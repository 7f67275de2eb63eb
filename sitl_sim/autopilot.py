"""ArduSub's flight-mode, arming, command and GUIDED-setpoint semantics, without sockets.

The :class:`Autopilot` takes decoded commands, setpoints and heartbeats with the simulated
time and the vehicle's true state, and answers with MAV_RESULTs; :meth:`Autopilot.update`
runs its timers (GCS failsafe, the 3 s GUIDED velocity timeout) and returns the
:class:`~sitl_sim.physics.GuidedTarget` for the vehicle. What it mimics is recorded in
``mavlink.md``; choices beyond that are in the docstrings here.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from enum import IntEnum
from typing import TYPE_CHECKING

from sitl_sim.autopilot_messages import (
    BODY_FRAMES,
    FRAME_LOCAL_NED,
    FRAMES,
    IGNORE_ACCEL,
    IGNORE_POSITION,
    IGNORE_VELOCITY,
    IGNORE_YAW,
    IGNORE_YAW_RATE,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_SET_MODE,
    CommandLong,
    MavResult,
    PositionTarget,
    Vec3,
)
from sitl_sim.control import Hold
from sitl_sim.physics import GuidedTarget, TruthState

if TYPE_CHECKING:
    from sitl_sim.sim_config import SimConfig

log = logging.getLogger(__name__)

VELOCITY_TIMEOUT_S = 3.0  # ArduSub's GUIDED velocity timeout (fixed in the firmware)
SURFACE_RATE_MPS = 0.5  # climb rate in SURFACE mode (assumed)
AT_SURFACE_DEPTH_M = 0.05

FORCE_ARM_MAGIC = 2989.0
FORCE_DISARM_MAGIC = 21196.0

MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MODE_FLAG_GUIDED_ENABLED = 8
MODE_FLAG_STABILIZE_ENABLED = 16
MODE_FLAG_MANUAL_INPUT_ENABLED = 64  # ArduSub always sets it: the pilot can take over
MODE_FLAG_SAFETY_ARMED = 128


class Mode(IntEnum):
    """ArduSub's custom_mode numbers."""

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


SUPPORTED_MODES = frozenset({Mode.MANUAL, Mode.STABILIZE, Mode.ALT_HOLD, Mode.GUIDED,
                             Mode.POSHOLD, Mode.SURFACE})
POSITION_MODES = frozenset({Mode.GUIDED, Mode.POSHOLD})
HOLDS = {Mode.MANUAL: Hold.NONE, Mode.STABILIZE: Hold.NONE, Mode.ALT_HOLD: Hold.DEPTH}


def hold_in(mode: Mode) -> Hold:
    """What the vehicle does in ``mode`` without a target (see :class:`Hold`)."""
    return HOLDS.get(mode, Hold.POSITION)


class FailsafeAction(IntEnum):
    """FS_GCS_ENABLE values of ArduSub, by name in the config."""

    DISABLED = 0
    WARN = 1
    DISARM = 2
    DEPTH_HOLD = 3
    SURFACE = 4

    @classmethod
    def from_name(cls, name: str) -> FailsafeAction:
        return cls[name.upper()]


@dataclass(frozen=True, slots=True)
class AutopilotConfig:
    accel_with_posvel: bool = False  # ArduSub 4.8: acceleration with position + velocity
    ekf_origin_delay_s: float = 0.0
    position_lost_s: tuple[float, float] = (0.0, 0.0)  # [from, to): no position estimate
    failsafe_action: FailsafeAction = FailsafeAction.DISARM
    failsafe_timeout_s: float = 5.0
    gcs_system_id: int = 255

    @classmethod
    def from_sim(cls, sim: SimConfig) -> AutopilotConfig:
        """The autopilot ``[sim]`` describes."""
        return cls(accel_with_posvel=sim.accel_with_posvel,
                   ekf_origin_delay_s=sim.ekf_origin_delay_s,
                   position_lost_s=sim.faults.position_lost_s,
                   failsafe_action=FailsafeAction.from_name(sim.failsafe_gcs),
                   failsafe_timeout_s=sim.failsafe_gcs_timeout_s,
                   gcs_system_id=sim.gcs_system_id)


@dataclass(frozen=True, slots=True)
class AutopilotStatus:
    """What the heartbeat and the hooks see."""

    mode: Mode
    armed: bool
    failsafe: bool
    position_ok: bool
    target: GuidedTarget | None
    setpoints_accepted: int
    setpoints_dropped: int

    @property
    def base_mode(self) -> int:
        flags = (MODE_FLAG_CUSTOM_MODE_ENABLED | MODE_FLAG_STABILIZE_ENABLED
                 | MODE_FLAG_MANUAL_INPUT_ENABLED)
        if self.mode in POSITION_MODES:
            flags |= MODE_FLAG_GUIDED_ENABLED
        if self.armed:
            flags |= MODE_FLAG_SAFETY_ARMED
        return flags


def _rotate_heading(v: Vec3, yaw_rad: float) -> Vec3:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def _finite(*vs: Vec3 | float) -> bool:
    return all(math.isfinite(x) for v in vs for x in (v if isinstance(v, tuple) else (v,)))


class Autopilot:
    """The mode/arming state machine; every method takes the simulated time ``now_s``."""

    def __init__(self, config: AutopilotConfig) -> None:
        self.config = config
        self._mode = Mode.MANUAL
        self._armed = False
        self._failsafe = False
        self._last_gcs_heartbeat_s: float | None = None
        self._target: GuidedTarget | None = None
        self._target_is_velocity = False
        self._last_setpoint_s = 0.0
        self._velocity_timed_out = False
        self._accepted = 0
        self._dropped = 0
        self._texts: list[tuple[int, str]] = []

    # ------------------------------------------------------------------ state
    def position_ok(self, now_s: float) -> bool:
        lost_from, lost_to = self.config.position_lost_s
        return self.config.ekf_origin_delay_s <= now_s and not lost_from <= now_s < lost_to

    def status(self, now_s: float) -> AutopilotStatus:
        return AutopilotStatus(self._mode, self._armed, self._failsafe, self.position_ok(now_s),
                               self._target, self._accepted, self._dropped)

    def take_texts(self) -> list[tuple[int, str]]:
        """STATUSTEXTs (severity, text) raised since the last call."""
        out, self._texts = self._texts, []
        return out

    def _say(self, severity: int, text: str) -> None:
        log.info("%s", text)
        self._texts.append((severity, text))

    # ------------------------------------------------------------------ modes
    def set_mode(self, custom_mode: int, now_s: float, truth: TruthState) -> bool:
        try:
            mode = Mode(custom_mode)
        except ValueError:
            self._say(4, f"Mode change to {custom_mode} failed: unknown mode")
            return False
        if mode not in SUPPORTED_MODES:
            self._say(4, f"Mode change to {mode.name} failed: not emulated")
            return False
        if mode in POSITION_MODES and not self.position_ok(now_s):
            self._say(4, f"Mode change to {mode.name} failed: requires position")
            return False
        if mode != self._mode:
            self._mode = mode
            self._enter(mode, truth)
        return True

    def _enter(self, mode: Mode, truth: TruthState) -> None:
        """Entering a position mode holds the current position and heading."""
        self._target_is_velocity = False
        self._velocity_timed_out = False
        if mode in POSITION_MODES:
            self._target = GuidedTarget(position_ned_m=truth.position_ned_m,
                                        yaw_rad=truth.yaw_rad)
        else:
            self._target = None

    def _set_mode_common(self, base_mode: int, custom_mode: int, now_s: float,
                         truth: TruthState) -> MavResult:
        if not base_mode & MODE_FLAG_CUSTOM_MODE_ENABLED:
            return MavResult.DENIED
        ok = self.set_mode(custom_mode, now_s, truth)
        return MavResult.ACCEPTED if ok else MavResult.FAILED

    def handle_set_mode(self, base_mode: int, custom_mode: int, now_s: float,
                        truth: TruthState) -> MavResult:
        """The SET_MODE message (ArduPilot ACKs it with command = 11)."""
        return self._set_mode_common(base_mode, custom_mode, now_s, truth)

    # ------------------------------------------------------------------ arming
    def _arm(self, force: bool, now_s: float) -> MavResult:
        if self._armed:
            return MavResult.ACCEPTED
        if not force and self._mode in POSITION_MODES and not self.position_ok(now_s):
            self._say(3, "Arm: Mode requires position")
            return MavResult.FAILED
        self._armed = True
        self._say(6, "Arming motors")
        return MavResult.ACCEPTED

    def disarm(self, reason: str) -> None:
        if self._armed:
            self._armed = False
            self._say(6, f"Disarming motors ({reason})")

    def _arm_disarm(self, cmd: CommandLong, now_s: float) -> MavResult:
        p1, p2 = cmd.params[0], cmd.params[1]
        if p1 == 1.0:
            return self._arm(p2 == FORCE_ARM_MAGIC, now_s)
        if p1 == 0.0:
            self.disarm("forced" if p2 == FORCE_DISARM_MAGIC else "command")
            return MavResult.ACCEPTED
        return MavResult.UNSUPPORTED

    # ------------------------------------------------------------------ commands
    def handle_command(self, cmd: CommandLong, now_s: float, truth: TruthState) -> MavResult:
        """Mode and arming commands; everything else is UNSUPPORTED here (the MAVLink server
        answers the message-rate commands itself)."""
        if cmd.command == MAV_CMD_DO_SET_MODE:
            return self._set_mode_common(int(cmd.params[0]), int(cmd.params[1]), now_s, truth)
        if cmd.command == MAV_CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(cmd, now_s)
        return MavResult.UNSUPPORTED

    def handle_heartbeat(self, source_system: int, now_s: float) -> None:
        """Only the ground station's system id (``gcs_system_id``) feeds the failsafe."""
        if source_system == self.config.gcs_system_id:
            self._last_gcs_heartbeat_s = now_s

    # ------------------------------------------------------------------ setpoints
    def handle_setpoint(self, sp: PositionTarget, now_s: float, truth: TruthState) -> bool:
        """SET_POSITION_TARGET_LOCAL_NED; returns whether it became the target (never ACKed)."""
        target = self._decode_setpoint(sp, truth)
        if target is None:
            self._dropped += 1
            return False
        self._accepted += 1
        self._target = target
        self._target_is_velocity = target.position_ned_m is None
        self._last_setpoint_s = now_s
        self._velocity_timed_out = False
        return True

    def _decode_setpoint(self, sp: PositionTarget, truth: TruthState) -> GuidedTarget | None:
        if self._mode != Mode.GUIDED or sp.frame not in FRAMES:
            return None
        use_pos = not sp.type_mask & IGNORE_POSITION
        use_vel = not sp.type_mask & IGNORE_VELOCITY
        use_acc = not sp.type_mask & IGNORE_ACCEL
        use_yaw = not sp.type_mask & IGNORE_YAW
        use_rate = not sp.type_mask & IGNORE_YAW_RATE
        if use_acc and not (self.config.accel_with_posvel and use_pos and use_vel):
            return None
        if not (use_pos or use_vel):
            return None
        if not _finite(*(v for v, used in ((sp.position, use_pos), (sp.velocity, use_vel),
                                           (sp.accel, use_acc), (sp.yaw_rad, use_yaw),
                                           (sp.yaw_rate_rad_s, use_rate)) if used)):
            return None
        body = sp.frame in BODY_FRAMES
        heading = truth.yaw_rad
        pos = vel = acc = None
        if use_pos:
            pos = _rotate_heading(sp.position, heading) if body else sp.position
            if sp.frame != FRAME_LOCAL_NED:
                here = truth.position_ned_m
                pos = (pos[0] + here[0], pos[1] + here[1], pos[2] + here[2])
        if use_vel:
            vel = _rotate_heading(sp.velocity, heading) if body else sp.velocity
        if use_acc:
            acc = _rotate_heading(sp.accel, heading) if body else sp.accel
        yaw = None
        if use_yaw:
            yaw = math.remainder(sp.yaw_rad + (heading if body else 0.0), 2.0 * math.pi)
        return GuidedTarget(position_ned_m=pos, velocity_ned_mps=vel, accel_ned_mps2=acc,
                            yaw_rad=yaw, yaw_rate_rad_s=sp.yaw_rate_rad_s if use_rate else None)

    # ------------------------------------------------------------------ timers
    def _check_failsafe(self, now_s: float, truth: TruthState) -> None:
        action = self.config.failsafe_action
        if self._last_gcs_heartbeat_s is None or action == FailsafeAction.DISABLED:
            return
        if now_s - self._last_gcs_heartbeat_s < self.config.failsafe_timeout_s:
            if self._failsafe:
                self._say(6, "GCS failsafe cleared")
            self._failsafe = False
            return
        if self._failsafe or not self._armed:
            return
        self._failsafe = True
        self._say(4, f"MYGCS: {self.config.gcs_system_id}, heartbeat lost")
        if action == FailsafeAction.DISARM:
            self.disarm("GCS failsafe")
        elif action == FailsafeAction.DEPTH_HOLD:
            self.set_mode(Mode.ALT_HOLD, now_s, truth)
        elif action == FailsafeAction.SURFACE:
            self.set_mode(Mode.SURFACE, now_s, truth)

    def update(self, now_s: float, truth: TruthState) -> GuidedTarget | None:
        """Run the timers; the target for this physics step (``None``: hold depth and
        heading, no surge; the vehicle ignores targets while disarmed)."""
        self._check_failsafe(now_s, truth)
        if (self._mode == Mode.GUIDED and self._target is not None
                and self._target.velocity_ned_mps is not None and not self._velocity_timed_out
                and now_s - self._last_setpoint_s > VELOCITY_TIMEOUT_S):
            self._velocity_timed_out = True
            self._target = replace(self._target, velocity_ned_mps=(0.0, 0.0, 0.0),
                                   accel_ned_mps2=None)
        if not self._armed:
            return None
        if self._mode == Mode.SURFACE:
            if truth.position_ned_m[2] <= AT_SURFACE_DEPTH_M:
                return GuidedTarget(position_ned_m=(truth.position_ned_m[0],
                                                    truth.position_ned_m[1], 0.0))
            return GuidedTarget(velocity_ned_mps=(0.0, 0.0, -SURFACE_RATE_MPS))
        return self._target
