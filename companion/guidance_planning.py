"""The guidance's plan requests: how far ahead to plan, the problem asked for, the coast
line flown meanwhile, and joining a plan the vehicle is already on. Pure functions over a
:class:`Step` (see ``companion.guidance``)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from companion.config import Vec3
from companion.guidance_checks import axis_run_refused
from companion.guidance_reference import (
    adopt,
    axis_line,
    coast_line,
    dock_frame,
    is_loiter,
    loiter_circle,
    loiter_path,
    nearest,
    nose_aim,
    sample,
    start_of,
)
from companion.guidance_step import Step, auto_start, fail_holding
from companion.guidance_types import (
    EXIT_GAVE_UP,
    EXIT_NO_PLAN,
    GuidanceConfig,
    GuidanceState,
    Memory,
    PendingPlan,
    Reference,
    RequestPlan,
)
from companion.planner import PlanResult
from companion.telemetry import VehicleState

JOIN_HEADING_MAX_RAD = math.radians(30.0)
# assumed: back on the terminal run, a vehicle turning faster than this share of its
# heading-rate limit off the reference's turn is still in the turn the autopilot's hold
# left it in, and overshoots the line in the seconds left. After 4 s link cuts 8 m out it
# turned 7.5-7.8 deg/s (limit 10), rejoined the plan and struck the rim 2 of 3 times
# (the third docked 0.48 m off); after 3 s position losses 4.5 m out, 1.5-2.1 deg/s, docked
RESUME_TURN_SHARE = 0.5
AGAIN = " (again)"  # the trigger of a plan asked once more in planning: asked no more
# assumed: a loiter circle keeps this share of the stand-off distance before the plan's
# end along the dock axis
LOITER_DOCK_SHARE = 0.5


def lead_s(cfg: GuidanceConfig, m: Memory) -> float:
    """The planning latency to plan ahead for (vehicle seconds)."""
    guesses = [1.25 * max(m.latencies_s[-3:])] if m.latencies_s else []
    if m.plan_wall_s and m.clock.rate_known:
        guesses.append(1.25 * max(m.plan_wall_s[-3:]) * m.clock.rate)
    if not guesses:
        return cfg.plan_lead_s
    learnt = max(guesses) + cfg.setpoint_period_s
    return min(learnt, cfg.plan_lead_max_s)


def request_plan(cfg: GuidanceConfig, st: Step, trigger: str, ref: Reference, *,
                 preflight: bool = False, use_config_dock: bool = False) -> None:
    """Ask for a plan from ``ref`` one planning latency ahead, to the dock estimate (the
    config's dock with ``use_config_dock``), warm from ``ref``'s plan when the dock has
    not moved. From a loiter circle the plan starts ``plan_lead_max_s`` ahead: the
    vehicle is on the circle wherever that is, and a retry's plan (a turn back to the
    dock from beside it, slower to find than the replans the latency was learnt from)
    comes back before it on a busy machine too."""
    t_start = st.now + (cfg.plan_lead_max_s if is_loiter(ref) else lead_s(cfg, st.m))
    dock = cfg.problem.dock.position_ned_m
    if st.m.dock_ned_m is not None and not use_config_dock:
        dock = st.m.dock_ned_m
    problem = cfg.problem.with_start(start_of(ref, t_start)).with_dock_position(
        nose_aim(cfg, dock))
    rid = st.m.next_request_id
    moved = math.dist(dock, cfg.problem.dock.position_ned_m
                      if st.m.plan_dock_ned_m is None else st.m.plan_dock_ned_m)
    # a plan to another dock is a poor start for the search: plan afresh then
    warm = ref.plan if ref.kind == "plan" and moved <= cfg.dock_moved_m else None
    st.actions.append(RequestPlan(rid, problem, warm, trigger, t_start))
    st.set(next_request_id=rid + 1, last_plan_t_s=st.now, pending=PendingPlan(
        rid, trigger, st.now, t_start, dock, preflight))


def coast_for(cfg: GuidanceConfig, v: VehicleState) -> Reference:
    """The coast line from the vehicle, clear of the no-fly zones (see ``coast_line``)."""
    p = cfg.problem
    return coast_line(v, p.current_ned_mps, cfg.cruise_speed_mps, p.limits.surge_max_mps,
                      yaw_rate_max_rad_s=p.limits.yaw_rate_max_rad_s,
                      centers_ned_m=p.sphere_centers_ned_m, radii_m=p.sphere_radii_m)


def retry_line(cfg: GuidanceConfig, v: VehicleState, dock: Vec3) -> Reference:
    """What a retry's plan starts from: a loiter circle turning away from ``dock``
    (:func:`loiter_circle`), else one turning towards it, each only if for one revolution
    and ``COAST_CLEAR_S`` more (:func:`loiter_path`) it keeps out of the no-fly zones and
    ``LOITER_DOCK_SHARE`` of the stand-off distance or more before the plan's end along
    the dock axis (a current along the axis carries a circle that way), else the coast
    line. A vehicle back at the stand-off point from the escape point comes in across the
    axis at up to 2 m/s: on the coast line, a plan that took a second or two of wall time
    at 5x speed-up came back 10-40 m behind the vehicle, and the one asked again from
    there was later still; one asked while the vehicle was heading for the dock started
    by the mouth."""
    p = cfg.problem
    end, axis = np.asarray(nose_aim(cfg, dock)), np.asarray(p.dock.axis_ned)
    centers, radii = np.asarray(p.sphere_centers_ned_m), np.asarray(p.sphere_radii_m)
    for toward in (False, True):
        ref = loiter_circle(v, p.current_ned_mps, cfg.cruise_speed_mps,
                            p.limits.surge_max_mps, yaw_rate_max_rad_s=p.limits.yaw_rate_max_rad_s,
                            away_from_ned_m=dock, toward=toward)
        if ref is None:
            break  # no heading-rate limit: no circle either way
        path = loiter_path(ref)
        back = float(((path - end) @ axis).max()) <= -LOITER_DOCK_SHARE * cfg.standoff_m
        clear = not radii.size or bool((np.linalg.norm(
            path[:, None, :] - centers[None], axis=2) >= radii[None]).all())
        if back and clear:
            return ref
    return coast_for(cfg, v)


def join_plan(st: Step, v: VehicleState, plan: PlanResult | None, dock: Vec3, *,
              max_gap_m: float, what: str, reason: str, done_max: float = 0.5) -> bool:
    """Track ``plan`` from its point nearest the vehicle when the vehicle is on it (within
    ``max_gap_m``, heading within 30 deg, at most ``done_max`` of it flown): no planning
    delay."""
    if plan is None or plan.trajectory is None:
        return False
    tr = plan.trajectory
    i, gap = nearest(tr, v.position_ned_m)
    heading = abs(math.remainder(float(tr.yaw_rad[i]) - v.yaw_rad, 2.0 * math.pi))
    if gap > max_gap_m or heading > JOIN_HEADING_MAX_RAD or (
            float(tr.t_s[i]) > done_max * tr.duration_s):
        return False
    t0 = v.position_t_boot_s - float(tr.t_s[i])
    st.set(reference=Reference("plan", t0, plan=plan), plan_dock_ned_m=dock,
           last_plan_t_s=st.now)
    st.go(GuidanceState.TRACKING, f"{reason}, on the {what} ({gap:.1f} m off, "
                                  f"{float(tr.t_s[i]):.1f} s in): tracking it")
    return True


def too_near_to_plan(cfg: GuidanceConfig, start_ned_m: Vec3, dock: Vec3) -> bool:
    """Whether a plan from ``start_ned_m`` would start on the terminal run (within
    ``terminal_distance_m`` of the mouth, and a metre more): none is asked there."""
    return math.dist(start_ned_m, dock) < cfg.terminal_distance_m + 1.0


def resume_near_dock(cfg: GuidanceConfig, st: Step, v: VehicleState, dock: Vec3,
                     reason: str, *, abort: Callable[[Step, str], None]) -> bool:
    """Whether a link or GUIDED back was handled here: where a plan would start on the
    terminal run (:func:`too_near_to_plan`, the coast line one planning latency ahead), no
    plan is asked (one was refused 3.9 m from the mouth, failed where the emulator judged
    docked, or came back after the coast line had been streamed into the rim); else
    False, plan as usual. Handled: :func:`_resumed` there, or ``abort`` with its reason."""
    ahead = sample(coast_for(cfg, v), st.now + lead_s(cfg, st.m)).position_ned_m
    if not too_near_to_plan(cfg, ahead, dock):
        return False
    why = _resumed(cfg, st, v, dock, reason)
    if why is not None:
        abort(st, why)
    return True


def _resumed(cfg: GuidanceConfig, st: Step, v: VehicleState, dock: Vec3,
             reason: str) -> str | None:
    """On with the last plan when the vehicle is still on it (however much of it was
    flown), else down the dock axis when the vehicle is before the mouth, heading within
    30 deg of the run's heading and able to line up (:func:`axis_run_refused`); either
    only while the vehicle turns within ``RESUME_TURN_SHARE`` of the heading-rate limit of
    the reference's turn. None when resumed so; else why not."""
    near = math.dist(v.position_ned_m, dock)
    ref = st.m.reference
    rate_max = RESUME_TURN_SHARE * cfg.problem.limits.yaw_rate_max_rad_s
    if ref is not None and ref.kind == "plan" and ref.plan is not None and (
            ref.plan.trajectory is not None):
        tr = ref.plan.trajectory
        i, _ = nearest(tr, v.position_ned_m)
        turn = v.yaw_rate_rad_s - float(tr.yaw_rate_rad_s[i])
        if abs(turn) > rate_max:
            return (f"{reason} {near:.1f} m from the mouth, too near to plan: turning "
                    f"{math.degrees(turn):+.1f} deg/s off the plan's turn")
        if join_plan(st, v, ref.plan, dock, max_gap_m=cfg.replan_error_m, what="last plan",
                     reason=f"{reason} {near:.1f} m from the mouth", done_max=1.0):
            st.set(pending=None)
            return None
    if abs(v.yaw_rate_rad_s) > rate_max:
        return (f"{reason} {near:.1f} m from the mouth, too near to plan: turning "
                f"{math.degrees(v.yaw_rate_rad_s):+.1f} deg/s")
    axis = axis_line(cfg, dock, st.now)
    assert axis.yaw_rad is not None
    along, radial = dock_frame(cfg.problem, dock, v.position_ned_m)
    heading = abs(math.remainder(axis.yaw_rad - v.yaw_rad, 2.0 * math.pi))
    why = axis_run_refused(cfg, dock, v)
    if why is None and along >= 0.0 and radial > cfg.mouth_radius_m:
        why = f"past the mouth plane {radial:.2f} m off the axis"
    if why is None and heading > JOIN_HEADING_MAX_RAD:
        why = f"heading {math.degrees(heading):.0f} deg off the run down the dock axis"
    if why is not None:
        return f"{reason} {near:.1f} m from the mouth, too near to plan: {why}"
    st.go(GuidanceState.TERMINAL, f"{reason} {near:.1f} m from the mouth, too near to plan: "
                                  "down the dock axis", reference=axis, plan_dock_ned_m=dock,
          pending=None)
    return None


