"""The MAVLink the emulated autopilot speaks: command and frame numbers, MAV_RESULT, and
the commands and GUIDED setpoints it takes, decoded (its state machine is
:mod:`sitl_sim.autopilot`)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import Any

Vec3 = tuple[float, float, float]

MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_CMD_REQUEST_MESSAGE = 512
MSG_ID_SET_MODE = 11  # ArduPilot acknowledges SET_MODE with this as the ACK's command

FRAME_LOCAL_NED = 1
FRAME_LOCAL_OFFSET_NED = 7
FRAME_BODY_NED = 8
FRAME_BODY_OFFSET_NED = 9
FRAME_BODY_FRD = 12
FRAMES = (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED,
          FRAME_BODY_FRD)
BODY_FRAMES = (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED, FRAME_BODY_FRD)

IGNORE_POSITION = 1 | 2 | 4
IGNORE_VELOCITY = 8 | 16 | 32
IGNORE_ACCEL = 64 | 128 | 256
IGNORE_YAW = 1024
IGNORE_YAW_RATE = 2048


class MavResult(IntEnum):
    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5


@dataclass(frozen=True, slots=True)
class CommandLong:
    """A decoded COMMAND_LONG."""

    command: int
    params: tuple[float, float, float, float, float, float, float]
    confirmation: int = 0

    @classmethod
    def from_mavlink(cls, msg: Any) -> CommandLong:
        return cls(int(msg.command), (float(msg.param1), float(msg.param2), float(msg.param3),
                                      float(msg.param4), float(msg.param5), float(msg.param6),
                                      float(msg.param7)), int(msg.confirmation))


@dataclass(frozen=True, slots=True)
class PositionTarget:
    """A decoded SET_POSITION_TARGET_LOCAL_NED (frame and ignore bits as sent)."""

    frame: int
    type_mask: int
    position: Vec3 = (0.0, 0.0, 0.0)
    velocity: Vec3 = (0.0, 0.0, 0.0)
    accel: Vec3 = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0

    @classmethod
    def from_mavlink(cls, msg: Any) -> PositionTarget:
        return cls(int(msg.coordinate_frame), int(msg.type_mask),
                   (float(msg.x), float(msg.y), float(msg.z)),
                   (float(msg.vx), float(msg.vy), float(msg.vz)),
                   (float(msg.afx), float(msg.afy), float(msg.afz)),
                   float(msg.yaw), float(msg.yaw_rate))
