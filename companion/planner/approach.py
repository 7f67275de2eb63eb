"""The water speed the vehicle enters the dock with, and the entry it gives.

planner.md fixes the end of the plan: heading and pitch along the dock axis, water-relative
velocity ``[u_dock, 0, 0]``, so the ground velocity at the mouth is
``R(psi_dock, theta_dock) [u_dock, 0, 0] + c``. Under a current across the axis its course
leans off the axis, and under a following current its ground speed grows. Both are judged
by the funnel: the course within half the entrance angle, the speed over ground within the
dock's entry speed limit.

The dock's ``approach_speed`` is the nominal ``u_dock``. With the planner's
``approach_speed_mode = "adapt"`` (our extension, the default) the planner keeps it, heading
along the axis, when the entry it gives has a margin on every limit (``approach_margin_deg``
on the course and pitch, ``entry_speed_margin`` on the speed over ground); otherwise it
takes the entry that has that margin with the least crab, and among those the surge in
``[surge_min, surge_max]`` closest to nominal: faster into a cross current, slower in a
following one, and heading up into a current too strong across the axis for that. The crab
(the heading at the mouth off the axis, so the hull enters yawed) is judged like the
course: within half the entrance angle, the angle of the funnel's wall (assumed: a hull
yawed past the wall strikes it), with the same margin; ``approach_crab_max_deg`` (default
20) may bound it further for a vehicle that should not crab so much. When no entry has the
margin in full, the one that keeps the greatest share of it (the least of the course's,
the pitch's, the crab's and the speed's slack, each over its margin); when no entry meets
even the bare limits, the nominal, and the planner reports the problem infeasible.
``"fixed"`` is planner.md's reading as written: always the nominal surge along the axis.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from companion.config import Dock, PlannerConfig, VehicleLimits
from companion.geometry import body_to_ned

SURGE_STEP_MPS = 0.01
CRAB_STEP_RAD = math.radians(0.5)
SPEED_TOLERANCE_MPS = 1e-9


def entry_velocity_ned(yaw_rad: float | np.ndarray, pitch_rad: float, surge_mps: np.ndarray,
                       current_ned_mps: np.ndarray) -> np.ndarray:
    """Ground velocity at the mouth for each heading and water surge, shape (M, 3)."""
    u = np.atleast_1d(np.asarray(surge_mps, dtype=float))
    body = np.column_stack([u, np.zeros_like(u), np.zeros_like(u)])
    n = u.size
    yaw = np.broadcast_to(np.asarray(yaw_rad, dtype=float), (n,))
    return body_to_ned(yaw, np.full(n, pitch_rad), body) + current_ned_mps


def entry_errors(yaw_rad: float, pitch_rad: float, velocity_ned_mps: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """|course - dock yaw| and |flight-path angle - dock pitch| (rad) of ground velocities
    (M, 3) at the mouth."""
    v = np.atleast_2d(velocity_ned_mps)
    course = np.arctan2(v[:, 1], v[:, 0])
    gamma = np.arctan2(-v[:, 2], np.hypot(v[:, 0], v[:, 1]))
    d_course = np.abs(np.remainder(course - yaw_rad + math.pi, 2.0 * math.pi) - math.pi)
    return d_course, np.abs(gamma - pitch_rad)


def _share(slack: np.ndarray, margin: float) -> np.ndarray:
    if margin > 0.0:
        return slack / margin
    return np.where(slack > 0.0, np.inf, -np.inf)


@functools.lru_cache(maxsize=64)
def _choose(dock: Dock, current_ned_mps: tuple[float, float, float], limits: VehicleLimits,
            options: PlannerConfig) -> tuple[float, float]:
    nominal = dock.approach_speed_mps
    margin = math.radians(options.approach_margin_deg)
    half = 0.5 * dock.entrance_angle_rad
    crab_max = max(min(math.radians(options.approach_crab_max_deg), half), 0.0)
    n_crab = int(crab_max / CRAB_STEP_RAD)
    crab_abs = np.arange(n_crab + 1) * CRAB_STEP_RAD
    crabs = np.concatenate([[0.0], np.ravel(np.column_stack([crab_abs, -crab_abs])[1:])])
    steps = math.floor((limits.surge_max_mps - limits.surge_min_mps) / SURGE_STEP_MPS + 1e-9)
    u_grid = np.concatenate([[nominal], limits.surge_min_mps + SURGE_STEP_MPS * np.arange(
        steps + 1)])
    u = np.tile(u_grid, crabs.size)
    crab = np.repeat(crabs, u_grid.size)
    v = entry_velocity_ned(dock.yaw_rad + crab, dock.pitch_rad, u, np.asarray(current_ned_mps))
    d_course, d_gamma = entry_errors(dock.yaw_rad, dock.pitch_rad, v)
    worst_angle = np.maximum(np.maximum(d_course, d_gamma), np.abs(crab))
    speed = np.linalg.norm(v, axis=1)
    limit = dock.entry_speed_limit_mps
    # the share of the margins an entry keeps: >= 1 has them in full, <= 0 breaks a limit
    share = np.minimum(_share(half - worst_angle, margin),
                       _share(limit + SPEED_TOLERANCE_MPS - speed,
                              options.entry_speed_margin_mps))
    share[(u < limits.surge_min_mps) | (u > limits.surge_max_mps)] = -np.inf
    full = np.flatnonzero(share >= 1.0)
    if full.size:
        # the least crab (the candidates are ordered by it), then the surge nearest nominal
        first = full[np.abs(crab[full]) == np.abs(crab[full[0]])]
        pick = first[np.argmin(np.abs(u[first] - nominal))]
        return float(u[pick]), float(crab[pick])
    best = int(np.argmax(share))
    if share[best] > 0.0:
        return float(u[best]), float(crab[best])
    return nominal, 0.0


def approach_entry(dock: Dock, current_ned_mps: np.ndarray, limits: VehicleLimits,
                   options: PlannerConfig) -> tuple[float, float]:
    """The water surge ``u_dock`` (m/s) and the crab angle (rad, heading at the mouth minus
    the dock's yaw) to enter ``dock`` with; see the module docstring."""
    if options.approach_speed_mode == "fixed":
        return dock.approach_speed_mps, 0.0
    c = np.asarray(current_ned_mps, dtype=float)
    return _choose(dock, (float(c[0]), float(c[1]), float(c[2])), limits, options)
