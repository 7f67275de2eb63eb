"""Scenario files: TOML loaded once into the frozen dataclasses of
:mod:`companion.config_types`, validated at the boundary.

Angles whose key ends in ``_deg`` are degrees in the file and radians in the dataclasses.
An unknown key, a wrong type, a NaN, a bound passed: one line naming the file, the key and
the value (:class:`companion.errors.ConfigError`). Sections ``[planner]`` and
``[companion]`` are read here; ``[sim]`` belongs to the emulator (``sitl_sim``), which
validates it with the same readers: this module keeps it as a plain table. The dataclasses
are re-exported, so ``companion.config`` stays the one place to import a scenario from.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from companion.config_types import (
    APPROACH_SPEED_MODES,
    CONE_ENTRIES,
    HEADING_MODES,
    ROUTES,
    SOLVERS,
    CompanionConfig,
    Current,
    Dock,
    NoFlyZone,
    PlannerConfig,
    Scenario,
    StartPose,
    Vec3,
    VehicleLimits,
)
from companion.errors import ConfigError
from companion.input_files import UnusableInputError, read_input_text
from companion.scenario_geometry import check_geometry
from companion.table_reader import ANGLE, POSITION, REQUIRED, SPEED, TableReader

# the route graph tests every pair of its points (42 a zone) against every zone: 90 zones
# plan in 10.9 s (393 MB); 560 needed 7.7 GB for the pairs alone (2026-12-17, README)
MAX_NO_FLY_ZONES = 100
PLAN_LEAD_MAX_S = 15.0  # the guidance caps the learnt planning latency at this (vehicle s)

__all__ = [
    "APPROACH_SPEED_MODES", "CONE_ENTRIES", "HEADING_MODES", "MAX_NO_FLY_ZONES",
    "PLAN_LEAD_MAX_S", "ROUTES", "SOLVERS", "CompanionConfig", "Current", "Dock", "NoFlyZone",
    "PlannerConfig", "Scenario", "StartPose", "Vec3", "VehicleLimits", "load_scenario",
    "parse_scenario",
]


def _vehicle(r: TableReader) -> VehicleLimits:
    v = VehicleLimits(
        length_m=r.get_float("length", positive=True),
        diameter_m=r.get_float("diameter", positive=True),
        surge_min_mps=r.get_float("surge_min", non_negative=True, bound=SPEED),
        surge_max_mps=r.get_float("surge_max", positive=True, bound=SPEED),
        sway_max_mps=r.get_float("sway_max", positive=True, bound=SPEED),
        heave_max_mps=r.get_float("heave_max", positive=True, bound=SPEED),
        pitch_max_rad=math.radians(r.get_float("pitch_max_deg", positive=True, high=89.0)),
        yaw_rate_max_rad_s=math.radians(r.get_float("yaw_rate_max_deg", positive=True)),
        accel_max_mps2=r.get_float("accel_max", positive=True),
        depth_min_m=r.get_float("depth_min", non_negative=True, bound=POSITION),
        depth_max_m=r.get_float("depth_max", positive=True, bound=POSITION),
    )
    r.done()
    if v.surge_min_mps > v.surge_max_mps:
        raise r.error("surge_min", f"must not exceed surge_max ({v.surge_max_mps}), "
                                   f"got {v.surge_min_mps}")
    if v.depth_min_m >= v.depth_max_m:
        raise r.error("depth_min", f"must be below depth_max ({v.depth_max_m}), "
                                   f"got {v.depth_min_m}")
    return v


def _start(r: TableReader) -> StartPose:
    s = StartPose(
        position_ned_m=r.get_vec3("position"),
        yaw_rad=math.radians(r.get_float("yaw_deg", bound=ANGLE)),
        pitch_rad=math.radians(r.get_float("pitch_deg", 0.0, low=-89.0, high=89.0)),
        speed_mps=r.get_float("speed", non_negative=True, bound=SPEED),
    )
    r.done()
    return s


def _dock(r: TableReader) -> Dock:
    d = Dock(
        position_ned_m=r.get_vec3("position"),
        yaw_rad=math.radians(r.get_float("yaw_deg", bound=ANGLE)),
        pitch_rad=math.radians(r.get_float("pitch_deg", 0.0, low=-89.0, high=89.0)),
        length_m=r.get_float("length", positive=True),
        mouth_radius_m=r.get_float("mouth_radius", positive=True),
        throat_radius_m=r.get_float("throat_radius", positive=True),
        entrance_angle_rad=math.radians(
            r.get_float("entrance_angle_deg", positive=True, high=179.0)
        ),
        approach_speed_mps=r.get_float("approach_speed", positive=True, bound=SPEED),
        approach_length_m=r.get_float("approach_length", positive=True),
        max_entry_speed_mps=(r.get_float("max_entry_speed", positive=True, bound=SPEED)
                             if r.has("max_entry_speed") else 0.0),
    )
    r.done()
    if d.throat_radius_m >= d.mouth_radius_m:
        raise r.error("throat_radius", f"must be smaller than mouth_radius "
                                       f"({d.mouth_radius_m}), got {d.throat_radius_m}")
    return d


def _current(r: TableReader) -> Current:
    c = Current(
        speed_mps=r.get_float("speed", 0.0, non_negative=True, bound=SPEED),
        direction_rad=math.radians(r.get_float("direction_deg", 0.0, bound=ANGLE)),
    )
    r.done()
    return c


def _no_fly(path: str, raw: Any) -> tuple[NoFlyZone, ...]:
    if not isinstance(raw, list):
        raise ConfigError(path, "[[no_fly]]", f"must be an array of tables, got {raw!r}")
    if len(raw) > MAX_NO_FLY_ZONES:
        raise ConfigError(path, "[[no_fly]]", f"{len(raw)} zones; the planner takes at most "
                          f"{MAX_NO_FLY_ZONES} (its route graph grows with the cube of the "
                          "count: 90 zones take 11 s to plan)")
    zones = []
    for i, table in enumerate(raw):
        r = TableReader(path, f"no_fly[{i}]", table)
        zones.append(NoFlyZone(center_ned_m=r.get_vec3("center"),
                               radius_m=r.get_float("radius", positive=True)))
        r.done()
    return tuple(zones)


def _planner(r: TableReader) -> PlannerConfig:
    d = PlannerConfig()
    p = PlannerConfig(
        solver=r.get_str("solver", d.solver, choices=SOLVERS),
        heading=r.get_str("heading", d.heading, choices=HEADING_MODES),
        route=r.get_str("route", d.route, choices=ROUTES),
        cone_entry=r.get_str("cone_entry", d.cone_entry, choices=CONE_ENTRIES),
        nodes=r.get_int("nodes", d.nodes, low=16, high=2000),
        harmonics=r.get_int("harmonics", d.harmonics, low=0, high=12),
        safety_margin_m=r.get_float("safety_margin", d.safety_margin_m, non_negative=True),
        penalty_weight=r.get_float("penalty_weight", d.penalty_weight, positive=True),
        max_evaluations=r.get_int("max_evaluations", d.max_evaluations, low=10),
        dense_per_m=r.get_float("dense_per_m", d.dense_per_m, low=10.0),
        approach_speed_mode=r.get_str("approach_speed_mode", d.approach_speed_mode,
                                      choices=APPROACH_SPEED_MODES),
        approach_margin_deg=r.get_float("approach_margin_deg", d.approach_margin_deg,
                                        non_negative=True, high=45.0),
        approach_crab_max_deg=r.get_float("approach_crab_max_deg", d.approach_crab_max_deg,
                                          non_negative=True, high=45.0),
        entry_speed_margin_mps=r.get_float("entry_speed_margin", d.entry_speed_margin_mps,
                                           non_negative=True, bound=SPEED),
    )
    r.done()
    return p


def _companion(r: TableReader) -> CompanionConfig:
    d = CompanionConfig()
    c = CompanionConfig(
        setpoint_rate_hz=r.get_float("setpoint_rate_hz", d.setpoint_rate_hz, low=1.0, high=50.0),
        replan_period_s=r.get_float("replan_period_s", d.replan_period_s, positive=True),
        replan_error_m=r.get_float("replan_error_m", d.replan_error_m, positive=True),
        abort_error_m=r.get_float("abort_error_m", d.abort_error_m, positive=True),
        max_retries=r.get_int("max_retries", d.max_retries, low=0, high=20),
        standoff_m=r.get_float("standoff_m", d.standoff_m, non_negative=True),
        link_timeout_s=r.get_float("link_timeout_s", d.link_timeout_s, positive=True),
        dock_moved_m=r.get_float("dock_moved_m", d.dock_moved_m, positive=True),
        system_id=r.get_int("system_id", d.system_id, low=0, high=254),
        signing_key_file=r.get_str("signing_key_file", d.signing_key_file),
        signing_required=r.get_bool("signing_required", d.signing_required),
        send_acceleration=r.get_bool("send_acceleration", d.send_acceleration),
        terminal_distance_m=r.get_float("terminal_distance_m", d.terminal_distance_m,
                                        non_negative=True),
        plan_lead_s=r.get_float("plan_lead_s", d.plan_lead_s, non_negative=True, high=600.0),
        plan_timeout_s=r.get_float("plan_timeout_s", d.plan_timeout_s, positive=True,
                                   high=3600.0),
        setpoint_lead_s=r.get_float("setpoint_lead_s", d.setpoint_lead_s, non_negative=True,
                                    high=10.0),
        velocity_lead_s=r.get_float("velocity_lead_s", d.velocity_lead_s, non_negative=True,
                                    high=10.0),
        nose_ahead_m=r.get_float("nose_ahead_m", d.nose_ahead_m, non_negative=True),
    )
    r.done()
    if c.replan_error_m >= c.abort_error_m:
        raise r.error("replan_error_m", f"must be below abort_error_m ({c.abort_error_m}), "
                                        f"got {c.replan_error_m}")
    least = max(c.plan_lead_s, PLAN_LEAD_MAX_S)
    if c.plan_timeout_s <= least:
        raise r.error("plan_timeout_s", f"must be above plan_lead_s and the learnt latency's "
                                        f"cap ({least:g} s), got {c.plan_timeout_s:g}")
    return c


def _check_vehicle_can(path: str, vehicle: VehicleLimits, start: StartPose, dock: Dock
                       ) -> None:
    """The start and the dock within what the vehicle can fly: the dock's approach speed
    within the surge limits, the start no faster than ``surge_max`` (slower is a vehicle
    at rest, which the emulator starts from), both pitches within ``pitch_max``."""
    if not vehicle.surge_min_mps <= dock.approach_speed_mps <= vehicle.surge_max_mps:
        raise ConfigError(path, "[dock].approach_speed",
                          f"{dock.approach_speed_mps} m/s is outside the vehicle's surge "
                          f"limits [{vehicle.surge_min_mps}, {vehicle.surge_max_mps}]")
    if start.speed_mps > vehicle.surge_max_mps:
        raise ConfigError(path, "[start].speed", f"{start.speed_mps} m/s is above the "
                          f"vehicle's surge_max ({vehicle.surge_max_mps} m/s)")
    limit = math.degrees(vehicle.pitch_max_rad)
    for key, pitch in (("[start].pitch_deg", start.pitch_rad), ("[dock].pitch_deg",
                                                                 dock.pitch_rad)):
        if abs(pitch) > vehicle.pitch_max_rad + 1e-12:
            raise ConfigError(path, key, f"{math.degrees(pitch):g} deg is beyond the "
                              f"vehicle's pitch_max_deg ({limit:g} deg)")


def parse_scenario(data: Mapping[str, Any], path: str = "<memory>", text: str = "") -> Scenario:
    """Validate a decoded TOML document; raises :class:`ConfigError` naming the key."""
    top = TableReader(path, "", data)
    name = top.get_str("name", Path(path).stem if path != "<memory>" else "scenario")
    vehicle = _vehicle(TableReader(path, "vehicle", top.get_table("vehicle")))
    start = _start(TableReader(path, "start", top._raw("start", REQUIRED)))
    dock = _dock(TableReader(path, "dock", top._raw("dock", REQUIRED)))
    _check_vehicle_can(path, vehicle, start, dock)
    current = _current(TableReader(path, "current", top.get_table("current")))
    no_fly = _no_fly(path, top._raw("no_fly", []))
    planner = _planner(TableReader(path, "planner", top.get_table("planner")))
    companion = _companion(TableReader(path, "companion", top.get_table("companion")))
    if companion.nose_ahead_m > vehicle.length_m:
        raise ConfigError(path, "[companion].nose_ahead_m", f"must be at most the vehicle's "
                          f"length ({vehicle.length_m:g} m), got {companion.nose_ahead_m:g}")
    sim = top.get_table("sim")
    if not isinstance(sim, Mapping):
        raise ConfigError(path, "[sim]", f"must be a table, got {sim!r}")
    top.done()
    sc = Scenario(name=name, vehicle=vehicle, start=start, dock=dock, current=current,
                  no_fly=no_fly, planner=planner, companion=companion, sim=dict(sim),
                  source_path=path, text=text)
    check_geometry(path, sc)
    return sc


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    p = Path(path)
    try:
        text = read_input_text(path)
    except UnusableInputError as exc:
        raise ConfigError(str(path) or "''", "file", str(exc)) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(p), "file", f"is not valid TOML ({exc})") from exc
    return parse_scenario(data, str(p), text)
