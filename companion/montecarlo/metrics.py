"""Per-run metrics of a Monte Carlo campaign (planner.md, Monte Carlo section).

- flight time (s) and path length (m) of the plan, average speed = length / time (m/s);
- violation percentage: the share of the dense samples (the planner's own dense resampling,
  at the true limits) at which any constraint is violated, and the same per constraint,
  recomputed from the decision vector with the planner's constraint functions. Per-segment
  constraints (surge acceleration) count at the segment's end sample; the approach angles at
  the mouth count at the last sample;
- RMSD: planner-only, of the planned terminal position against the dock mouth (the root of
  the mean of the squared north, east and down errors, metres), with the terminal heading
  error beside it (so the distance over sqrt(3)); closed loop, the RMS distance of the
  flown positions to the nearest point of the plan's path (a distance, not over sqrt(3));
- plan time (s, wall clock of the planning call) and success.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from companion.planner import (
    CONSTRAINTS,
    PlanResult,
    PlanStatus,
    dense_check,
    solved_problem,
)
from companion.planner.constraints import EXACT, hinges
from companion.planner.kinematics import ProfileMargins
from companion.planner.problem import DockingProblem
from companion.planner.result import Trajectory

TOLERANCE = 1e-7  # as the planner's dense check: below this a violation is rounding

NAN = float("nan")
PLAN_METRICS = ("flight_time_s", "path_length_m", "avg_speed_mps", "violation_pct",
                "rmsd_m", "terminal_yaw_error_deg", "plan_time_s")


def violation_masks(problem: DockingProblem, theta: np.ndarray, *,
                    profile: ProfileMargins) -> dict[str, np.ndarray]:
    """Per constraint, a boolean mask (N,) over the dense samples (timed with ``profile``):
    violated there."""
    _, kin = dense_check(problem, theta, profile=profile)
    n = kin.position.shape[1]
    out = {}
    for name, h in hinges(problem, kin, EXACT).items():
        row = h[0] > TOLERANCE
        mask = np.zeros(n, dtype=bool)
        if row.size == n:
            mask = row
        elif row.size == n - 1:
            mask[1:] = row
        else:  # the approach angles: one value, at the mouth
            mask[-1] = bool(row.any())
        out[name] = mask
    return out


def violation_percentages(masks: dict[str, np.ndarray]) -> tuple[float, dict[str, float]]:
    """Share (%) of samples violating any constraint, and per constraint."""
    stack = np.vstack([masks[k] for k in CONSTRAINTS])
    n = stack.shape[1]
    per = {k: 100.0 * float(np.count_nonzero(masks[k])) / n for k in CONSTRAINTS}
    return 100.0 * float(np.count_nonzero(stack.any(axis=0))) / n, per


def rmsd(a: np.ndarray, b: np.ndarray) -> float:
    """Root mean square of the Euclidean distances between rows of ``a`` and ``b`` (M, 3)."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d = d.reshape(-1, d.shape[-1])
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1)))) if d.size else NAN


def terminal_errors(problem: DockingProblem, traj: Trajectory) -> tuple[float, float]:
    """Planned terminal pose against the dock: (position RMSD over the three axes in
    metres, |heading error| in degrees)."""
    err = traj.position_ned_m[-1] - problem.end_position
    yaw = abs(math.remainder(float(traj.yaw_rad[-1]) - problem.dock.entry_yaw_rad, 2.0 * math.pi))
    return float(np.sqrt(np.mean(err * err))), math.degrees(yaw)


def failure_cause(result: PlanResult) -> str:
    """Empty for a feasible plan; else why: ``bad_problem``, ``current_across_dock`` (the
    boundary conditions alone break the approach angle), ``entry_too_fast`` (they alone
    break the entry speed limit), or ``infeasible:`` and the violated
    constraints joined by ``+``."""
    if result.status is PlanStatus.FEASIBLE:
        return ""
    if result.status is PlanStatus.BAD_PROBLEM:
        return "bad_problem"
    if result.trajectory is None:
        return "entry_too_fast" if result.violations["entry_speed"] > 0.0 else (
            "current_across_dock")
    return "infeasible:" + "+".join(result.violated)


def plan_metrics(problem: DockingProblem, result: PlanResult) -> dict[str, Any]:
    """The planner-only metrics of one run (NaN where the plan has no trajectory)."""
    row: dict[str, Any] = {
        "status": result.status.value,
        "solver": result.solver,
        "feasible": result.feasible,
        "plan_time_s": result.wall_time_s,
        "evaluations": result.evaluations,
        "failure": failure_cause(result),
    }
    traj = result.trajectory
    if traj is None or result.params is None:
        row.update(flight_time_s=NAN, path_length_m=NAN, avg_speed_mps=NAN, violation_pct=NAN,
                   rmsd_m=NAN, terminal_yaw_error_deg=NAN)
        row.update({f"viol_{k}_pct": NAN for k in CONSTRAINTS})
        return row
    t, length = traj.duration_s, traj.path_length_m
    any_pct, per = violation_percentages(violation_masks(solved_problem(problem, result),
                                                         result.params,
                                                         profile=result.profile))
    pos_rmsd, yaw_err = terminal_errors(problem, traj)
    row.update(flight_time_s=t, path_length_m=length,
               avg_speed_mps=length / t if t > 0.0 else NAN, violation_pct=any_pct,
               rmsd_m=pos_rmsd, terminal_yaw_error_deg=yaw_err)
    row.update({f"viol_{k}_pct": v for k, v in per.items()})
    return row