def take_up(cfg: GuidanceConfig, st: Step, p: PendingPlan, r: PlanResult, latency: float
            ) -> None:
    """A plan's answer at its start, in planning (adopted, asked once more when the vehicle
    left the line it started on, or failing holding when infeasible) or while tracking
    (adopted if near the vehicle); in any other state it is not used."""
    why = r.message or r.status.value
    if st.m.state == GuidanceState.PLANNING:
        if not r.feasible:
            # the planner is deterministic: the same problem again gives the same answer,
            # so the retries left are not spent on it; the coast line or the back-off was
            # streamed: hold. No feasible plan (exit 3) is the first plan's answer alone:
            # after a link or GUIDED came back mid-run, or at a retry, the run gave up (4)
            first = p.trigger in ("start", "start" + AGAIN)
            code = EXIT_NO_PLAN if first and st.m.retries == 0 else EXIT_GAVE_UP
            left = cfg.max_retries - st.m.retries
            fail_holding(st, f"no feasible plan ({p.trigger}): {why}: holding"
                             + (f" ({left} retries left unused)" if st.m.retries and left
                                else ""), code)
            return
        ref, gap = adopt(st.m.vehicle, r, p.t_start_s)
        v = st.m.vehicle
        if gap > cfg.abort_error_m and v is not None and not p.trigger.endswith(
                AGAIN):
            # the vehicle left the line the plan started on: adopted, the plan would
            # abort at once and spend a retry; plan once more from where it is
            coast = (retry_line(cfg, v, p.dock_ned_m) if is_loiter(st.m.reference)
                     else coast_for(cfg, v))
            st.set(reference=coast)
            st.event("warning", f"plan ready ({p.trigger}) but the vehicle is {gap:.1f} m "
                                "from it: planning again from the vehicle")
            request_plan(cfg, st, p.trigger + AGAIN, coast)
            return
        st.set(reference=ref, plan_dock_ned_m=p.dock_ned_m)
        st.go(GuidanceState.TRACKING, f"plan ready ({p.trigger}): {r.flight_time_s:.1f} s to the "
                          f"mouth, planned in {latency:.1f} s, {gap:.1f} m off it")
    elif st.m.state == GuidanceState.TRACKING:
        ref, gap = adopt(st.m.vehicle, r, p.t_start_s)
        if r.feasible and gap <= cfg.replan_error_m:
            st.set(reference=ref, plan_dock_ned_m=p.dock_ned_m)
            st.event("info", f"replanned ({p.trigger}) in {latency:.1f} s")
        elif r.feasible:
            st.event("warning", f"replan ({p.trigger}) discarded: the vehicle is "
                                f"{gap:.1f} m from it")
        else:
            st.event("warning", f"replan ({p.trigger}) infeasible, keeping the plan: {why}")
    else:
        st.event("info", f"plan ({p.trigger}) came in {latency:.1f} s, in state "
                         f"{st.m.state.value}: not used")


def wait_for_guided(st: Step, cfg: GuidanceConfig) -> None:
    """Before the vehicle is handed over: a preflight plan from the live state first, then
    (with ``auto_start``) the mode change and the arming."""
    m = st.m
    v = m.vehicle
    if v is None:
        return
    if not m.preflight_ok:
        if m.pending is None:
            request_plan(cfg, st, "preflight", coast_for(cfg, v), preflight=True,
                         use_config_dock=True)
        return
    if cfg.auto_start:
        auto_start(st, cfg, v)
