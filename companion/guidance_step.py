"""The scratch state of one guidance step: the memory being replaced and the actions out.

Not kept between steps (the guidance stays pure); see ``companion.guidance``.
"""

from __future__ import annotations

import dataclasses
import math

from companion.guidance_reference import sample
from companion.guidance_types import (
    EXIT_GAVE_UP,
    EXIT_NO_PLAN,
    GUIDED_MODE,
    STREAMING_STATES,
    Action,
    Arm,
    DockEstimate,
    DockSeen,
    GuidanceConfig,
    GuidanceState,
    LogEvent,
    Memory,
    SendSetpoint,
    SetMode,
    StateChanged,
)
from companion.setpoint import Setpoint
from companion.telemetry import VehicleState

DOCK_FILTER = 0.5
_MEMORY_FIELDS = tuple(f.name for f in dataclasses.fields(Memory))


class Step:
    """One step's memory and actions."""

    __slots__ = ("actions", "m")

    def __init__(self, m: Memory) -> None:
        self.m = m
        self.actions: list[Action] = []

    def set(self, **changes: object) -> None:
        """``dataclasses.replace`` of the memory, without its keyword call of ``__init__``
        (``Memory`` has no ``__post_init__``): a step makes several, for every sample."""
        unknown = changes.keys() - _MEMORY_FIELDS
        if unknown:
            raise TypeError(f"Memory has no field {', '.join(sorted(unknown))}")
        m, new = self.m, object.__new__(Memory)
        for name in _MEMORY_FIELDS:
            object.__setattr__(new, name, changes[name] if name in changes else getattr(m, name))
        self.m = new

    @property
    def now(self) -> float:
        return self.m.clock.now_t_boot_s

    def go(self, state: GuidanceState, reason: str, **changes: object) -> None:
        prev = self.m.state
        self.set(state=state, reason=reason, **changes)
        self.actions.append(StateChanged(max(self.now, 0.0), state, prev, reason))
        if state in STREAMING_STATES and prev not in STREAMING_STATES:
            self.set(next_setpoint_t_s=self.now)

    def event(self, level: str, message: str) -> None:
        self.actions.append(LogEvent(max(self.now, 0.0), level, message))


def guided(v: VehicleState) -> bool:
    return v.custom_mode == GUIDED_MODE and v.armed


def send_setpoint(st: Step, cfg: GuidanceConfig) -> None:
    """Stream the reference: one setpoint for the vehicle-time slot that fell due."""
    m = st.m
    assert m.reference is not None
    # stamp the slot that fell due (a fixed grid in vehicle time), the latest one if a
    # slot was missed altogether; the reference is sampled for that instant
    period = cfg.setpoint_period_s
    slot = m.next_setpoint_t_s
    if slot < st.now - period or not math.isfinite(slot):
        slot = st.now
    t = slot
    here = m.vehicle.position_ned_m if m.vehicle is not None else None
    s = sample(m.reference, t + cfg.setpoint_lead_s, here, cfg.cruise_speed_mps)
    velocity = s.velocity_ned_mps
    if cfg.velocity_lead_s > 0.0:
        velocity = sample(m.reference, t + cfg.setpoint_lead_s + cfg.velocity_lead_s, here,
                          cfg.cruise_speed_mps).velocity_ned_mps
    sp = Setpoint(t_boot_s=max(t, 0.0), position_ned_m=s.position_ned_m,
                  velocity_ned_mps=velocity,
                  accel_ned_mps2=s.accel_ned_mps2 if cfg.send_acceleration else None,
                  yaw_rad=s.yaw_rad)
    st.actions.append(SendSetpoint(sp))
    st.set(next_setpoint_t_s=slot + period, setpoints=m.setpoints + 1)


def clock_went_back(st: Step, why: str, back_s: float) -> None:
    """The vehicle-time estimate came back (a stalled or restarted vehicle clock, see
    :mod:`companion.guidance_clock`; ``why`` says which): every time stamp the memory
    holds from the estimate that ran on is brought back to now, so no setpoint slot,
    period or timeout waits for the time the estimate had run ahead. A plan back and
    waiting for its start has that start moved back by ``back_s`` too, the way the clock
    went (on a restarted clock it would otherwise never come, and no timeout runs for a
    plan already back)."""
    m, now = st.m, st.now
    p = m.pending
    if p is not None:
        p = dataclasses.replace(p, t_request_s=min(p.t_request_s, now),
                                t_start_s=p.t_start_s - back_s if p.result is not None
                                else p.t_start_s)
    st.set(next_setpoint_t_s=min(m.next_setpoint_t_s, now),
           last_plan_t_s=min(m.last_plan_t_s, now),
           last_mode_request_t_s=min(m.last_mode_request_t_s, now),
           last_arm_request_t_s=min(m.last_arm_request_t_s, now), pending=p)
    st.event("warning", f"{why}: vehicle time taken back to its telemetry")


