"""The guidance state machine's vocabulary: its states, configuration, inputs, actions and
memory. Plain frozen values, no behaviour beyond construction (see ``companion.guidance``).

Times: ``t_boot_s`` is vehicle time (the autopilot's ``time_boot_ms`` / 1000); ``wall_s`` is
a monotonic host clock in seconds, used only to notice a dead link and to extrapolate
vehicle time between telemetry samples. Positions are local NED metres.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from companion.config import PLAN_LEAD_MAX_S, Scenario, Vec3
from companion.planner import DockingProblem, PlanResult, problem_from_scenario
from companion.setpoint import Setpoint
from companion.telemetry import VehicleState


class GuidanceState(enum.StrEnum):
    """Named states; every change carries a reason."""

    WAITING_LINK = "waiting_link"
    WAITING_GUIDED = "waiting_guided"
    PLANNING = "planning"
    TRACKING = "tracking"
    TERMINAL = "terminal"
    DOCKED = "docked"
    PAUSED = "paused"
    LINK_LOST = "link_lost"
    ABORT = "abort"
    FAILED = "failed"


STREAMING_STATES = frozenset({GuidanceState.PLANNING, GuidanceState.TRACKING,
                              GuidanceState.TERMINAL, GuidanceState.ABORT})
FINAL_STATES = frozenset({GuidanceState.DOCKED, GuidanceState.FAILED})

EXIT_DOCKED = 0
EXIT_NO_PLAN = 3
EXIT_GAVE_UP = 4

GUIDED_MODE = 4  # ArduSub custom_mode of GUIDED


@dataclass(frozen=True, slots=True)
class GuidanceConfig:
    """Timers and thresholds (vehicle seconds, metres); build it with :meth:`from_scenario`.

    ``plan_lead_s``: the first guess of the planning latency in vehicle seconds (later
    learnt from the plans made); a plan starts from the state predicted that far ahead.
    ``plan_lead_max_s`` caps the learnt latency (a plan that comes later is sampled late).
    ``setpoint_lead_s``: setpoints sample the reference this much ahead of vehicle time.
    ``velocity_lead_s``: the velocity feed-forward is the reference's velocity this much
    later still: the vehicle's speed answers a demand about a second late (propeller lag
    and inertia), and without the lead it enters the dock faster than planned.
    ``cruise_speed_mps``: water speed of the straight "coast" line flown while a first
    plan is computed (never below the vehicle's ``surge_min``).
    ``plan_timeout_s``: a plan not back this long after its request has failed: the coast
    line is not flown on for ever (hold and fail), a replan while tracking is dropped.
    ``max_time_s``: this far into the run give up (``failed``, exit 4; the run's time is
    :func:`companion.guidance_clock.run_time_s`), holding when anything was streamed and
    the vehicle was last seen in GUIDED and armed; None: no limit.
    ``nose_ahead_m``: the hull's nose is this far ahead of the position the autopilot
    reports, along the hull's axis; the plans and the run down the axis bring the nose
    to the mouth (:func:`companion.guidance_reference.nose_aim`).
    """

    problem: DockingProblem
    setpoint_period_s: float = 0.1
    replan_period_s: float = 30.0
    replan_error_m: float = 3.0
    abort_error_m: float = 8.0
    max_retries: int = 2
    standoff_m: float = 15.0
    link_timeout_s: float = 2.0
    dock_moved_m: float = 1.0
    send_acceleration: bool = False
    terminal_distance_m: float = 15.0
    auto_start: bool = False
    plan_lead_s: float = 3.0
    plan_lead_max_s: float = PLAN_LEAD_MAX_S
    plan_timeout_s: float = 60.0
    setpoint_lead_s: float = 0.0
    velocity_lead_s: float = 1.0
    cruise_speed_mps: float = 1.0
    mode_request_period_s: float = 3.0
    dock_length_m: float = 1.2
    mouth_radius_m: float = 0.6
    crossing_zone_m: float = 3.0  # a pass of the mouth plane this near the axis is judged
    hull_radius_m: float = 0.095
    min_replan_gap_s: float = 5.0
    retime_gain: float = 0.2  # per telemetry sample: how fast the plan's clock follows
    max_time_s: float | None = None
    nose_ahead_m: float = 0.0

    @classmethod
    def from_scenario(cls, sc: Scenario, *, auto_start: bool = False,
                      max_time_s: float | None = None) -> GuidanceConfig:
        c, d = sc.companion, sc.dock
        return cls(
            problem=problem_from_scenario(sc),
            setpoint_period_s=1.0 / c.setpoint_rate_hz, replan_period_s=c.replan_period_s,
            replan_error_m=c.replan_error_m, abort_error_m=c.abort_error_m,
            max_retries=c.max_retries, standoff_m=c.standoff_m or d.approach_length_m,
            link_timeout_s=c.link_timeout_s, dock_moved_m=c.dock_moved_m,
            send_acceleration=c.send_acceleration,
            terminal_distance_m=c.terminal_distance_m or d.approach_length_m,
            auto_start=auto_start, plan_lead_s=c.plan_lead_s, plan_timeout_s=c.plan_timeout_s,
            setpoint_lead_s=c.setpoint_lead_s, velocity_lead_s=c.velocity_lead_s,
            cruise_speed_mps=max(d.approach_speed_mps, sc.vehicle.surge_min_mps),
            dock_length_m=d.length_m, mouth_radius_m=d.mouth_radius_m,
            crossing_zone_m=d.crossing_zone_m,
            hull_radius_m=sc.vehicle.radius_m, max_time_s=max_time_s,
            nose_ahead_m=c.nose_ahead_m)


# ----------------------------------------------------------------------------- inputs
@dataclass(frozen=True, slots=True)
class Telemetry:
    """A fused vehicle state (``VehicleState`` from the link)."""

    state: VehicleState


@dataclass(frozen=True, slots=True)
class DockSeen:
    """A dock position report (LANDING_TARGET in LOCAL_NED)."""

    t_boot_s: float
    position_ned_m: Vec3


@dataclass(frozen=True, slots=True)
class StatusSeen:
    """A STATUSTEXT (the emulator reports its dock verdict as ``Dock: <outcome> ...``)."""

    text: str


@dataclass(frozen=True, slots=True)
class PlanDone:
    """The planner's answer to :class:`RequestPlan` ``request_id``."""

    request_id: int
    result: PlanResult


GuidanceInput = Telemetry | DockSeen | StatusSeen | PlanDone


# ----------------------------------------------------------------------------- actions
@dataclass(frozen=True, slots=True)
class SendSetpoint:
    setpoint: Setpoint
    hold: bool = False


@dataclass(frozen=True, slots=True)
class RequestPlan:
    """Plan ``problem`` (in a worker); the plan's t = 0 is vehicle time ``t_start_s``."""

    request_id: int
    problem: DockingProblem
    warm_start: PlanResult | None
    trigger: str
    t_start_s: float


@dataclass(frozen=True, slots=True)
class SetMode:
    custom_mode: int


@dataclass(frozen=True, slots=True)
class Arm:
    pass


@dataclass(frozen=True, slots=True)
class StateChanged:
    t_boot_s: float
    state: GuidanceState
    previous: GuidanceState
    reason: str


@dataclass(frozen=True, slots=True)
class LogEvent:
    t_boot_s: float
    level: str  # debug, info, warning, error
    message: str


@dataclass(frozen=True, slots=True)
class DockEstimate:
    t_boot_s: float
    position_ned_m: Vec3
    source: str


Action = SendSetpoint | RequestPlan | SetMode | Arm | StateChanged | LogEvent | DockEstimate


# ----------------------------------------------------------------------------- memory
@dataclass(frozen=True, slots=True)
class VehicleClock:
    """Vehicle time extrapolated on the wall clock at the observed rate (the speed-up)."""

    last_t_boot_s: float = -math.inf
    last_wall_s: float = -math.inf
    now_t_boot_s: float = -math.inf
    rate: float = 1.0
    rate_known: bool = False
    anchor_t_boot_s: float = -math.inf
    anchor_wall_s: float = -math.inf
    base_t_boot_s: float = -math.inf  # the sample the extrapolation starts from
    base_wall_s: float = -math.inf
    run_start_wall_s: float = -math.inf  # the guidance's first step
    run_origin_t_boot_s: float = math.nan  # the vehicle time at which the run's time is zero


@dataclass(frozen=True, slots=True)
class Reference:
    """What the setpoints follow. ``kind``: ``plan`` (``plan`` from ``t0_s``), ``line``
    (``origin_ned_m`` + ``velocity_ned_mps`` (t - ``t0_s``), heading ``yaw_rad``),
    ``axis`` (down the dock axis through the funnel) or ``point`` (go to ``origin_ned_m``;
    with ``then_ned_m``, on from there to that point: the back-off's escape point first).

    A ``line`` may start with a turn: ``turn_s`` seconds at the heading rate
    ``turn_rate_rad_s`` (through the water, in the current ``current_ned_mps``), ending
    on the heading ``yaw_rad`` and the ground velocity ``velocity_ned_mps``; the straight
    line then starts where the turn ends.
    """

    kind: str
    t0_s: float
    plan: PlanResult | None = None
    origin_ned_m: Vec3 = (0.0, 0.0, 0.0)
    velocity_ned_mps: Vec3 = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    turn_rate_rad_s: float = 0.0
    turn_s: float = 0.0
    current_ned_mps: Vec3 = (0.0, 0.0, 0.0)
    then_ned_m: Vec3 | None = None


@dataclass(frozen=True, slots=True)
class PendingPlan:
    """A plan asked for; ``result`` is its answer when that came before the plan's start
    (``t_start_s``, vehicle time) and waits for it, ``latency_s`` how long it took."""

    request_id: int
    trigger: str
    t_request_s: float
    t_start_s: float
    dock_ned_m: Vec3
    preflight: bool
    result: PlanResult | None = None
    latency_s: float = 0.0


@dataclass(frozen=True, slots=True)
class Memory:
    """Everything the guidance remembers between steps (replaced, never mutated)."""

    state: GuidanceState = GuidanceState.WAITING_LINK
    reason: str = "started"
    clock: VehicleClock = field(default_factory=VehicleClock)
    vehicle: VehicleState | None = None
    reference: Reference | None = None
    plan_dock_ned_m: Vec3 | None = None
    pending: PendingPlan | None = None
    next_request_id: int = 1
    latencies_s: tuple[float, ...] = ()
    plan_wall_s: tuple[float, ...] = ()
    preflight: PlanResult | None = None
    preflight_t0_s: float = 0.0
    last_plan_t_s: float = -math.inf
    dock_ned_m: Vec3 | None = None
    preflight_ok: bool = False
    retries: int = 0
    dock_off_reports: int = 0  # dock reports in a row off the plan's dock across the axis
    next_setpoint_t_s: float = -math.inf
    last_mode_request_t_s: float = -math.inf
    last_arm_request_t_s: float = -math.inf
    exit_code: int | None = None
    setpoints: int = 0
