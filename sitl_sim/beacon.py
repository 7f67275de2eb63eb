"""The dock beacon: reports the true dock position as a sensor would, in LANDING_TARGET.

Reports come at ``rate_hz`` of simulated time, each with Gaussian noise per axis, a
constant bias and a chance of dropping out; beyond ``max_range_m`` (if set) there is none.
Frame MAV_FRAME_LOCAL_NED, ``position_valid`` = 1, ``q`` the dock axis orientation (NED,
w x y z), ``distance`` the true range from the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sitl_sim.dock_judge import DockPose
from sitl_sim.sim_config import BeaconConfig

MAV_FRAME_LOCAL_NED = 1
LANDING_TARGET_TYPE_RADIO_BEACON = 1  # MAVLink LANDING_TARGET_TYPE (0 is a light beacon)


@dataclass(frozen=True, slots=True)
class BeaconReport:
    time_s: float
    position_ned_m: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]
    distance_m: float

    def encode(self, mav: Any) -> Any:
        x, y, z = self.position_ned_m
        return mav.landing_target_encode(
            int(self.time_s * 1e6), 0, MAV_FRAME_LOCAL_NED, 0.0, 0.0, self.distance_m, 0.0, 0.0,
            x, y, z, self.q_wxyz, LANDING_TARGET_TYPE_RADIO_BEACON, 1)


def axis_quaternion_ned(axis_ned: np.ndarray) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of yaw then pitch that turns NED x onto ``axis_ned``."""
    yaw = math.atan2(float(axis_ned[1]), float(axis_ned[0]))
    pitch = math.asin(max(-1.0, min(1.0, -float(axis_ned[2]))))
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    return (cy * cp, -sy * sp, cy * sp, sy * cp)


class Beacon:
    """Decides when a report is due and what it says."""

    def __init__(self, config: BeaconConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self._next_s = 0.0
        self.sent = 0
        self.dropped = 0

    def report(self, now_s: float, pose: DockPose,
               vehicle_ned_m: tuple[float, float, float]) -> BeaconReport | None:
        """The report due at ``now_s``, or ``None`` (not due, out of range, dropped out)."""
        c = self.config
        if not c.enabled or now_s + 1e-9 < self._next_s:
            return None
        self._next_s += 1.0 / c.rate_hz
        if self._next_s <= now_s:
            self._next_s = now_s + 1.0 / c.rate_hz
        distance = float(np.linalg.norm(pose.mouth_ned_m - np.asarray(vehicle_ned_m)))
        if c.max_range_m > 0.0 and distance > c.max_range_m:
            return None
        if c.dropout > 0.0 and self._rng.random() < c.dropout:
            self.dropped += 1
            return None
        noise = self._rng.normal(0.0, c.noise_m, 3) if c.noise_m > 0.0 else np.zeros(3)
        p = pose.mouth_ned_m + np.asarray(c.bias_m) + noise
        self.sent += 1
        return BeaconReport(now_s, (float(p[0]), float(p[1]), float(p[2])),
                            axis_quaternion_ned(pose.axis_ned), distance)
