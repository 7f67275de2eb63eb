"""The scenario's data model: frozen dataclasses, one a section of the TOML file.

Every key of ``architecture.md`` is here with the meaning ``planner.md`` gives it. Positions
are local NED metres (x north, y east, z down); angles are radians (``*_rad``; degrees in
the file). The current direction is where the water flows *towards*, clockwise from north.
:mod:`companion.config` reads and validates a file into these.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

Vec3 = tuple[float, float, float]

SOLVERS = ("route-refine", "nelder-mead")
HEADING_MODES = ("zero-sway", "quintic")
ROUTES = ("graph", "turns")
CONE_ENTRIES = ("axis", "off-axis")
APPROACH_SPEED_MODES = ("adapt", "fixed")
# assumed: a funnel takes a vehicle at up to 1.5 times the approach speed over ground
ENTRY_SPEED_FACTOR = 1.5
CROSSING_ZONE_FACTOR = 5.0  # Dock.crossing_zone_m
CROSSING_ZONE_MIN_M = 3.0


@dataclass(frozen=True, slots=True)
class VehicleLimits:
    """Geometry and kinematic limits of the vehicle (planner.md, constraints)."""

    length_m: float
    diameter_m: float
    surge_min_mps: float
    surge_max_mps: float
    sway_max_mps: float
    heave_max_mps: float
    pitch_max_rad: float
    yaw_rate_max_rad_s: float
    accel_max_mps2: float
    depth_min_m: float
    depth_max_m: float

    @property
    def radius_m(self) -> float:
        """Hull radius; the no-fly zones are grown by it (a hull passing tangentially)."""
        return 0.5 * self.diameter_m


@dataclass(frozen=True, slots=True)
class StartPose:
    position_ned_m: Vec3
    yaw_rad: float
    pitch_rad: float
    speed_mps: float


@dataclass(frozen=True, slots=True)
class Dock:
    """The funnel dock: mouth centre, axis pose (the direction a vehicle enters) and shape."""

    position_ned_m: Vec3
    yaw_rad: float
    pitch_rad: float
    length_m: float
    mouth_radius_m: float
    throat_radius_m: float
    entrance_angle_rad: float
    approach_speed_mps: float
    approach_length_m: float
    max_entry_speed_mps: float = 0.0  # 0 means: ENTRY_SPEED_FACTOR x approach_speed

    @property
    def entry_speed_limit_mps(self) -> float:
        """Greatest ground speed at which the funnel takes the vehicle (m/s)."""
        return self.max_entry_speed_mps or ENTRY_SPEED_FACTOR * self.approach_speed_mps

    @property
    def crossing_zone_m(self) -> float:
        """How far from the axis a pass through the mouth plane counts as an attempt at the
        dock (m); farther out it is manoeuvring behind or beside the dock (assumed: five
        mouth radii, at least 3 m)."""
        return max(CROSSING_ZONE_MIN_M, CROSSING_ZONE_FACTOR * self.mouth_radius_m)

    @property
    def axis_ned(self) -> np.ndarray:
        """Unit vector of the entry direction (into the funnel), shape (3,)."""
        cp = math.cos(self.pitch_rad)
        return np.array(
            [cp * math.cos(self.yaw_rad), cp * math.sin(self.yaw_rad), -math.sin(self.pitch_rad)]
        )


@dataclass(frozen=True, slots=True)
class Current:
    speed_mps: float
    direction_rad: float

    @property
    def velocity_ned(self) -> np.ndarray:
        """Water velocity over ground, shape (3,), the third (down) component zero."""
        return np.array(
            [
                self.speed_mps * math.cos(self.direction_rad),
                self.speed_mps * math.sin(self.direction_rad),
                0.0,
            ]
        )


@dataclass(frozen=True, slots=True)
class NoFlyZone:
    center_ned_m: Vec3
    radius_m: float


@dataclass(frozen=True, slots=True)
class PlannerConfig:
    """How the planner works; see planner.md and the README for each choice."""

    solver: str = "route-refine"
    heading: str = "zero-sway"
    route: str = "graph"  # the initial route: the visibility graph, or the bounded turns
    cone_entry: str = "axis"  # the graph route lines up on the axis, or enters off it
    nodes: int = 64
    harmonics: int = 4
    safety_margin_m: float = 0.5
    penalty_weight: float = 1.0e3
    max_evaluations: int = 10000
    dense_per_m: float = 10.0
    approach_speed_mode: str = "adapt"
    approach_margin_deg: float = 5.0
    approach_crab_max_deg: float = 20.0
    entry_speed_margin_mps: float = 0.2


@dataclass(frozen=True, slots=True)
class CompanionConfig:
    """The daemon's behaviour (timers run on vehicle time)."""

    setpoint_rate_hz: float = 10.0
    replan_period_s: float = 30.0
    replan_error_m: float = 3.0
    abort_error_m: float = 8.0
    max_retries: int = 2
    standoff_m: float = 0.0  # 0 means: the dock's approach_length
    link_timeout_s: float = 2.0
    dock_moved_m: float = 1.0
    system_id: int = 0  # 0 means: learn it from the autopilot's heartbeat
    signing_key_file: str = ""
    signing_required: bool = False
    send_acceleration: bool = False
    terminal_distance_m: float = 0.0  # 0 means: the dock's approach_length
    plan_lead_s: float = 3.0  # first guess of the planning latency (vehicle s); then learnt
    plan_timeout_s: float = 60.0  # a plan not back in this long (vehicle s) has failed
    setpoint_lead_s: float = 0.0  # setpoints sample the plan this far ahead of vehicle time
    velocity_lead_s: float = 1.0  # the velocity feed-forward leads the position this much
    nose_ahead_m: float = 0.0  # the hull's nose ahead of the reported position (hull axis)


@dataclass(frozen=True, slots=True)
class Scenario:
    """One docking scenario file, validated."""

    name: str
    vehicle: VehicleLimits
    start: StartPose
    dock: Dock
    current: Current
    no_fly: tuple[NoFlyZone, ...]
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    companion: CompanionConfig = field(default_factory=CompanionConfig)
    sim: Mapping[str, Any] = field(default_factory=dict)
    source_path: str = "<memory>"
    text: str = ""
