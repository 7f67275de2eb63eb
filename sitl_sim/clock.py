"""Simulated time, paced at K times the wall clock or free-running.

The clock counts fixed physics steps: simulated time is ``steps * dt_s``, exact and free of
rounding drift. Pacing is against an absolute schedule (``wall0 + sim_time / K``), so the
rate holds over long runs instead of accumulating sleep errors. A clock that falls more than
``max_lag_s`` of wall time behind drops the backlog (and counts it) rather than bursting.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

log = logging.getLogger(__name__)


class SimClock:
    """Step counter with wall-clock pacing; ``speedup=None`` means as fast as possible."""

    def __init__(
        self,
        dt_s: float,
        speedup: float | None = 1.0,
        *,
        max_lag_s: float = 0.5,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        if dt_s <= 0.0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        if speedup is not None and speedup <= 0.0:
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.dt_s = dt_s
        self.speedup = speedup
        self.max_lag_s = max_lag_s
        self._wall = wall
        self._steps = 0
        self._wall0 = wall()
        self._rebased_sim_s = 0.0  # simulated time at the last rebase
        self.lag_events = 0

    def start(self) -> None:
        """Pace from now: the wall time spent setting up (links, logs) before the run is not a
        backlog, and catching it up in a burst would show a companion a speed-up too high."""
        self._wall0 = self._wall()
        self._rebased_sim_s = self.now_s

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def now_s(self) -> float:
        """Simulated seconds since boot."""
        return self._steps * self.dt_s

    def advance(self) -> float:
        """Count one physics step; returns the new simulated time."""
        self._steps += 1
        return self.now_s

    def _due_wall(self, sim_s: float) -> float:
        assert self.speedup is not None
        return self._wall0 + (sim_s - self._rebased_sim_s) / self.speedup

    def steps_due(self, limit: int) -> int:
        """How many steps may run now to keep pace (at most ``limit``)."""
        if self.speedup is None:
            return limit
        now = self._wall()
        behind_s = now - self._due_wall(self.now_s + self.dt_s)
        if behind_s < 0.0:
            return 0
        if behind_s > self.max_lag_s:
            self.lag_events += 1
            log.warning("emulator %.2f s behind the wall clock at %gx: rebasing",
                        behind_s, self.speedup)
            self._wall0 = now
            self._rebased_sim_s = self.now_s
            return 1
        return min(limit, 1 + int(behind_s * self.speedup / self.dt_s))

    def wall_until_next_s(self) -> float:
        """Wall seconds until the next step is due (0 when free-running or late)."""
        if self.speedup is None:
            return 0.0
        return max(0.0, self._due_wall(self.now_s + self.dt_s) - self._wall())

    def real_time_factor(self) -> float:
        """Simulated seconds per wall second since the start (or the last rebase)."""
        elapsed = self._wall() - self._wall0
        return (self.now_s - self._rebased_sim_s) / elapsed if elapsed > 0 else 0.0
