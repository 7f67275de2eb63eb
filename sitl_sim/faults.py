"""Link and sensor faults: packet loss per direction, added latency, a telemetry blackout
window and position noise. Times are simulated seconds; randomness comes from one seeded
``numpy.random.Generator`` per emulator so runs repeat."""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass, field
from typing import Generic, TypeVar

import numpy as np

from sitl_sim.sim_config import FaultConfig

T = TypeVar("T")


@dataclass(slots=True)
class FaultCounters:
    dropped_in: int = 0
    dropped_out: int = 0
    blacked_out: int = 0
    drawn_in: int = 0  # frames the random loss was drawn for, each way
    drawn_out: int = 0


@dataclass(order=True, slots=True)
class _Item(Generic[T]):
    release_s: float
    order: int
    payload: T = field(compare=False)


class DelayLine(Generic[T]):
    """Holds items until their release time (FIFO among equal times)."""

    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s
        self._heap: list[_Item[T]] = []
        self._order = itertools.count()

    def push(self, now_s: float, payload: T) -> None:
        heapq.heappush(self._heap, _Item(now_s + self.delay_s, next(self._order), payload))

    def pop_due(self, now_s: float) -> list[T]:
        out: list[T] = []
        while self._heap and self._heap[0].release_s <= now_s + 1e-12:
            out.append(heapq.heappop(self._heap).payload)
        return out

    def __len__(self) -> int:
        return len(self._heap)


class Faults:
    """Decides, frame by frame, what the faults do; counts what they did."""

    def __init__(self, config: FaultConfig, rng: np.random.Generator) -> None:
        self.config = config
        self._rng = rng
        self.counters = FaultCounters()

    def in_blackout(self, now_s: float) -> bool:
        c = self.config
        return c.blackout_duration_s > 0.0 and (
            c.blackout_start_s <= now_s < c.blackout_start_s + c.blackout_duration_s)

    def drop_in(self) -> bool:
        """A received frame is lost."""
        if self.config.loss_in <= 0.0:
            return False
        self.counters.drawn_in += 1
        if self._rng.random() < self.config.loss_in:
            self.counters.dropped_in += 1
            return True
        return False

    def drop_out(self, now_s: float) -> bool:
        """A frame to send is lost (blackout or random loss)."""
        if self.in_blackout(now_s):
            self.counters.blacked_out += 1
            return True
        if self.config.loss_out <= 0.0:
            return False
        self.counters.drawn_out += 1
        if self._rng.random() < self.config.loss_out:
            self.counters.dropped_out += 1
            return True
        return False

    def noisy_position(self, position_ned_m: tuple[float, float, float]
                       ) -> tuple[float, float, float]:
        """The position as the vehicle reports it (white noise per axis)."""
        sd = self.config.position_noise_m
        if sd <= 0.0:
            return position_ned_m
        n = self._rng.normal(0.0, sd, 3)
        return (position_ned_m[0] + float(n[0]), position_ned_m[1] + float(n[1]),
                position_ned_m[2] + float(n[2]))
