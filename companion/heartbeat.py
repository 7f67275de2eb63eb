"""When the companion's own heartbeat is due: 1 Hz of vehicle time, wall clock as fallback.

ArduPilot's own tests send heartbeats on vehicle time so that a sped-up simulation trips no
failsafe; while no vehicle time flows (``vehicle_t_s`` None) the wall clock keeps the
companion visible. A vehicle time that jumps back (a reboot) restarts the schedule.
"""

from __future__ import annotations


class HeartbeatSchedule:
    """``due(now_ns, vehicle_t_s)`` answers True when a heartbeat should go out now."""

    __slots__ = ("_last_wall_ns", "_next_vehicle_t", "period_s")

    def __init__(self, period_s: float = 1.0) -> None:
        self.period_s = period_s
        self._next_vehicle_t: float | None = None
        self._last_wall_ns: int | None = None

    def restart(self) -> None:
        """Forget the vehicle-time schedule (after a reboot)."""
        self._next_vehicle_t = None

    def due(self, now_ns: int, vehicle_t_s: float | None) -> bool:
        period = self.period_s
        if vehicle_t_s is not None:
            due = self._next_vehicle_t
            if due is not None and due - 2 * period <= vehicle_t_s < due:
                return False
            if due is not None and due <= vehicle_t_s < due + period:
                self._next_vehicle_t = due + period  # on schedule: keep 1 Hz on average
            else:
                self._next_vehicle_t = vehicle_t_s + period
        elif self._last_wall_ns is not None and now_ns - self._last_wall_ns < period * 1e9:
            return False
        self._last_wall_ns = now_ns
        return True
