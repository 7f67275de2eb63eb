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
from functools import lru_cache

import numpy as np

from companion.config import VehicleLimits
from companion.planner.kinematics import Kinematics
from companion.planner.problem import DockingProblem

CONSTRAINTS = ("depth", "surge", "sway", "heave", "pitch", "yaw_rate", "surge_accel",
               "approach_course", "approach_pitch", "approach_cone", "no_fly", "entry_speed")
# the unit of each constraint's violation (SI, angles in radians, as the planner computes)
VIOLATION_UNITS = {"depth": "m", "surge": "m/s", "sway": "m/s", "heave": "m/s", "pitch": "rad",
                   "yaw_rate": "rad/s", "surge_accel": "m/s^2", "approach_course": "rad",
                   "approach_pitch": "rad", "approach_cone": "m", "no_fly": "m",
                   "entry_speed": "m/s"}

TURN_FACTOR = 0.9
SPHERE_MARGIN_M = 0.05
STATIC = ("approach_course", "approach_pitch", "entry_speed")  # fixed by the boundary conditions
# the constraints of the path alone (its positions and the direction of the ground
# velocity), whatever the speed along it: no timing mends a path that breaks one of these
TIMING_FREE = ("depth", "pitch", "approach_cone", "no_fly", *STATIC)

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
    return problem.entry_errors_rad


def entry_speed_excess(problem: DockingProblem) -> float:
    """Ground speed at the mouth over the dock's entry speed limit (m/s, <= 0 when met)."""
    return problem.entry_speed_mps - problem.dock.max_entry_speed_mps


# the node constraints that bound one quantity each, in this order: :func:`hinges` stacks
# the quantities, :func:`_bounds` gives their lower and upper limits
BOUNDED = ("depth", "surge", "sway", "heave", "pitch", "yaw_rate")


@lru_cache(maxsize=64)
def _bounds(limits: VehicleLimits, f: float) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits (6, 1) of the quantities of ``BOUNDED``. Surge and the yaw rate
    are ridden by the speed profile, which keeps its own margin: the optimiser sees their
    true limits; sway, heave and pitch are tightened by ``f``. (Cached: read-only.)"""
    lim = limits
    hi = np.array([[lim.depth_max_m], [lim.surge_max_mps], [lim.sway_max_mps * f],
                   [lim.heave_max_mps * f], [lim.pitch_max_rad * f],
                   [lim.yaw_rate_max_rad_s]])
    lo = -hi
    lo[0, 0], lo[1, 0] = lim.depth_min_m, lim.surge_min_mps
    lo.setflags(write=False)
    hi.setflags(write=False)
    return lo, hi


def cone_violation(problem: DockingProblem, position_ned_m: np.ndarray,
                   cone_factor: float = 1.0) -> np.ndarray:
    """Approach-cone violation (m, >= 0) of positions (..., 3): within ``approach_length``
    of the mouth every point must lie inside the cone with its apex at the mouth, its axis
    out of the funnel and its half-angle ``cone_factor`` times half the entrance angle;
    outside the cone the violation is the distance to its surface, behind the mouth plane
    the distance to the mouth."""
    rel = position_ned_m - problem.end_position
    r0, r1, r2 = rel[..., 0], rel[..., 1], rel[..., 2]
    dist2 = (r0 * r0 + r2 * r2) + r1 * r1  # in einsum's order: the same bits as before
    along = rel @ -problem.dock.axis_ned
    perp = np.sqrt(np.maximum(dist2 - along * along, 0.0))
    tan_half = math.tan(0.5 * problem.dock.entrance_angle_rad * cone_factor)
    inside = np.where(along >= 0.0, perp - tan_half * along, np.sqrt(dist2))
    return np.where(dist2 <= problem.dock.approach_length_m ** 2, np.maximum(inside, 0.0), 0.0)


def hinges(problem: DockingProblem, kin: Kinematics, margins: Margins
           ) -> dict[str, np.ndarray]:
    """Violation of every constraint (>= 0, in its own unit), per node (B, N);
    ``surge_accel`` per segment (B, N - 1); the approach angles and the entry speed (B, 1).
    ``no_fly`` is the deepest cut into any sphere."""
    f = margins.limit_factor
    batch, n = kin.position.shape[:2]
    # one (B, 6, N) stack for the bounded quantities: the violation of lo <= q <= hi is
    # max(lo - q, q - hi, 0), for |q| <= hi too (lo = -hi)
    q = np.empty((batch, len(BOUNDED), n))
    q[:, 0] = kin.position[..., 2]
    q[:, 1:4] = kin.body.transpose(0, 2, 1)
    q[:, 4] = kin.pitch
    q[:, 5] = kin.yaw_rate
    lo, hi = _bounds(problem.limits, f)
    bounded = np.maximum(np.maximum(lo - q, q - hi), 0.0)
    out = {name: bounded[:, i] for i, name in enumerate(BOUNDED)}
    out["surge_accel"] = np.maximum(np.abs(kin.surge_accel) - problem.limits.accel_max_mps2,
                                    0.0)
    half = 0.5 * problem.dock.entrance_angle_rad
    d_course, d_gamma = final_approach_errors(problem)
    static = np.empty((batch, 3))  # fixed by the boundary conditions: one column each
    static[:] = (max(d_course - half * f, 0.0), max(d_gamma - half * f, 0.0),
                 max(entry_speed_excess(problem), 0.0))
    out["approach_course"] = static[:, 0:1]
    out["approach_pitch"] = static[:, 1:2]
    out["entry_speed"] = static[:, 2:3]
    pos = kin.position
    out["approach_cone"] = cone_violation(problem, pos, margins.cone_factor)
    # |p - c|^2 = |p|^2 - 2 p.c + |c|^2, without a (B, N, K, 3) difference, and laid out
    # (K, B N): the deepest cut is then a maximum over rows, not over a short last axis
    centers = problem.sphere_centers_ned_m
    if centers.shape[0]:
        flat = pos.reshape(-1, 3)
        f0, f1, f2 = flat[:, 0], flat[:, 1], flat[:, 2]
        c0, c1, c2 = centers[:, 0], centers[:, 1], centers[:, 2]
        d2 = (((f0 * f0 + f2 * f2) + f1 * f1) - 2.0 * (centers @ flat.T)
              + ((c0 * c0 + c2 * c2) + c1 * c1)[:, None])
        grown = problem.sphere_radii_m + margins.sphere_m  # (K,)
        cut = grown[:, None] - np.sqrt(np.maximum(d2, 0.0))
        out["no_fly"] = np.maximum(cut.max(axis=0), 0.0).reshape(batch, n)
    else:
        out["no_fly"] = np.zeros((batch, n))
    return out


def turn_slack(problem: DockingProblem, kin: Kinematics) -> np.ndarray:
    """Slack of the shaping limit on the turn per metre (B, N): the heading rate limit at
    the slowest ground speed a vehicle at its surge minimum may have in this current.
    The optimiser keeps to it so that no turn needs a speed below the surge limit; it is
    not one of the plan's constraints (the dense check does not report it)."""
    lim = problem.limits
    slow = lim.surge_min_mps + float(np.linalg.norm(problem.current_ned_mps))
    return TURN_FACTOR * lim.yaw_rate_max_rad_s / max(slow, 0.1) - np.abs(kin.turn_per_m)


