"""Constraint violations (planner.md, eq. 5-7 and the violation vector of eq. 17).

Every constraint gives a non-negative hinge per node (or per segment), in its own unit:
metres for depth, the cone and the no-fly zones; m/s for surge, sway and heave; rad for
pitch and the approach angles; rad/s for the yaw rate; m/s^2 for the surge acceleration.
The optimiser sees them with a margin (limits tightened a little) and squared; the dense
check after solving sees the true limits and the worst value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.planner.approach import entry_errors
from companion.planner.kinematics import Kinematics
from companion.planner.problem import DockingProblem

CONSTRAINTS = ("depth", "surge", "sway", "heave", "pitch", "yaw_rate", "surge_accel",
               "approach_course", "approach_pitch", "approach_cone", "no_fly", "entry_speed")

TURN_FACTOR = 0.9
SPHERE_MARGIN_M = 0.05
STATIC = ("approach_course", "approach_pitch", "entry_speed")  # fixed by the boundary conditions

# scale of each hinge in the penalty: a violation of this size costs about `weight` seconds
SCALES = {"depth": 0.5, "surge": 0.05, "sway": 0.05, "heave": 0.05, "pitch": 0.02,
          "yaw_rate": 0.01, "surge_accel": 0.02, "approach_course": 0.02,
          "approach_pitch": 0.02, "approach_cone": 0.1, "no_fly": 0.1, "entry_speed": 0.05,
          "turn": 0.01}


@dataclass(frozen=True, slots=True)
class Margins:
    """How much the optimiser tightens the limits (the dense check uses ``EXACT``)."""

    sphere_m: float | np.ndarray = 0.0  # scalar or one per sphere, shape (K,)
    limit_factor: float = 1.0
    cone_factor: float = 1.0


EXACT = Margins()
OPTIMISE = Margins(sphere_m=0.25, limit_factor=0.97, cone_factor=0.8)


def optimise_margins(problem: DockingProblem, nodes: int) -> Margins:
    """The optimiser's margins for this problem: each sphere is grown by what a chord
    between two nodes can cut into it (the sagitta ``(ds / 2)^2 / (2 R)`` for a node spacing
    ``ds`` estimated from the straight distance), plus a little, so that the dense check
    between the nodes still clears it."""
    ds = 1.3 * problem.straight_distance_m / max(nodes - 1, 1)
    radii = np.maximum(problem.sphere_radii_m, 0.5)
    sphere = (0.5 * ds) ** 2 / (2.0 * radii) + SPHERE_MARGIN_M
    return Margins(sphere_m=sphere, limit_factor=OPTIMISE.limit_factor,
                   cone_factor=OPTIMISE.cone_factor)


def final_approach_errors(problem: DockingProblem) -> tuple[float, float]:
    """Course and flight-path angle of the ground velocity at the mouth against the dock
    axis (rad). The boundary conditions fix them: they are known before any solve."""
    d_course, d_gamma = entry_errors(problem.dock.yaw_rad, problem.dock.pitch_rad,
                                     problem.end_velocity)
    return float(d_course[0]), float(d_gamma[0])


def entry_speed_excess(problem: DockingProblem) -> float:
    """Ground speed at the mouth over the dock's entry speed limit (m/s, <= 0 when met)."""
    return float(np.linalg.norm(problem.end_velocity)) - problem.dock.max_entry_speed_mps


