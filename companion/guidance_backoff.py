"""The back-off after an abort: the way from where the vehicle is to the stand-off point.

The stand-off point is on the dock axis, ``standoff_m`` before the mouth. Flown straight
at it, a vehicle that aborts near the mouth, heading in, turns the short way round, which
is towards the axis: the turn sweeps across the mouth and the funnel it has just given up
on (in the emulator's loop it crossed the mouth plane within 0.05-1.1 m of the axis and
struck the rim). So a vehicle near the dock and still closing on the mouth plane turns
away from the axis first: the back-off goes by an escape point abeam of it, on its own side
of the axis, as far out as a half turn takes it (two turn radii at the back-off's speed,
plus what a current setting it back towards the axis carries it in that time), and from
there to the stand-off point. One farther from the axis than that goes straight. The half
turn's circle keeps outside the vehicle's distance from the axis when its heading is along
the axis; a vehicle heading in at an angle ``b`` can still come ``R (1 - cos b)`` nearer:
one that would come that way within the rim's reach (mouth radius plus hull radius)
turns away on the far side of the axis, the side it is heading to.

Assumed: the turn is flown at ``TURN_SHARE`` of the heading-rate limit, as the coast
line's; "near the dock" is within two turn radii before the mouth plane or anywhere past
it, nearer the axis than the escape reaches; a vehicle on the axis turns to the side its
velocity points to, or to starboard of the axis when that is none.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from companion.config import Vec3
from companion.guidance_checks import ARRIVED_M, zone_crossed
from companion.guidance_reference import COAST_TURN_SHARE, nose_aim, vec3
from companion.guidance_types import GuidanceConfig, Reference
from companion.telemetry import VehicleState

TURN_SHARE = COAST_TURN_SHARE  # of the heading-rate limit: a turn the autopilot follows
ON_AXIS_M = 0.1  # nearer the axis than this, the side comes from the velocity


@dataclass(frozen=True, slots=True)
class BackOff:
    """``escape_ned_m``: the first point, or None (straight to the stand-off point);
    ``standoff_ned_m``: the stand-off point."""

    escape_ned_m: Vec3 | None
    standoff_ned_m: Vec3


def _horizontal_axis(cfg: GuidanceConfig) -> tuple[np.ndarray, np.ndarray]:
    """The dock axis flattened (unit) and the horizontal unit vector to starboard of it."""
    a = np.asarray(cfg.problem.dock.axis_ned, dtype=float)
    h = np.array([a[0], a[1], 0.0])
    h /= max(float(np.linalg.norm(h)), 1e-9)  # the dock's pitch is at most 89 deg
    return h, np.array([-h[1], h[0], 0.0])


def turn_radius_m(cfg: GuidanceConfig) -> float:
    """The back-off's turn radius through the water: cruise speed over the turn rate."""
    rate = TURN_SHARE * cfg.problem.limits.yaw_rate_max_rad_s
    return cfg.cruise_speed_mps / rate


def backoff_standoff(cfg: GuidanceConfig, dock_ned_m: Vec3) -> Vec3:
    """The stand-off point: ``standoff_m`` before the plan's end on its line down the dock
    axis (:func:`nose_aim`: the mouth itself when the nose is the reported position), so
    that a retry from it starts outside the planner's approach corridor."""
    axis = np.asarray(cfg.problem.dock.axis_ned, dtype=float)
    return vec3(np.asarray(nose_aim(cfg, dock_ned_m)) - cfg.standoff_m * axis)


def backoff(cfg: GuidanceConfig, dock_ned_m: Vec3, v: VehicleState) -> BackOff:
    """The way back from ``v`` (see the module docstring)."""
    dock = np.asarray(dock_ned_m, dtype=float)
    standoff = backoff_standoff(cfg, dock_ned_m)
    h, side_unit = _horizontal_axis(cfg)
    p, vel = np.asarray(v.position_ned_m, dtype=float), np.asarray(v.velocity_ned_mps)
    along, lateral = float((p - dock) @ h), float((p - dock) @ side_unit)
    r = turn_radius_m(cfg)
    across, ahead = float(vel @ side_unit), float(vel @ h)
    if along < -2.0 * r or ahead <= 0.0:
        return BackOff(None, standoff)  # far enough out, or already heading away
    sign = math.copysign(1.0, lateral if abs(lateral) >= ON_AXIS_M else (across or 1.0))
    # heading in across the axis at ``b``, the turn away comes r (1 - cos b) nearer it
    # first: too near the mouth's rim that way, it turns away on the far side instead
    nearest = abs(lateral) - r * (1.0 - ahead / math.hypot(ahead, across))
    if lateral * across < 0.0 and nearest <= cfg.mouth_radius_m + cfg.hull_radius_m:
        sign = math.copysign(1.0, across)
    out = sign * side_unit
    u = cfg.cruise_speed_mps
    setback = max(-float(np.asarray(cfg.problem.current_ned_mps) @ out), 0.0)
    reach = 2.0 * r + setback * math.pi * r / u  # a half turn, and the drift back in it
    if abs(lateral) >= reach:  # abreast of the dock but farther to its side than a
        return BackOff(None, standoff)  # half turn towards the axis reaches
    return BackOff(vec3(p + reach * out), standoff)


def passed_escape(cfg: GuidanceConfig, v: VehicleState, escape_ned_m: Vec3) -> bool:
    """Whether the vehicle has come round the escape point: near it, or back before it
    along the dock axis and moving away from the dock."""
    h, _ = _horizontal_axis(cfg)
    p = np.asarray(v.position_ned_m, dtype=float)
    back = float((p - np.asarray(escape_ned_m)) @ h) < 0.0
    away = float(np.asarray(v.velocity_ned_mps) @ h) < 0.0
    return math.dist(v.position_ned_m, escape_ned_m) < ARRIVED_M or (back and away)


def backoff_reference(cfg: GuidanceConfig, dock_ned_m: Vec3, v: VehicleState | None,
                      now_s: float) -> tuple[Reference | None, str, str]:
    """What a back-off from ``v`` streams from vehicle time ``now_s``, what to say of it
    (or, with no reference, why it cannot be flown: the straight way back crosses a
    no-fly zone) and a warning (the way out by the escape point crossed one)."""
    if v is None:
        return (Reference("point", now_s, origin_ned_m=backoff_standoff(cfg, dock_ned_m)),
                "back off to the stand-off point", "")
    way = backoff(cfg, dock_ned_m, v)
    standoff, escape = way.standoff_ned_m, way.escape_ned_m
    warning = ""
    if escape is not None:
        if zone_crossed(cfg, [(v.position_ned_m, escape), (escape, standoff)]) is None:
            return (Reference("point", now_s, origin_ned_m=escape, then_ned_m=standoff),
                    "back off to the stand-off point, turning away from the dock by "
                    f"{[round(x, 2) for x in escape]}", warning)
        warning = (f"the way out by {[round(x, 2) for x in escape]} crosses a no-fly zone: "
                   "straight back instead")
    zone = zone_crossed(cfg, [(v.position_ned_m, standoff)])
    if zone is not None:
        return (None, f"the straight way back to the stand-off point "
                      f"{[round(x, 2) for x in standoff]} crosses no-fly zone {zone}", warning)
    return Reference("point", now_s, origin_ned_m=standoff), "back off to the stand-off point", \
        warning
