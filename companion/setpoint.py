"""SET_POSITION_TARGET_LOCAL_NED setpoints: one frozen value, its type mask and its encoding.

``type_mask`` bits are IGNORE bits (MAVLink's POSITION_TARGET_TYPEMASK). A setpoint always
carries a position; velocity, acceleration, yaw and yaw rate are optional, and the mask
ignores whatever is None. Ignored fields are sent as 0.0, never NaN (older PX4 drops a
message with any NaN field).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any

os.environ["MAVLINK20"] = "1"

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.config import Vec3

IGNORE_X = 1
IGNORE_Y = 2
IGNORE_Z = 4
IGNORE_VX = 8
IGNORE_VY = 16
IGNORE_VZ = 32
IGNORE_AX = 64
IGNORE_AY = 128
IGNORE_AZ = 256
FORCE_SET = 512
IGNORE_YAW = 1024
IGNORE_YAW_RATE = 2048

IGNORE_POSITION = IGNORE_X | IGNORE_Y | IGNORE_Z
IGNORE_VELOCITY = IGNORE_VX | IGNORE_VY | IGNORE_VZ
IGNORE_ACCEL = IGNORE_AX | IGNORE_AY | IGNORE_AZ

TYPE_MASK_POSITION_YAW = 2552
"""Position + yaw (hold)."""
TYPE_MASK_POSITION_VELOCITY_YAW = 2496
"""Position + velocity + yaw: the guidance's usual setpoint."""
TYPE_MASK_POSITION_VELOCITY_ACCEL_YAW = 2048
"""Position + velocity + acceleration + yaw (ArduSub 4.8 on accepts acceleration)."""

MAV_FRAME_LOCAL_NED = 1
MAV_FRAME_LOCAL_OFFSET_NED = 7
MAV_FRAME_BODY_NED = 8
MAV_FRAME_BODY_OFFSET_NED = 9
MAV_FRAME_BODY_FRD = 12
SUPPORTED_FRAMES = frozenset(
    {
        MAV_FRAME_LOCAL_NED,
        MAV_FRAME_LOCAL_OFFSET_NED,
        MAV_FRAME_BODY_NED,
        MAV_FRAME_BODY_OFFSET_NED,
        MAV_FRAME_BODY_FRD,
    }
)

_UINT32_MAX = 2**32 - 1
FLOAT32_MAX = 3.4028234663852886e38  # the wire's floats: a larger one fails to pack


def _packable(v: float) -> bool:
    return math.isfinite(v) and abs(v) <= FLOAT32_MAX


def _check_vec3(name: str, value: Vec3 | None) -> None:
    if value is None:
        return
    if len(value) != 3 or not all(_packable(v) for v in value):
        raise ValueError(f"setpoint {name} must be 3 finite numbers within float32's range, "
                         f"got {value!r}")


@dataclass(frozen=True, slots=True)
class Setpoint:
    """A position target in ``frame`` (LOCAL_NED unless said otherwise).

    ``t_boot_s`` is the vehicle time the setpoint is for (``time_boot_ms`` on the wire).
    """

    t_boot_s: float
    position_ned_m: Vec3
    velocity_ned_mps: Vec3 | None
    accel_ned_mps2: Vec3 | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None
    frame: int = MAV_FRAME_LOCAL_NED

    def __post_init__(self) -> None:
        if not (math.isfinite(self.t_boot_s) and self.t_boot_s >= 0.0):
            raise ValueError(f"setpoint t_boot_s must be finite and >= 0, got {self.t_boot_s!r}")
        if self.position_ned_m is None:
            raise ValueError("setpoint position_ned_m is required")
        _check_vec3("position_ned_m", self.position_ned_m)
        _check_vec3("velocity_ned_mps", self.velocity_ned_mps)
        _check_vec3("accel_ned_mps2", self.accel_ned_mps2)
        for name in ("yaw_rad", "yaw_rate_rad_s"):
            value = getattr(self, name)
            if value is not None and not _packable(value):
                raise ValueError(f"setpoint {name} must be finite and within float32's "
                                 f"range, got {value!r}")
        if self.frame not in SUPPORTED_FRAMES:
            raise ValueError(f"setpoint frame must be one of {sorted(SUPPORTED_FRAMES)}")

    @classmethod
    def hold(cls, position_ned_m: Vec3, yaw_rad: float, t_boot_s: float) -> Setpoint:
        """Hold a position and a heading (type mask 2552)."""
        return cls(t_boot_s=t_boot_s, position_ned_m=position_ned_m, velocity_ned_mps=None,
                   yaw_rad=yaw_rad)

    @property
    def type_mask(self) -> int:
        """IGNORE bits for every part that is None."""
        mask = 0
        if self.velocity_ned_mps is None:
            mask |= IGNORE_VELOCITY
        if self.accel_ned_mps2 is None:
            mask |= IGNORE_ACCEL
        if self.yaw_rad is None:
            mask |= IGNORE_YAW
        if self.yaw_rate_rad_s is None:
            mask |= IGNORE_YAW_RATE
        return mask

    @property
    def time_boot_ms(self) -> int:
        return min(round(self.t_boot_s * 1000.0), _UINT32_MAX)

    def encode(
        self, mav: Any, target_system: int, target_component: int = 1
    ) -> mavlink.MAVLink_set_position_target_local_ned_message:
        """The SET_POSITION_TARGET_LOCAL_NED message (not yet packed) for ``mav``'s link."""
        x, y, z = self.position_ned_m
        vx, vy, vz = self.velocity_ned_mps or (0.0, 0.0, 0.0)
        ax, ay, az = self.accel_ned_mps2 or (0.0, 0.0, 0.0)
        return mav.set_position_target_local_ned_encode(
            self.time_boot_ms,
            target_system,
            target_component,
            self.frame,
            self.type_mask,
            x, y, z, vx, vy, vz, ax, ay, az,
            self.yaw_rad or 0.0,
            self.yaw_rate_rad_s or 0.0,
        )

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready record (None for absent parts) with the type mask and frame."""
        return {
            "t_boot_s": self.t_boot_s,
            "position_ned_m": list(self.position_ned_m),
            "velocity_ned_mps": None if self.velocity_ned_mps is None
            else list(self.velocity_ned_mps),
            "accel_ned_mps2": None if self.accel_ned_mps2 is None else list(self.accel_ned_mps2),
            "yaw_rad": self.yaw_rad,
            "yaw_rate_rad_s": self.yaw_rate_rad_s,
            "frame": self.frame,
            "type_mask": self.type_mask,
        }
