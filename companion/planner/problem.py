"""The docking problem: boundary states, limits, current and no-fly zones, as plain arrays."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from companion.config import PlannerConfig, Scenario, VehicleLimits
from companion.geometry import body_to_ned, wrap_pi
from companion.planner.approach import approach_entry, entry_errors, entry_velocity_ned

START_TURN_SHARE = 0.9  # of the yaw rate limit: the most turn a known start keeps


@dataclass(frozen=True, slots=True)
class VehicleStart:
    """Where planning starts: the vehicle's pose and motion (NED, ground-referenced).

    ``accel_ned_mps2`` is the ground acceleration, zero unless known (planner.md): a replan
    from the reference the vehicle is flying knows it, and a plan that starts with the
    reference's curvature turns on at the switch instead of straightening first."""

    position_ned_m: tuple[float, float, float]
    velocity_ned_mps: tuple[float, float, float]
    yaw_rad: float
    pitch_rad: float
    yaw_rate_rad_s: float = 0.0
    accel_ned_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class DockTarget:
    """The end of the plan: the dock mouth and axis, the water speed and the crab (heading
    at the mouth minus the dock's yaw, rad) to enter it with, and the greatest ground speed
    the funnel takes (m/s)."""

    position_ned_m: tuple[float, float, float]
    yaw_rad: float
    pitch_rad: float
    approach_speed_mps: float
    entrance_angle_rad: float
    approach_length_m: float
    max_entry_speed_mps: float = math.inf
    crab_rad: float = 0.0
    uncrabbed_speed_mps: float = math.nan  # the entry's surge were no crab allowed

    @property
    def entry_yaw_rad(self) -> float:
        """The vehicle's heading at the mouth."""
        return self.yaw_rad + self.crab_rad

    @property
    def axis_ned(self) -> np.ndarray:
        """Unit entry direction (into the funnel), shape (3,)."""
        cp = math.cos(self.pitch_rad)
        return np.array([cp * math.cos(self.yaw_rad), cp * math.sin(self.yaw_rad),
                         -math.sin(self.pitch_rad)])


def _frozen(values: tuple[float, float, float]) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class DockingProblem:
    """Everything the planner needs, validated upstream (config load or telemetry decode).

    Arrays: ``sphere_centers_ned_m`` shape (K, 3), ``sphere_radii_m`` shape (K,) already
    grown by the hull radius and the safety margin; ``current_ned_mps`` shape (3,).
    """

    start: VehicleStart
    dock: DockTarget
    limits: VehicleLimits
    current_ned_mps: np.ndarray
    sphere_centers_ned_m: np.ndarray
    sphere_radii_m: np.ndarray
    options: PlannerConfig = field(default_factory=PlannerConfig)

    @cached_property
    def start_position(self) -> np.ndarray:
        return _frozen(self.start.position_ned_m)

    @cached_property
    def start_velocity(self) -> np.ndarray:
        return _frozen(self.start.velocity_ned_mps)

    @cached_property
    def start_speed_mps(self) -> float:
        """Ground speed at the start."""
        return float(np.linalg.norm(self.start_velocity))

    @cached_property
    def start_turn_accel(self) -> np.ndarray:
        """The start acceleration's part across the start velocity (the path's curvature
        at the start, shape (3,)). Its along-track part is the speed profile's. Scaled down
        where the heading rate it gives a zero-sway vehicle (the turn rate of the
        water-relative velocity) passes ``START_TURN_SHARE`` of the yaw rate limit: a
        start at the limit leaves the speed profile no room at the first node."""
        v = self.start_velocity
        a = np.asarray(self.start.accel_ned_mps2, dtype=float)
        vv = float(v @ v)
        if vv < 1e-12:
            return _frozen((0.0, 0.0, 0.0))
        across = a - (float(a @ v) / vv) * v
        w = v - self.current_ned_mps
        ww = float(w[0] ** 2 + w[1] ** 2)
        rate = abs(float(w[0] * across[1] - w[1] * across[0])) / max(ww, 1e-6)
        cap = START_TURN_SHARE * self.limits.yaw_rate_max_rad_s
        if rate > cap:
            across *= cap / rate
        return _frozen((float(across[0]), float(across[1]), float(across[2])))

    @cached_property
    def end_position(self) -> np.ndarray:
        return _frozen(self.dock.position_ned_m)

    @cached_property
    def end_velocity(self) -> np.ndarray:
        """Ground velocity at the mouth: ``R(psi_entry, theta_dock) [u_dock, 0, 0] + c``."""
        v = entry_velocity_ned(self.dock.entry_yaw_rad, self.dock.pitch_rad,
                               np.array([self.dock.approach_speed_mps]), self.current_ned_mps)[0]
        v.setflags(write=False)
        return v

    @cached_property
    def entry_errors_rad(self) -> tuple[float, float]:
        """Course and flight-path angle of the ground velocity at the mouth off the dock
        axis (rad): fixed by the boundary conditions."""
        d_course, d_gamma = entry_errors(self.dock.yaw_rad, self.dock.pitch_rad,
                                         self.end_velocity)
        return float(d_course[0]), float(d_gamma[0])

    @cached_property
    def entry_speed_mps(self) -> float:
        """Ground speed at the mouth."""
        return float(np.linalg.norm(self.end_velocity))

    @cached_property
    def end_yaw_unwrapped(self) -> float:
        """Heading at the mouth taken the short way round from the start heading."""
        return self.start.yaw_rad + float(wrap_pi(self.dock.entry_yaw_rad - self.start.yaw_rad))

    @cached_property
    def straight_distance_m(self) -> float:
        return float(np.linalg.norm(self.end_position - self.start_position))

    def with_dock(self, dock: DockTarget) -> DockingProblem:
        return dataclasses.replace(self, dock=dock)

    def with_options(self, options: PlannerConfig) -> DockingProblem:
        return dataclasses.replace(self, options=options)

    def with_start(self, start: VehicleStart) -> DockingProblem:
        return dataclasses.replace(self, start=start)

    def with_dock_position(self, position_ned_m: tuple[float, float, float]) -> DockingProblem:
        return self.with_dock(dataclasses.replace(self.dock, position_ned_m=position_ned_m))


