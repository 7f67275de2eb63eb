"""The docking guidance: a pure state machine (no sockets, no clocks, no files).

API (also used in-process by closed-loop simulations)::

    g = Guidance(GuidanceConfig.from_scenario(scenario, auto_start=True))
    memory = g.initial()
    memory, actions = g.step(memory, wall_s, inputs)   # call often (every loop turn)

``inputs`` are :class:`Telemetry` (a fused ``VehicleState``), :class:`DockSeen`
(LANDING_TARGET), :class:`StatusSeen` (STATUSTEXT) and :class:`PlanDone` (the answer to a
:class:`RequestPlan`). ``wall_s``, a monotonic host clock, only extrapolates vehicle time
between telemetry samples (at the observed rate) and notices a dead link; every other
timer runs on vehicle time. ``actions`` are
executed by the caller in order: :class:`SendSetpoint`, :class:`RequestPlan` (plan it
anywhere, answer with :class:`PlanDone`; the stream goes on meanwhile), :class:`SetMode`,
:class:`Arm`, :class:`StateChanged` (every change, with its reason), :class:`LogEvent`,
:class:`DockEstimate`. ``memory.exit_code`` is set once a final state is reached
(``docked`` 0, ``failed``: 3 no feasible plan, the preflight's or the first plan's, 4 gave
up: the retries spent, a plan not back or infeasible later, or ``max_time_s`` reached).

States (``GuidanceState``): waiting_link -> waiting_guided (a preflight plan checks the
scenario is feasible before anything is streamed; with ``auto_start`` it then asks for
GUIDED and arms) -> planning (streams the "coast" line: straight on at cruise speed, while
the first plan is computed from the state predicted one planning latency ahead; a plan not
back within ``plan_timeout_s`` fails, holding) -> tracking
(the plan sampled at vehicle time; replans on tracking error, dock moved, period) ->
terminal (within ``terminal_distance_m`` of the mouth: the rest of the plan, which ends in
the mouth on an admissible course, then on along its final velocity through the funnel; down
the dock axis instead when the dock has moved since the plan was made, here across the
axis by half the mouth's clearance on two reports, or all of it on one) -> docked (the dock's
report ``Dock: docked`` -- the emulator's ground truth; a real vehicle would use a dock
latch -- or the vehicle past the throat inside the funnel radius). Side states: paused (left
GUIDED or disarmed: nothing streamed; replans when GUIDED returns), link_lost (telemetry
stale: nothing streamed, so the autopilot holds; replans when it returns; a return too near
the dock to plan goes on with the last plan or down the axis, else backs off), abort (tracking
error past ``abort_error_m``, the approach lost near the mouth, or a dock seen too late to
line up on: back off to the stand-off point on the dock axis, from near the dock turning
away from the axis first, then plan again, at most ``max_retries`` times, then hold and fail;
a straight line flown outside a plan, the back-off or the run down the axis, is checked
against the no-fly zones first), failed (the reason said; when anything was streamed, one
hold setpoint first). ``max_time_s``: failed from any state that far into the run
(:func:`run_time_s`), holding as any other way into failed (not a vehicle the operator took).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable

from companion.config import Vec3
from companion.guidance_backoff import backoff_reference, passed_escape
from companion.guidance_checks import (
    TERMINAL_OFF_REPORTS,
    at_standoff,
    axis_run_refused,
    mouth_verdict,
    off_reports,
    plan_overdue,
    replan_trigger,
    telemetry_gap,
)
from companion.guidance_clock import clock_at, clock_on_telemetry, clock_resync, run_time_s
from companion.guidance_planning import (
    coast_for,
    join_plan,
    lead_s,
    request_plan,
    resume_near_dock,
    retry_line,
    take_up,
    too_near_to_plan,
    wait_for_guided,
)
from companion.guidance_reference import axis_line, nose_ned_m, retime, sample
from companion.guidance_step import (
    Step,
    clock_went_back,
    dock_seen,
    fail_holding,
    guided,
    max_time_reached,
    plan_timed_out,
    send_setpoint,
)
from companion.guidance_types import (
    EXIT_DOCKED,
    EXIT_GAVE_UP,
    EXIT_NO_PLAN,
    FINAL_STATES,
    STREAMING_STATES,
    Action,
    DockSeen,
    GuidanceConfig,
    GuidanceInput,
    GuidanceState,
    Memory,
    PendingPlan,
    PlanDone,
    Reference,
    StatusSeen,
    Telemetry,
)
from companion.planner import PlanResult
from companion.telemetry import VehicleState

__all__ = ["Guidance", "GuidanceConfig", "GuidanceState", "Memory"]

S = GuidanceState
RETURNS = ("link return", "mode return")  # a back-off interrupted by these goes on


# the vehicle-time estimate runs on through a silence at most this far past the link
# timeout: the link is called lost, and no other timer runs on unseen time
AHEAD_MARGIN_S = 0.5


class Guidance:
    """The state machine's rules for one configuration; keeps no state between calls."""

    def __init__(self, config: GuidanceConfig) -> None:
        self.config = config

    def initial(self, preflight: PlanResult | None = None) -> Memory:
        """The starting memory. ``preflight``: a plan from the scenario's configured start,
        made before the link was up; without it the guidance asks for one from the live
        state before anything is streamed. An infeasible one fails at the first step."""
        if preflight is None:
            return Memory()
        return Memory(preflight=preflight, preflight_ok=preflight.feasible,
                      plan_wall_s=(preflight.wall_time_s,))

    # ------------------------------------------------------------------ the step
    def step(self, memory: Memory, wall_s: float,
             inputs: Iterable[GuidanceInput] = ()) -> tuple[Memory, list[Action]]:
        st, cfg = Step(memory), self.config
        if memory.state in FINAL_STATES:
            return memory, []
        pre = memory.preflight
        if pre is not None and not pre.feasible:
            st.go(S.FAILED, "no feasible plan for this scenario: "
                            f"{pre.message or pre.status.value}", exit_code=EXIT_NO_PLAN)
            return st.m, st.actions
        for item in inputs:
            if isinstance(item, Telemetry):
                self._telemetry(st, item.state, wall_s)
            elif isinstance(item, DockSeen):
                dock_seen(st, item)
                if st.m.dock_ned_m is not None:
                    st.set(dock_off_reports=off_reports(
                        cfg, self._dock(st.m), st.m.dock_ned_m, st.m.dock_off_reports))
                    if st.m.state == S.ABORT:
                        self._follow_dock(st, st.m.dock_ned_m)
            elif isinstance(item, StatusSeen):
                self._status(st, item.text)
            elif isinstance(item, PlanDone):
                self._plan_done(st, item)
            if st.m.state in FINAL_STATES:
                return st.m, st.actions
        st.set(clock=clock_at(st.m.clock, wall_s, cfg.link_timeout_s + AHEAD_MARGIN_S))
        mt = cfg.max_time_s
        if mt is not None and run_time_s(st.m.clock, wall_s) >= mt:
            max_time_reached(st, mt)
            return st.m, st.actions
        gap = telemetry_gap(cfg, st.m.clock, st.m.vehicle)
        if st.m.state not in (S.WAITING_LINK, S.LINK_LOST) and gap:
            st.go(S.LINK_LOST, gap)
        if plan_overdue(cfg, st.m, st.now):
            plan_timed_out(st, cfg)
        p = st.m.pending
        if p is not None and p.result is not None and st.now + 1e-9 >= p.t_start_s:
            st.set(pending=None)
            self._use_plan(st, p, p.result, p.latency_s)
        self._timed(st)
        return st.m, st.actions

    # ------------------------------------------------------------------ clock
    def _telemetry(self, st: Step, v: VehicleState, wall_s: float) -> None:
        before = st.m.vehicle
        was, last = st.now, st.m.clock.last_t_boot_s
        silence_over = st.m.state == S.LINK_LOST and telemetry_gap(self.config, st.m.clock, None)
        update = clock_resync if silence_over else clock_on_telemetry  # not a position's loss
        st.set(clock=update(st.m.clock, v.t_boot_s, wall_s), vehicle=v)
        if st.now < was:
            clock_went_back(st, "the vehicle's clock restarted (a reboot?)"
                            if v.t_boot_s < last - 1.0 else
                            "telemetry back behind the vehicle time run on through the "
                            "silence (the vehicle's clock stood still)", was - st.now)
        state = st.m.state
        if state == S.WAITING_LINK:
            st.go(S.WAITING_GUIDED, f"telemetry received (mode {v.mode_name}, "
                                    f"{'armed' if v.armed else 'disarmed'})")
        elif state == S.LINK_LOST and not telemetry_gap(self.config, st.m.clock, v):
            if st.m.preflight_ok and guided(v):
                self._start_planning(st, "link return", "telemetry back in GUIDED")
            elif st.m.reference is None:
                st.go(S.WAITING_GUIDED, "telemetry back")
            else:
                st.go(S.PAUSED, f"telemetry back, vehicle in {v.mode_name}")
        elif state in STREAMING_STATES and not guided(v):
            why = "disarmed" if not v.armed else f"mode {v.mode_name}"
            st.go(S.PAUSED, f"operator took over ({why}): stop streaming")
        elif state == S.PAUSED and guided(v):
            self._start_planning(st, "mode return", "GUIDED and armed again")
        elif state == S.WAITING_GUIDED and st.m.preflight_ok and guided(v):
            self._start_planning(st, "start", "vehicle in GUIDED and armed")
        elif state in (S.TRACKING, S.TERMINAL, S.ABORT):
            self._check_progress(st, v, None if before is None else nose_ned_m(self.config, before))

    # ------------------------------------------------------------------ inputs
    def _status(self, st: Step, text: str) -> None:
        if not text.startswith("Dock:"):
            return
        words = text.split()
        outcome = words[1] if len(words) > 1 else ""
        if outcome == "docked":
            st.go(S.DOCKED, f"dock reports: {text}", exit_code=EXIT_DOCKED)
        elif st.m.state in (S.TRACKING, S.TERMINAL):
            self._abort(st, f"dock reports: {text}")

    def _plan_done(self, st: Step, done: PlanDone) -> None:
        p = st.m.pending
        if p is None or p.request_id != done.request_id:
            st.event("debug", f"plan {done.request_id} no longer wanted")
            return
        latency = max(st.now - p.t_request_s, 0.0)
        r = done.result
        st.set(pending=None, latencies_s=(*st.m.latencies_s[-4:], latency),
               plan_wall_s=(*st.m.plan_wall_s[-4:], r.wall_time_s))
        early = p.t_start_s - st.now
        if (not p.preflight and r.feasible and st.m.state in (S.PLANNING, S.TRACKING)
                and early > self.config.setpoint_period_s):
            # back before the vehicle reaches its start (a latency learnt long): the plan
            # begins on the line the vehicle flies, at t_start; until then that line
            # streams, and the plan is taken up there (judged against the vehicle now, it
            # would be the whole way to its start off)
            st.set(pending=dataclasses.replace(p, result=r, latency_s=latency))
            st.event("info", f"plan ({p.trigger}) back {early:.1f} s before its start: "
                             "taken up there")
            return
        self._use_plan(st, p, r, latency)

    def _use_plan(self, st: Step, p: PendingPlan, r: PlanResult, latency: float) -> None:
        why = r.message or r.status.value
        if p.preflight:
            if not r.feasible:
                st.go(S.FAILED, f"no feasible plan for this scenario: {why}",
                      exit_code=EXIT_NO_PLAN)
            else:
                st.set(preflight_ok=True, preflight=r, preflight_t0_s=p.t_start_s)
                st.event("info", f"preflight plan feasible ({r.flight_time_s:.1f} s, "
                                 f"{r.path_length_m:.0f} m, planned in {latency:.1f} s)")
                v = st.m.vehicle
                if v is not None and st.m.state == S.WAITING_GUIDED and guided(v):
                    self._start_planning(st, "start", "vehicle in GUIDED and armed")
            return
        take_up(self.config, st, p, r, latency)

    # ------------------------------------------------------------------ planning
    def _start_planning(self, st: Step, trigger: str, reason: str) -> None:
        v = st.m.vehicle
        assert v is not None
        m, cfg = st.m, self.config
        if trigger in RETURNS and m.reference is not None and m.reference.kind == "point":
            self._back_off(st, f"{reason}: on with the back-off", m.retries)  # from here
            return
        if trigger in RETURNS and resume_near_dock(cfg, st, v, self._dock(m), reason,
                                                   abort=self._abort):
            return
        if trigger == "start" and join_plan(
                st, v, m.preflight, cfg.problem.dock.position_ned_m,
                max_gap_m=0.5 * cfg.replan_error_m, what="preflight plan", reason=reason):
            return
        ref = m.reference
        if trigger != "start" and ref is not None and ref.kind == "plan" and join_plan(
                st, v, ref.plan, self._dock(m), max_gap_m=cfg.replan_error_m,
                what="last plan", reason=reason):
            assert st.m.reference is not None
            # a fresh plan, the old one streams meanwhile
            request_plan(self.config, st, trigger, st.m.reference)
            return
        ref = (retry_line(cfg, v, self._dock(m)) if trigger.startswith("retry")
               else coast_for(cfg, v))
        st.set(reference=ref)
        st.go(S.PLANNING, reason if trigger == "start" else f"{reason}: replan")
        request_plan(self.config, st, trigger, ref)

    # ------------------------------------------------------------------ progress
    def _dock(self, m: Memory) -> tuple[float, float, float]:
        return m.plan_dock_ned_m or m.dock_ned_m or self.config.problem.dock.position_ned_m

    def _check_progress(self, st: Step, v: VehicleState, nose_was_ned_m: Vec3 | None) -> None:
        cfg, m = self.config, st.m
        ref = m.reference
        if ref is None:
            return
        if m.state == S.ABORT:
            if ref.then_ned_m is not None:
                if passed_escape(cfg, v, ref.origin_ned_m):
                    st.set(reference=Reference("point", st.now, origin_ned_m=ref.then_ned_m))
                    st.event("info", "turned away from the dock: on to the stand-off point")
                return
            if at_standoff(cfg, self._dock(m), v, ref.origin_ned_m):
                self._start_planning(st, f"retry {m.retries}",
                                     f"at the stand-off point: retry {m.retries} of "
                                     f"{cfg.max_retries}")
            return
        want = sample(ref, v.position_t_boot_s, v.position_ned_m)
        if ref.kind == "plan" and cfg.retime_gain > 0.0:
            ref = retime(ref, want, v.position_ned_m, cfg.retime_gain, v.position_t_boot_s)
            st.set(reference=ref)
            want = sample(ref, v.position_t_boot_s, v.position_ned_m)
        error = math.dist(v.position_ned_m, want.position_ned_m)
        if error > cfg.abort_error_m:
            self._abort(st, f"tracking error {error:.1f} m > {cfg.abort_error_m:g} m")
            return
        dock = self._dock(m)
        verdict = mouth_verdict(cfg, dock, nose_was_ned_m, nose_ned_m(cfg, v),
                                terminal=m.state == S.TERMINAL)
        if verdict is not None:
            if verdict.outcome == "abort":
                self._abort(st, verdict.reason)
            elif verdict.outcome == "docked":
                st.go(S.DOCKED, verdict.reason, exit_code=EXIT_DOCKED)
            return
        if m.state == S.TRACKING and math.dist(v.position_ned_m, dock) < cfg.terminal_distance_m:
            st.go(S.TERMINAL, f"{math.dist(v.position_ned_m, dock):.1f} m from the mouth: "
                              "terminal run: the rest of the plan into the mouth")
            return
        if m.state == S.TRACKING and m.pending is None:
            self._maybe_replan(st, error)

    def _maybe_replan(self, st: Step, error: float) -> None:
        cfg, m = self.config, st.m
        ref = m.reference
        assert ref is not None
        trigger = replan_trigger(cfg, m, error, st.now)
        if not trigger:
            return
        t_start = st.now + lead_s(self.config, m)
        if error > cfg.replan_error_m and m.vehicle is not None:
            ref = coast_for(self.config, m.vehicle)  # off the plan: start from where the vehicle is
        if too_near_to_plan(cfg, sample(ref, t_start).position_ned_m, self._dock(m)):
            st.set(last_plan_t_s=st.now)  # the terminal run
            return
        request_plan(self.config, st, trigger, ref)

    def _abort(self, st: Step, reason: str) -> None:
        cfg, m = self.config, st.m
        if m.retries >= cfg.max_retries:
            fail_holding(st, f"{reason}; gave up after {m.retries} retries: holding",
                         EXIT_GAVE_UP)
            return
        self._back_off(st, reason, m.retries + 1)

    def _back_off(self, st: Step, reason: str, retries: int) -> None:
        ref, text, warning = backoff_reference(self.config, self._dock(st.m), st.m.vehicle,
                                               st.now)
        if warning:
            st.event("warning", warning)
        if ref is None:
            fail_holding(st, f"{reason}; {text}: holding", EXIT_GAVE_UP)
            return
        st.go(S.ABORT, f"{reason}: {text}", reference=ref, retries=retries, pending=None)

    def _follow_dock(self, st: Step, estimate: Vec3) -> None:
        """A back-off whose dock estimate moves past ``dock_moved_m`` starts again from here,
        to the new dock's stand-off point: the retry plans to the estimate, from its axis."""
        moved = math.dist(estimate, self._dock(st.m))
        if moved > self.config.dock_moved_m:
            st.set(plan_dock_ned_m=estimate)
            self._back_off(st, f"dock estimate moved {moved:.1f} m", st.m.retries)

    # ------------------------------------------------------------------ timers
    def _timed(self, st: Step) -> None:
        cfg, m = self.config, st.m
        if m.state == S.WAITING_GUIDED:
            wait_for_guided(st, cfg)
            return
        if m.state not in STREAMING_STATES or m.reference is None:
            return
        if m.state == S.TERMINAL:
            # this near, a dock estimate across the axis from the plan's dock by more than
            # half the mouth's clearance is one the plan would miss, though under
            # dock_moved_m; the plan already ends in the mouth on an admissible course: fly
            # it in; only a plan to a dock that has since moved gives way to the run down
            # the axis
            est = m.dock_ned_m  # off on enough reports, and still off the plan's dock now
            moved = est is not None and m.dock_off_reports >= TERMINAL_OFF_REPORTS and (
                off_reports(cfg, self._dock(m), est, 0) > 0)
            dock = est if moved and est is not None else self._dock(m)
            plan_fits = m.reference.kind == "plan" and not moved
            if not plan_fits and (m.reference.kind != "axis" or moved):
                refused = axis_run_refused(cfg, dock, m.vehicle)
                if refused is not None:  # backing off from the dock the vehicle now knows
                    st.set(plan_dock_ned_m=dock, dock_off_reports=0)
                    self._abort(st, refused)
                    return
                st.set(reference=axis_line(cfg, dock, st.now), plan_dock_ned_m=dock,
                       dock_off_reports=0)
                st.event("info", f"down the dock axis to {[round(x, 2) for x in dock]}")
        if st.now + 1e-9 < m.next_setpoint_t_s:
            return
        send_setpoint(st, self.config)