@lru_cache(maxsize=64)
def _residual_scales(layout: tuple[tuple[str, int], ...]) -> np.ndarray:
    """The factor (M,) of every column of :func:`residuals` for hinges of ``layout`` (name,
    columns): ``1 / (SCALES[name] sqrt(N))``, N the widest (read-only, cached)."""
    n = max(cols for _, cols in layout)
    scale = 1.0 / np.sqrt(n)
    out = np.concatenate([np.full(cols, scale / SCALES[name]) for name, cols in layout])
    out.setflags(write=False)
    return out


def residuals(h: dict[str, np.ndarray]) -> np.ndarray:
    """The scaled hinges of every constraint, concatenated, (B, M): ``penalty`` is their
    sum of squares (each family weighted by 1 / N, so the penalty is a mean over the path)."""
    layout = tuple((name, arr.shape[1]) for name, arr in h.items())
    return np.concatenate(list(h.values()), axis=1) * _residual_scales(layout)


def penalty(h: dict[str, np.ndarray]) -> np.ndarray:
    """Sum over constraints of the mean squared scaled hinge, shape (B,)."""
    r = residuals(h)
    return np.einsum("bm,bm->b", r, r)


def worst(h: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Worst violation of each constraint, each shape (B,)."""
    return {name: arr.max(axis=1) for name, arr in h.items()}


def describe_violations(violations: dict[str, float]) -> str:
    """The violated constraints, worst first, each with its amount: ``no_fly 2.59 m,
    pitch 2.8 deg``. Worst is the largest against its penalty scale (``SCALES``): an
    infeasible search's last path often breaks a few limits a little besides the one that
    made it infeasible, and the cause should read first. Angles are given in degrees."""
    bad = sorted(((v / SCALES[k], k, v) for k, v in violations.items() if v > 0.0),
                 reverse=True)
    parts = []
    for _, name, value in bad:
        unit = VIOLATION_UNITS[name]
        shown = math.degrees(value) if unit.startswith("rad") else value
        parts.append(f"{name} {shown:.3g} {unit.replace('rad', 'deg')}")
    return ", ".join(parts)