def slacks(problem: DockingProblem, kin: Kinematics, margins: Margins
           ) -> dict[str, np.ndarray]:
    """Signed slack of every constraint (positive when met), each (B, N) (``surge_accel``
    (B, N - 1); the approach angles (B, 1); ``no_fly`` (B, N, K))."""
    lim = problem.limits
    f = margins.limit_factor
    z = kin.position[..., 2]
    u, v, w = kin.body[..., 0], kin.body[..., 1], kin.body[..., 2]
    half = 0.5 * problem.dock.entrance_angle_rad
    out = {
        "depth": np.minimum(z - lim.depth_min_m, lim.depth_max_m - z),
        # surge, yaw rate and surge acceleration are ridden by the speed profile, which keeps
        # its own margin: the optimiser sees their true limits
        "surge": np.minimum(u - lim.surge_min_mps, lim.surge_max_mps - u),
        "sway": lim.sway_max_mps * f - np.abs(v),
        "heave": lim.heave_max_mps * f - np.abs(w),
        "pitch": lim.pitch_max_rad * f - np.abs(kin.pitch),
        "yaw_rate": lim.yaw_rate_max_rad_s - np.abs(kin.yaw_rate),
        "surge_accel": lim.accel_max_mps2 - np.abs(kin.surge_accel),
    }
    d_course, d_gamma = final_approach_errors(problem)
    batch = kin.position.shape[0]
    out["approach_course"] = np.full((batch, 1), half * f - d_course)
    out["approach_pitch"] = np.full((batch, 1), half * f - d_gamma)
    out["entry_speed"] = np.full((batch, 1), -entry_speed_excess(problem))
    # approach cone: apex at the mouth, axis pointing out of the funnel
    pos = kin.position
    rel = pos - problem.end_position
    dist2 = np.einsum("bnd,bnd->bn", rel, rel)
    dist = np.sqrt(dist2)
    along = rel @ -problem.dock.axis_ned
    perp = np.sqrt(np.maximum(dist2 - along * along, 0.0))
    tan_half = math.tan(half * margins.cone_factor)
    inside = np.where(along >= 0.0, tan_half * along - perp, -dist)
    out["approach_cone"] = np.where(dist <= problem.dock.approach_length_m,
                                    np.minimum(inside, 1.0), 1.0)
    # |p - c|^2 = |p|^2 - 2 p.c + |c|^2, without a (B, N, K, 3) difference
    centers = problem.sphere_centers_ned_m
    d2 = (np.einsum("bnd,bnd->bn", pos, pos)[..., None] - 2.0 * (pos @ centers.T)
          + np.einsum("kd,kd->k", centers, centers))
    out["no_fly"] = np.sqrt(np.maximum(d2, 0.0)) - (problem.sphere_radii_m + margins.sphere_m)
    return out


def turn_slack(problem: DockingProblem, kin: Kinematics) -> np.ndarray:
    """Slack of the shaping limit on the turn per metre (B, N): the heading rate limit at
    the slowest ground speed a vehicle at its surge minimum may have in this current.
    The optimiser keeps to it so that no turn needs a speed below the surge limit; it is
    not one of the plan's constraints (the dense check does not report it)."""
    lim = problem.limits
    slow = lim.surge_min_mps + float(np.linalg.norm(problem.current_ned_mps))
    return TURN_FACTOR * lim.yaw_rate_max_rad_s / max(slow, 0.1) - np.abs(kin.turn_per_m)


def hinges(problem: DockingProblem, kin: Kinematics, margins: Margins
           ) -> dict[str, np.ndarray]:
    """Per-node violations (>= 0), each (B, N) or (B, N - 1) or (B, 1)."""
    out = {}
    for name, sl in slacks(problem, kin, margins).items():
        worst_sl = sl
        if name == "no_fly":
            worst_sl = sl.min(axis=2) if sl.shape[2] else np.ones(sl.shape[:2])
        out[name] = np.maximum(-worst_sl, 0.0)
    return out


def residuals(h: dict[str, np.ndarray]) -> np.ndarray:
    """The scaled hinges of every constraint, concatenated, (B, M): ``penalty`` is their
    sum of squares (each family weighted by 1 / N, so the penalty is a mean over the path)."""
    n = max(arr.shape[1] for arr in h.values())
    scale = 1.0 / np.sqrt(n)
    return np.concatenate([arr * (scale / SCALES[name]) for name, arr in h.items()], axis=1)


def penalty(h: dict[str, np.ndarray]) -> np.ndarray:
    """Sum over constraints of the mean squared scaled hinge, shape (B,)."""
    r = residuals(h)
    return np.einsum("bm,bm->b", r, r)


def worst(h: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Worst violation of each constraint, each shape (B,)."""
    return {name: arr.max(axis=1) for name, arr in h.items()}