def start_from_surge(position_ned_m: tuple[float, float, float], yaw_rad: float,
                     pitch_rad: float, surge_mps: float,
                     current_ned_mps: np.ndarray) -> VehicleStart:
    """A start whose ground velocity is ``R(yaw, pitch) [surge, 0, 0] + c`` (planner.md)."""
    v = body_to_ned(np.array([yaw_rad]), np.array([pitch_rad]),
                    np.array([[surge_mps, 0.0, 0.0]]))[0] + current_ned_mps
    return VehicleStart(position_ned_m, (float(v[0]), float(v[1]), float(v[2])), yaw_rad,
                        pitch_rad)


def problem_from_scenario(sc: Scenario, start: VehicleStart | None = None,
                          options: PlannerConfig | None = None) -> DockingProblem:
    """The docking problem of a scenario, from its start pose unless ``start`` is given.
    The water speed at the mouth is :func:`approach_entry`'s choice."""
    current = sc.current.velocity_ned
    if start is None:
        start = start_from_surge(sc.start.position_ned_m, sc.start.yaw_rad, sc.start.pitch_rad,
                                 sc.start.speed_mps, current)
    opts = options or sc.planner
    d = sc.dock
    surge, crab = approach_entry(d, current, sc.vehicle, opts)
    # the entry a retry without crab would take; an entry chosen with no crab is that one
    # already (the choice among the uncrabbed entries is the same)
    uncrabbed = surge if crab == 0.0 else approach_entry(
        d, current, sc.vehicle, dataclasses.replace(opts, approach_crab_max_deg=0.0))[0]
    dock = DockTarget(d.position_ned_m, d.yaw_rad, d.pitch_rad, surge, d.entrance_angle_rad,
                      d.approach_length_m, d.entry_speed_limit_mps, crab, uncrabbed)
    centers = np.array([z.center_ned_m for z in sc.no_fly], dtype=float).reshape(-1, 3)
    radii = np.array([z.radius_m for z in sc.no_fly], dtype=float) + (
        sc.vehicle.radius_m + opts.safety_margin_m)
    return DockingProblem(start, dock, sc.vehicle, current, centers, radii, opts)
