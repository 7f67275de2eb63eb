"""The guidance's progress rules: pure verdicts on the vehicle against the dock and the plan.

No state and no actions: ``companion.guidance`` acts on what these return.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.config import Vec3
from companion.guidance_reference import (
    AXIS_INTERCEPT_MAX_RAD,
    AXIS_LOOKAHEAD_M,
    dock_frame,
    nose_aim,
)
from companion.guidance_types import GuidanceConfig, Memory, VehicleClock
from companion.telemetry import VehicleState

NO_TELEMETRY = "no telemetry"  # how a link loss of every message begins its reason
ARRIVED_M = 3.0  # the stand-off point is reached within this
CONE_CHECK_M = 3.0  # the terminal run checks the approach this far before the mouth


@dataclass(frozen=True, slots=True)
class Verdict:
    """``outcome``: ``abort`` (with the reason), ``docked`` (with the reason) or ``hold``
    (nothing to do, and no further checks this step)."""

    outcome: str
    reason: str = ""


def telemetry_gap(cfg: GuidanceConfig, clock: VehicleClock,
                  v: VehicleState | None) -> str | None:
    """Why the link counts as lost at the clock's vehicle time, or None: no telemetry for
    over ``link_timeout_s``, or no position (or no attitude) for that long while the other
    still comes. Every attitude sample makes a snapshot with the last position in it, and
    ArduSub stops LOCAL_POSITION_NED when its EKF loses the position or the origin (a
    ground station can turn that stream off too): on the attitude alone the companion
    would stream on against a position that no longer moves."""
    now = clock.now_t_boot_s
    silent_s = now - clock.last_t_boot_s
    if silent_s > cfg.link_timeout_s:
        return (f"{NO_TELEMETRY} for {silent_s:.1f} s of vehicle time: stop streaming, the "
                "autopilot holds")
    if v is None:
        return None
    for part, other, t in (("position", "attitude", v.position_t_boot_s),
                           ("attitude", "position", v.attitude_t_boot_s)):
        if now - t > cfg.link_timeout_s:
            return (f"no {part} for {now - t:.1f} s of vehicle time (the {other} still "
                    "comes): stop streaming, the autopilot holds")
    return None


def zone_crossed(cfg: GuidanceConfig, legs: list[tuple[Vec3, Vec3]]) -> int | None:
    """The first no-fly zone (its index; radii grown by the hull and the margin, as the
    planner's) that one of the straight ``legs`` (start, end) passes through or ends in,
    or None: the check for a straight line flown outside a plan (the back-off to the
    stand-off point, the run down the dock axis). A leg that starts inside a zone and
    leads out of it, ending outside (a vehicle already in the margin, backing off), does
    not count for that zone: along a straight line the distance to a centre only grows
    once it grows."""
    centers, radii = cfg.problem.sphere_centers_ned_m, cfg.problem.sphere_radii_m
    for a, b in legs:
        pa, d = np.asarray(a, dtype=float), np.asarray(b, dtype=float) - np.asarray(a)
        f = np.clip((centers - pa) @ d / max(float(d @ d), 1e-12), 0.0, 1.0)
        gap = np.linalg.norm(pa + f[:, None] * d - centers, axis=1) - radii
        leaving = ((np.linalg.norm(pa - centers, axis=1) < radii) & ((pa - centers) @ d >= 0.0)
                   & (np.linalg.norm(pa + d - centers, axis=1) >= radii))  # and ends out
        hit = (gap < 0.0) & ~leaving
        if hit.any():
            return int(np.argmax(hit))
    return None


def at_standoff(cfg: GuidanceConfig, dock: Vec3, v: VehicleState, point_ned_m: Vec3) -> bool:
    """Whether an aborting vehicle has backed off far enough to plan again: near the
    stand-off point, or farther than it back along the dock axis and still moving away,
    no farther to the side than half as far as it is back (within 27 deg of the axis seen
    from the mouth). With the default stand-off (the approach length) any such start but
    one near the point is outside the corridor's length from the mouth, where the planner
    needs no particular place to plan from; a shorter ``standoff_m`` can accept a start the
    planner refuses at once (near the mouth, outside the cone). Farther to the side (a
    back-off that turned away from the dock comes back from 14-23 m off the axis) the
    vehicle flies on to the point: retries planned from 15-17 m back and 16-25 m to the
    side were sharp S-turns onto the axis that the vehicle lost again near the mouth.
    "Back" is from the plan's end (:func:`nose_aim`), where the planner's corridor starts."""
    along, radial = dock_frame(cfg.problem, nose_aim(cfg, dock), v.position_ned_m)
    away = float(np.asarray(v.velocity_ned_mps) @ cfg.problem.dock.axis_ned) < 0.0
    return math.dist(v.position_ned_m, point_ned_m) < ARRIVED_M or (
        along < -cfg.standoff_m and radial <= -0.5 * along and away)


def _crossing(cfg: GuidanceConfig, dock: Vec3, plane_m: float, previous_ned_m: Vec3,
              position_ned_m: Vec3) -> float | None:
    """The distance from the axis where the step ``previous -> position`` passed the plane
    ``plane_m`` along the axis from the mouth in the entry direction; None if it did not."""
    a0, _ = dock_frame(cfg.problem, dock, previous_ned_m)
    a1, _ = dock_frame(cfg.problem, dock, position_ned_m)
    if not a0 < plane_m <= a1:
        return None
    f = (plane_m - a0) / (a1 - a0)
    p0, p1 = previous_ned_m, position_ned_m
    return dock_frame(cfg.problem, dock, (p0[0] + f * (p1[0] - p0[0]), p0[1] + f * (
        p1[1] - p0[1]), p0[2] + f * (p1[2] - p0[2])))[1]


def mouth_verdict(cfg: GuidanceConfig, dock: Vec3, previous_ned_m: Vec3 | None,
                  position_ned_m: Vec3, *, terminal: bool) -> Verdict | None:
    """The checks at the dock, on the nose's step from its previous telemetry position
    (:func:`companion.guidance_reference.nose_ned_m`: what the funnel catches):

    - a pass through the mouth plane in the entry direction within ``crossing_zone_m`` of
      the axis: off the mouth (farther than its clearance, the radius less the hull's,
      where the hull meets the rim: the emulator judges a collision there), abort; else
      hold;
    - a pass through the throat plane within the mouth radius: docked;
    - inside the funnel (between the planes, within the mouth radius): hold;
    - on the terminal run, within ``CONE_CHECK_M`` before the mouth: the approach against
      the funnel wall (abort past it, else hold).

    None: not at the dock. Passes are judged, not positions: a vehicle behind the dock is
    past the mouth plane without having gone through the mouth."""
    along, radial = dock_frame(cfg.problem, dock, position_ned_m)
    if previous_ned_m is not None:
        r = _crossing(cfg, dock, 0.0, previous_ned_m, position_ned_m)
        if r is not None and r <= cfg.crossing_zone_m:
            clearance = cfg.mouth_radius_m - cfg.hull_radius_m
            if r > clearance:  # the hull meets the rim
                return Verdict("abort", f"crossed the mouth plane {r:.2f} m off the axis "
                                        f"(clearance {clearance:.2f} m)")
            return Verdict("hold")
        r = _crossing(cfg, dock, cfg.dock_length_m, previous_ned_m, position_ned_m)
        if r is not None and r <= cfg.mouth_radius_m:
            return Verdict("docked", f"past the throat ({along:.2f} m inside, {radial:.2f} m "
                                     "off the axis): assumed docked")
    if 0.0 <= along <= cfg.dock_length_m and radial <= cfg.mouth_radius_m:
        return Verdict("hold")
    if not terminal or along >= 0.0:
        return None
    half = 0.5 * cfg.problem.dock.entrance_angle_rad
    limit = cfg.mouth_radius_m - cfg.hull_radius_m + -along * math.tan(half)
    if -along < CONE_CHECK_M and radial > limit:
        return Verdict("abort", f"approach lost: {radial:.2f} m off the axis {-along:.1f} m "
                                f"before the mouth (limit {limit:.2f} m)")
    return Verdict("hold")


# On the terminal run a dock estimate counts as moved off the plan's dock when it lies
# across the axis from it by more than the mouth's clearance on one report, or by more
# than half of it on this many reports in a row (assumed: a small offset on one report is
# as likely beacon noise; along the axis an offset only shifts the timing, which the
# plan's retiming absorbs)
TERMINAL_OFF_REPORTS = 2


def off_reports(cfg: GuidanceConfig, plan_dock: Vec3, estimate: Vec3, before: int) -> int:
    """The count of dock reports in a row off the plan's dock, with ``estimate`` the
    newest: ``TERMINAL_OFF_REPORTS`` at once when it lies farther across the dock axis from
    ``plan_dock`` than the mouth's clearance (mouth radius less hull radius), one more than
    ``before`` when farther than half of it, else 0. A plan to ``plan_dock`` would pass
    the true mouth at its rim or outside it."""
    _along, across = dock_frame(cfg.problem, plan_dock, estimate)
    clearance = cfg.mouth_radius_m - cfg.hull_radius_m
    if across > clearance:
        return max(TERMINAL_OFF_REPORTS, before + 1)
    return before + 1 if across > 0.5 * clearance else 0


def line_up_short(cfg: GuidanceConfig, dock: Vec3, position_ned_m: Vec3) -> str | None:
    """Why the run down the axis to ``dock`` cannot be flown from ``position_ned_m``, or
    None: too near the mouth to get onto the axis. The run is line-of-sight guidance
    (lookahead ``L``, intercept at most ``a``: ``guidance_reference``): from ``e`` off the
    axis it turns in (``r sin a`` of run, ``r`` the turn radius at cruise speed and the
    heading-rate limit), closes at ``a`` down to ``L tan a`` (``(e - L tan a) / tan a``),
    then ever more gently, the offset falling as ``exp(-s / L)``, to the mouth's
    clearance (mouth radius less hull radius). Assumed: the heading is along the axis
    (one already turned towards it needs less), and a shortfall is judged only before the
    mouth plane."""
    along, radial = dock_frame(cfg.problem, dock, position_ned_m)
    enough = cfg.mouth_radius_m - cfg.hull_radius_m
    if along >= 0.0 or radial <= enough:
        return None
    r = cfg.cruise_speed_mps / cfg.problem.limits.yaw_rate_max_rad_s
    a, look = AXIS_INTERCEPT_MAX_RAD, AXIS_LOOKAHEAD_M
    knee = look * math.tan(a)
    need = (r * math.sin(a) + max(radial - knee, 0.0) / math.tan(a)
            + look * math.log(max(min(radial, knee) / enough, 1.0)))
    if -along >= need:
        return None
    return (f"{radial:.2f} m off the dock axis {-along:.1f} m before the mouth: too near to "
            f"line up (that takes {need:.1f} m)")


def axis_run_refused(cfg: GuidanceConfig, dock: Vec3, v: VehicleState | None) -> str | None:
    """Why the run down the axis to ``dock`` is not to be flown, or None: the straight
    legs from the vehicle and from the axis' start (``approach_length`` out) to the mouth
    cross a no-fly zone, or the vehicle is too near the mouth to line up."""
    axis_start = tuple(np.asarray(dock) - cfg.problem.dock.approach_length_m
                       * cfg.problem.dock.axis_ned)
    here = v.position_ned_m if v is not None else axis_start
    zone = zone_crossed(cfg, [(here, dock), (axis_start, dock)])
    if zone is not None:
        return (f"the run down the dock axis to {[round(x, 2) for x in dock]} crosses "
                f"no-fly zone {zone}")
    return None if v is None else line_up_short(cfg, dock, here)


def plan_overdue(cfg: GuidanceConfig, m: Memory, now_s: float) -> bool:
    """Whether the pending plan has been out longer than ``plan_timeout_s`` (one back and
    waiting for its start is not out)."""
    p = m.pending
    return p is not None and p.result is None and now_s - p.t_request_s > cfg.plan_timeout_s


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
