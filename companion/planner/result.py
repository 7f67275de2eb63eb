"""What a plan is: a status, the sampled trajectory, and the solver's diagnostics."""

from __future__ import annotations

import bisect
import enum
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from companion.config import PlannerConfig
from companion.planner.kinematics import SEARCH_PROFILE, ProfileMargins
from companion.planner.problem import DockTarget

CSV_COLUMNS = ("t", "x", "y", "z", "vn", "ve", "vd", "yaw", "pitch", "yaw_rate", "u", "v", "w")


class PlanStatus(enum.Enum):
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    BAD_PROBLEM = "bad_problem"


@dataclass(frozen=True, slots=True)
class TrajectorySample:
    """The plan at one instant: what a setpoint carries."""

    t_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_mps: tuple[float, float, float]
    accel_ned_mps2: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_rad_s: float


@dataclass(frozen=True)
class Trajectory:
    """A plan sampled densely in time; ``t_s`` starts at 0 at the plan's start.

    Shapes: ``t_s``, ``yaw_rad``, ``pitch_rad``, ``yaw_rate_rad_s`` (N,); ``position_ned_m``,
    ``velocity_ned_mps`` (ground), ``accel_ned_mps2``, ``body_velocity_mps`` (u, v, w through
    the water) (N, 3).
    """

    t_s: np.ndarray
    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    accel_ned_mps2: np.ndarray
    yaw_rad: np.ndarray
    pitch_rad: np.ndarray
    yaw_rate_rad_s: np.ndarray
    body_velocity_mps: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def path_length_m(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.position_ned_m, axis=0), axis=1)))

    @cached_property
    def _knots(self) -> tuple[list[float], np.ndarray, list[float]]:
        """The sample times and headings as lists, and the other interpolated columns
        (position, velocity, acceleration, yaw rate) side by side, (N, 10): :meth:`sample`
        runs for every telemetry sample and setpoint, one numpy operation per column was
        most of its time."""
        rows = np.column_stack([self.position_ned_m, self.velocity_ned_mps,
                                self.accel_ned_mps2, self.yaw_rate_rad_s])
        return self.t_s.tolist(), rows, self.yaw_rad.tolist()

    def sample(self, t_s: float) -> TrajectorySample:
        """The plan at time ``t_s`` (clamped to the plan), linearly interpolated."""
        ts, rows, yaw = self._knots
        t = min(max(float(t_s), 0.0), ts[-1])
        i = min(max(bisect.bisect_right(ts, t) - 1, 0), len(ts) - 2)
        t0, t1 = ts[i], ts[i + 1]
        f = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)
        r = (rows[i] + f * (rows[i + 1] - rows[i])).tolist()
        dyaw = math.remainder(yaw[i + 1] - yaw[i], 2.0 * math.pi)
        return TrajectorySample(
            t_s=t, position_ned_m=(r[0], r[1], r[2]), velocity_ned_mps=(r[3], r[4], r[5]),
            accel_ned_mps2=(r[6], r[7], r[8]), yaw_rad=yaw[i] + f * dyaw, yaw_rate_rad_s=r[9])

    def csv_rows(self) -> np.ndarray:
        """The plan CSV's columns (``CSV_COLUMNS``), shape (N, 13)."""
        return np.column_stack([self.t_s, self.position_ned_m, self.velocity_ned_mps,
                                self.yaw_rad, self.pitch_rad, self.yaw_rate_rad_s,
                                self.body_velocity_mps])


@dataclass(frozen=True)
class PlanResult:
    """The outcome of one planning call.

    ``violations`` maps every constraint name to its worst violation on the dense check
    (0.0 when met; metres, m/s, rad, rad/s or m/s^2 by constraint). ``params`` is the
    decision vector, kept for warm starts; ``options`` and ``dock`` the planner options
    and the dock target it was found with (a retry may have changed them from the
    problem's); ``profile`` how close to the limits its speed profile was timed (the
    trajectory is ``params`` evaluated with it). ``cost`` is eq. 17: the trajectory's
    flight time plus the search's penalty of ``params`` (the squared hinges at the
    optimiser's margins, zero when the search kept inside them; infinite for an unusable
    decision vector).
    """

    status: PlanStatus
    solver: str
    trajectory: Trajectory | None
    violations: dict[str, float]
    cost: float
    evaluations: int
    iterations: int
    wall_time_s: float
    params: np.ndarray | None = None
    message: str = ""
    warm_started: bool = False
    extra: dict[str, float] = field(default_factory=dict)
    options: PlannerConfig | None = None
    dock: DockTarget | None = None
    profile: ProfileMargins = SEARCH_PROFILE

    @property
    def feasible(self) -> bool:
        return self.status is PlanStatus.FEASIBLE

    @property
    def flight_time_s(self) -> float:
        return self.trajectory.duration_s if self.trajectory is not None else float("nan")

    @property
    def path_length_m(self) -> float:
        return self.trajectory.path_length_m if self.trajectory is not None else float("nan")

    @property
    def violated(self) -> list[str]:
        return [k for k, v in self.violations.items() if v > 0.0]
