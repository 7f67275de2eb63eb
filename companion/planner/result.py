"""What a plan is: a status, the sampled trajectory, and the solver's diagnostics."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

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

    def sample(self, t_s: float) -> TrajectorySample:
        """The plan at time ``t_s`` (clamped to the plan), linearly interpolated."""
        ts = self.t_s
        t = min(max(float(t_s), 0.0), float(ts[-1]))
        i = min(max(int(np.searchsorted(ts, t, side="right")) - 1, 0), ts.size - 2)
        t0, t1 = float(ts[i]), float(ts[i + 1])
        f = 0.0 if t1 <= t0 else (t - t0) / (t1 - t0)

        def lerp(a: np.ndarray) -> np.ndarray:
            return a[i] + f * (a[i + 1] - a[i])

        p, v, a = lerp(self.position_ned_m), lerp(self.velocity_ned_mps), lerp(
            self.accel_ned_mps2)
        dyaw = math.remainder(float(self.yaw_rad[i + 1] - self.yaw_rad[i]), 2.0 * math.pi)
        return TrajectorySample(
            t_s=t, position_ned_m=(float(p[0]), float(p[1]), float(p[2])),
            velocity_ned_mps=(float(v[0]), float(v[1]), float(v[2])),
            accel_ned_mps2=(float(a[0]), float(a[1]), float(a[2])),
            yaw_rad=float(self.yaw_rad[i] + f * dyaw),
            yaw_rate_rad_s=float(lerp(self.yaw_rate_rad_s)),
        )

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
