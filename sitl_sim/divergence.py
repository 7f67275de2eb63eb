"""Whether the simulated vehicle's state is still one the emulator can fly on from: a
state that is not finite, or far past any AUV's speed or turn rate, has diverged, and the run
ends with the reason (physically implausible parameters, such as a hull weight of 1e6 N
within the vehicle file's bounds, crashed the emulator in ``msg.pack`` or on a NaN)."""

from __future__ import annotations

import math

from companion.errors import CompanionError
from sitl_sim.physics import TruthState

# assumed: an AUV flies a few m/s; GLOBAL_POSITION_INT packs its velocity as int16 cm/s,
# 327 m/s at most
MAX_SPEED_MPS = 100.0
MAX_RATE_RAD_S = 50.0


class DivergedError(CompanionError):
    """The simulated vehicle's state left the physical range: the run ends."""


def diverged(truth: TruthState) -> str:
    """Why ``truth`` is not a state the emulator can fly on from, or ""."""
    values = (*truth.position_ned_m, *truth.velocity_ned_mps, *truth.velocity_body_mps,
              *truth.rates_body_rad_s, truth.roll_rad, truth.pitch_rad, truth.yaw_rad)
    if not all(math.isfinite(x) for x in values):
        return "a value of the vehicle's state is not finite"
    speed = math.hypot(*truth.velocity_ned_mps)
    if speed > MAX_SPEED_MPS:
        return f"the vehicle's speed is {speed:.3g} m/s (at most {MAX_SPEED_MPS:g})"
    rate = max(abs(x) for x in truth.rates_body_rad_s)
    if rate > MAX_RATE_RAD_S:
        return f"the vehicle's turn rate is {rate:.3g} rad/s (at most {MAX_RATE_RAD_S:g})"
    return ""
