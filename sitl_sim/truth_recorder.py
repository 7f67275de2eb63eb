"""Feeds the ground-truth log (``sitl_sim.truth_log``) from the emulator's step hook.

The true state and the current at ``state_rate_hz`` of simulated time (10 Hz default), the
true dock pose once a second, and the judge's outcome when it is decided (also at close,
as a timeout when nothing was decided).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sitl_sim.autopilot import AutopilotStatus
from sitl_sim.physics import TruthState
from sitl_sim.truth_log import TruthLog

DOCK_PERIOD_S = 1.0


class TruthRecorder:
    """``hook(truth, status)`` for ``Emulator.on_step``; :meth:`outcome`, :meth:`close`."""

    def __init__(self, path: str | Path, scenario_text: str,
                 dock_pose: Callable[[float], Any], state_rate_hz: float = 10.0) -> None:
        self.log = TruthLog.open(path, scenario_text)
        self._dock_pose = dock_pose
        self._period_s = 1.0 / state_rate_hz
        self._next_state_s = 0.0
        self._next_dock_s = 0.0
        self._outcome_written = False

    def __call__(self, truth: TruthState, status: AutopilotStatus) -> None:
        t = truth.time_s
        if t + 1e-9 >= self._next_state_s:
            self._next_state_s = max(self._next_state_s + self._period_s, t)
            self.log.state(t, truth.position_ned_m, truth.velocity_ned_mps, truth.roll_rad,
                           truth.pitch_rad, truth.yaw_rad, truth.current_ned_mps,
                           yaw_rate_rad_s=truth.rates_body_rad_s[2],
                           surge_mps=truth.velocity_body_mps[0],
                           sway_mps=truth.velocity_body_mps[1],
                           armed=float(status.armed), mode=float(int(status.mode)))
            self.log.current(t, truth.current_ned_mps)
        if t + 1e-9 >= self._next_dock_s:
            self._next_dock_s = max(self._next_dock_s + DOCK_PERIOD_S, t)
            pose = self._dock_pose(t)
            axis = pose.axis_ned
            self.log.dock(t, pose.mouth_ned_m, math.atan2(float(axis[1]), float(axis[0])),
                          math.asin(max(-1.0, min(1.0, -float(axis[2])))))

    def outcome(self, result: dict[str, Any]) -> None:
        if not self._outcome_written:
            self._outcome_written = True
            self.log.outcome(result)

    def close(self, result: dict[str, Any] | None) -> None:
        if result is not None and "outcome" in result:
            self.outcome(result)
        self.log.close()
