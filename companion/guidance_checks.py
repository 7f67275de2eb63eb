"""The guidance's progress rules: pure verdicts on the vehicle against the dock and the plan.

No state and no actions: ``companion.guidance`` acts on what these return.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.config import Vec3
from companion.guidance_reference import dock_frame
from companion.guidance_types import GuidanceConfig, Memory
from companion.telemetry import VehicleState

ARRIVED_M = 3.0  # the stand-off point is reached within this
CONE_CHECK_M = 3.0  # the terminal run checks the approach this far before the mouth
# past the mouth plane this far or farther from the axis is the far side of the dock, not
# a pass through its mouth (assumed: a few mouth radii, at least 3 m, the emulator's rule)
MOUTH_ZONE_FACTOR = 5.0
MOUTH_ZONE_MIN_M = 3.0


@dataclass(frozen=True, slots=True)
class Verdict:
    """``outcome``: ``abort`` (with the reason), ``docked`` (with the reason) or ``hold``
    (nothing to do, and no further checks this step)."""

    outcome: str
    reason: str = ""


def at_standoff(cfg: GuidanceConfig, dock: Vec3, v: VehicleState, point_ned_m: Vec3) -> bool:
    """Whether an aborting vehicle has backed off far enough to plan again: near the
    stand-off point, or beyond it on the dock axis and still moving away."""
    along, _ = dock_frame(cfg.problem, dock, v.position_ned_m)
    away = float(np.asarray(v.velocity_ned_mps) @ cfg.problem.dock.axis_ned) < 0.0
    return math.dist(v.position_ned_m, point_ned_m) < ARRIVED_M or (
        along < -cfg.standoff_m and away)


def mouth_verdict(cfg: GuidanceConfig, dock: Vec3, position_ned_m: Vec3, *,
                  terminal: bool) -> Verdict | None:
    """The checks at the dock: past the mouth plane near the mouth (off the axis: abort;
    past the throat: docked; else hold), and on the terminal run the approach within
    ``CONE_CHECK_M`` of the mouth against the funnel wall. None: not at the dock (a vehicle
    behind the dock, past its mouth plane but far from the axis, has not crossed it)."""
    along, radial = dock_frame(cfg.problem, dock, position_ned_m)
    zone = max(MOUTH_ZONE_MIN_M, MOUTH_ZONE_FACTOR * cfg.mouth_radius_m)
    if along >= 0.0 and radial > zone:
        return None
    if along >= 0.0:
        if radial > cfg.mouth_radius_m:
            return Verdict("abort", f"crossed the mouth plane {radial:.2f} m off the axis")
        if along > cfg.dock_length_m:
            return Verdict("docked", f"past the throat ({along:.2f} m inside, {radial:.2f} m "
                                     "off the axis): assumed docked")
        return Verdict("hold")
    if not terminal:
        return None
    half = 0.5 * cfg.problem.dock.entrance_angle_rad
    limit = cfg.mouth_radius_m - cfg.hull_radius_m + -along * math.tan(half)
    if -along < CONE_CHECK_M and radial > limit:
        return Verdict("abort", f"approach lost: {radial:.2f} m off the axis {-along:.1f} m "
                                f"before the mouth (limit {limit:.2f} m)")
    return Verdict("hold")


def plan_overdue(cfg: GuidanceConfig, m: Memory, now_s: float) -> bool:
    """Whether the pending plan (not the preflight check, which nothing waits on) has
    been out longer than ``plan_timeout_s``."""
    p = m.pending
    return p is not None and not p.preflight and now_s - p.t_request_s > cfg.plan_timeout_s


def replan_trigger(cfg: GuidanceConfig, m: Memory, error_m: float, now_s: float) -> str:
    """Why to replan now while tracking (the trigger's text), or "" for not yet: the dock
    estimate moved, the tracking error (no sooner than ``min_replan_gap_s`` after the last
    plan), or the replan period."""
    since = now_s - m.last_plan_t_s
    moved = 0.0
    if m.dock_ned_m is not None and m.plan_dock_ned_m is not None:
        moved = math.dist(m.dock_ned_m, m.plan_dock_ned_m)
    if moved > cfg.dock_moved_m:
        return f"dock moved {moved:.1f} m"
    if error_m > cfg.replan_error_m and since >= cfg.min_replan_gap_s:
        return f"tracking error {error_m:.1f} m"
    if since >= cfg.replan_period_s:
        return "period"
    return ""