def dock_seen(st: Step, d: DockSeen) -> None:
    """Fold a dock report into the estimate (a first-order filter) and log it."""
    old = st.m.dock_ned_m
    new = d.position_ned_m if old is None else tuple(
        o + DOCK_FILTER * (n - o) for o, n in zip(old, d.position_ned_m, strict=True))
    pos = (float(new[0]), float(new[1]), float(new[2]))
    st.set(dock_ned_m=pos)
    st.actions.append(DockEstimate(max(st.now, 0.0), pos, "landing_target"))


def fail_holding(st: Step, reason: str, exit_code: int) -> None:
    """Fail with one hold setpoint where the vehicle is (if known): the autopilot holds."""
    v = st.m.vehicle
    if v is not None:
        st.actions.append(SendSetpoint(Setpoint.hold(v.position_ned_m, v.yaw_rad,
                                                     max(st.now, 0.0)), hold=True))
    st.go(GuidanceState.FAILED, reason, exit_code=exit_code)


def max_time_reached(st: Step, max_time_s: float) -> None:
    """The run's time is up: give up (exit 4). One hold setpoint first when anything was
    streamed and the vehicle was last seen in GUIDED and armed (streaming, or the link lost
    while it was); none to a vehicle the operator has taken over or was never handed."""
    v = st.m.vehicle  # the run's time is on the wall clock until telemetry has come
    why = (f"max time {max_time_s:g} s of vehicle time reached"
           if not math.isnan(st.m.clock.run_origin_t_boot_s) else
           f"max time {max_time_s:g} s reached on the wall clock: no telemetry received")
    if v is not None and st.m.state == GuidanceState.LINK_LOST:
        # the vehicle clock runs on as estimated from the wall clock: the event is stamped
        # at the last telemetry's time, 56 s, beside "600 s reached"
        why += f" (on the vehicle clock estimated since the last telemetry, at {v.t_boot_s:.1f} s)"
    if st.m.setpoints > 0 and v is not None and guided(v):
        fail_holding(st, f"{why}: holding", EXIT_GAVE_UP)
    else:
        st.go(GuidanceState.FAILED, why, exit_code=EXIT_GAVE_UP)


def auto_start(st: Step, cfg: GuidanceConfig, v: VehicleState) -> None:
    """Ask for GUIDED, then for arming, each at most once per ``mode_request_period_s``."""
    m = st.m
    if v.custom_mode != GUIDED_MODE:
        if st.now - m.last_mode_request_t_s >= cfg.mode_request_period_s:
            st.actions.append(SetMode(GUIDED_MODE))
            st.event("info", "auto-start: asking for GUIDED")
            st.set(last_mode_request_t_s=st.now)
    elif not v.armed and st.now - m.last_arm_request_t_s >= cfg.mode_request_period_s:
        st.actions.append(Arm())
        st.event("info", "auto-start: arming")
        st.set(last_arm_request_t_s=st.now)


def plan_timed_out(st: Step, cfg: GuidanceConfig) -> None:
    """The pending plan is out longer than ``plan_timeout_s``: the preflight check fails
    (nothing was streamed: exit 3), a first plan fails holding (the coast line was: exit
    4), a replan is dropped (asked again no sooner than any other replan)."""
    p = st.m.pending
    assert p is not None
    why = (f"the plan ({p.trigger}) is not back after {st.now - p.t_request_s:.0f} s "
           f"(plan_timeout_s {cfg.plan_timeout_s:g})")
    if p.preflight:
        st.go(GuidanceState.FAILED, f"{why}: no plan, nothing streamed",
              exit_code=EXIT_NO_PLAN)
    elif st.m.state == GuidanceState.PLANNING:
        fail_holding(st, f"{why}: holding", EXIT_GAVE_UP)
    else:
        st.event("warning", f"{why}: dropped")
        st.set(pending=None, last_plan_t_s=st.now)
