"""Ocean current: constant, first-order Gauss-Markov, and a scheduled change (a fault).

Horizontal current only (the down component is zero); ``direction`` is where the water flows
*towards*, clockwise from north. The Gauss-Markov process (Fossen) is taken about the nominal
value: ``d(V - V0)/dt + mu (V - V0) = w``, discretised on a fixed grid of ``step_s`` as
``V[k+1] = V0 + (1 - step mu) (V[k] - V0) + noise sqrt(step) n[k]``, ``n ~ N(0, 1)`` from a
seeded generator, then clipped to ``[speed_min, speed_max]``; the direction likewise, clipped
to ``nominal +- direction_dev_max``. ``mu = 0`` gives a clipped random walk. The sequence
depends only on the seed and the grid, never on when it is queried.

A scheduled change moves the nominal speed and direction at ``change_time_s`` to new values,
over ``change_ramp_s`` (0: a step); the direction turns the short way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

STEP_S = 0.1  # the current's update step (s)


@dataclass(frozen=True, slots=True)
class OceanParams:
    """Current model; ``noise`` values are the white-noise intensities (unit/s per sqrt(s))."""

    speed_mps: float = 0.0
    direction_rad: float = 0.0
    mu_speed: float = 0.0
    noise_speed: float = 0.0
    speed_min_mps: float = 0.0
    speed_max_mps: float = math.inf
    mu_direction: float = 0.0
    noise_direction: float = 0.0
    direction_dev_max_rad: float = math.pi
    change_time_s: float | None = None
    change_speed_mps: float = 0.0
    change_direction_rad: float = 0.0
    change_ramp_s: float = 0.0
    step_s: float = STEP_S

    def __post_init__(self) -> None:
        for name in ("speed_mps", "direction_rad", "mu_speed", "noise_speed", "speed_min_mps",
                     "mu_direction", "noise_direction", "direction_dev_max_rad",
                     "change_speed_mps", "change_direction_rad", "change_ramp_s", "step_s"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"OceanParams.{name} must be finite, got {value!r}")
        for name in ("speed_mps", "mu_speed", "noise_speed", "speed_min_mps", "mu_direction",
                     "noise_direction", "direction_dev_max_rad", "change_speed_mps",
                     "change_ramp_s"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"OceanParams.{name} must be >= 0, got {getattr(self, name)}")
        if self.step_s <= 0.0:
            raise ValueError(f"OceanParams.step_s must be > 0, got {self.step_s}")
        if self.mu_speed * self.step_s >= 1.0 or self.mu_direction * self.step_s >= 1.0:
            raise ValueError("OceanParams: mu * step_s must be below 1")
        if not self.speed_min_mps <= self.speed_mps <= self.speed_max_mps:
            raise ValueError(f"OceanParams.speed_mps {self.speed_mps} is outside "
                             f"[{self.speed_min_mps}, {self.speed_max_mps}]")
        if self.change_time_s is not None and not (
                self.speed_min_mps <= self.change_speed_mps <= self.speed_max_mps):
            raise ValueError(f"OceanParams.change_speed_mps {self.change_speed_mps} is outside "
                             f"[{self.speed_min_mps}, {self.speed_max_mps}]")

    @classmethod
    def constant(cls, speed_mps: float, direction_rad: float) -> OceanParams:
        """A steady current (the paper's model)."""
        return cls(speed_mps=speed_mps, direction_rad=direction_rad)

    def nominal(self, t_s: float) -> tuple[float, float]:
        """Nominal (speed m/s, direction rad) at time ``t_s``, the scheduled change included."""
        if self.change_time_s is None or t_s < self.change_time_s:
            return self.speed_mps, self.direction_rad
        turn = (self.change_direction_rad - self.direction_rad + math.pi) % (2 * math.pi) \
            - math.pi
        f = 1.0 if self.change_ramp_s <= 0.0 else min(
            (t_s - self.change_time_s) / self.change_ramp_s, 1.0)
        return (self.speed_mps + f * (self.change_speed_mps - self.speed_mps),
                self.direction_rad + f * turn)


class Ocean:
    """The current over time, advanced on its own fixed grid with a seeded generator.

    Queries must not go back in time by more than one grid step (the process is not stored).
    """

    __slots__ = ("_dev_dir", "_dev_speed", "_k", "_out", "_params", "_rng", "_t_next")

    def __init__(self, params: OceanParams, seed: int | None = 0) -> None:
        self._params = params
        self._rng = np.random.default_rng(seed)
        self._dev_speed = 0.0  # deviation of speed from nominal
        self._dev_dir = 0.0
        self._k = 0
        self._out = np.zeros(3)
        self._out.flags.writeable = False
        self._set_output(0.0)
        self._t_next = params.step_s

    @property
    def params(self) -> OceanParams:
        return self._params

    def _set_output(self, t_s: float) -> None:
        """Output from the deviations (fixed on the grid) and the nominal at ``t_s``."""
        p = self._params
        speed0, dir0 = p.nominal(t_s)
        speed = min(max(speed0 + self._dev_speed, p.speed_min_mps), p.speed_max_mps)
        heading = dir0 + self._dev_dir
        out = self._out
        out.flags.writeable = True
        out[0] = speed * math.cos(heading)
        out[1] = speed * math.sin(heading)
        out.flags.writeable = False

    def _advance(self) -> None:
        p = self._params
        dt = p.step_s
        sq = math.sqrt(dt)
        self._k += 1
        self._t_next = (self._k + 1) * dt
        if p.noise_speed > 0.0 or p.mu_speed > 0.0:
            speed0, _ = p.nominal(self._k * dt)
            dev = ((1.0 - dt * p.mu_speed) * self._dev_speed
                   + p.noise_speed * sq * float(self._rng.standard_normal()))
            self._dev_speed = min(max(speed0 + dev, p.speed_min_mps), p.speed_max_mps) - speed0
        if p.noise_direction > 0.0 or p.mu_direction > 0.0:
            dev = ((1.0 - dt * p.mu_direction) * self._dev_dir
                   + p.noise_direction * sq * float(self._rng.standard_normal()))
            self._dev_dir = min(max(dev, -p.direction_dev_max_rad), p.direction_dev_max_rad)
        self._set_output(self._k * dt)

    def current_ned(self, t_s: float) -> np.ndarray:
        """Water velocity over ground at ``t_s`` (the grid value at or before it), shape (3,).

        The returned array is read-only and reused: copy it to keep it.
        """
        if t_s < self._k * self._params.step_s - self._params.step_s - 1e-9:
            raise ValueError(f"Ocean.current_ned: time {t_s} s is before the process time "
                             f"{self._k * self._params.step_s} s")
        while t_s >= self._t_next - 1e-9:
            self._advance()
        if self._params.change_time_s is not None and t_s >= self._params.change_time_s:
            self._set_output(max(t_s, self._k * self._params.step_s))
        return self._out
