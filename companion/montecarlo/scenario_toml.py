"""A scenario written back as a TOML file (for a perturbed run flown by separate processes).

:func:`scenario_toml` is the inverse of :func:`companion.config.parse_scenario`: loading the
text gives the same scenario (angles go through degrees, so equal to rounding).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from companion.config import Scenario

PLANNER_KEYS = {"safety_margin_m": "safety_margin",
                "entry_speed_margin_mps": "entry_speed_margin"}


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"cannot write {v!r} to TOML")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _table(name: str, items: Mapping[str, Any]) -> list[str]:
    lines = [f"[{name}]"]
    subs = []
    for k, v in items.items():
        if isinstance(v, Mapping):
            subs.append((k, v))
        else:
            lines.append(f"{k} = {_value(v)}")
    for k, v in subs:
        lines += ["", *_table(f"{name}.{k}", v)]
    return lines


def scenario_toml(sc: Scenario) -> str:
    """The TOML text of ``sc`` (every section, [sim] as kept)."""
    v, s, d, c = sc.vehicle, sc.start, sc.dock, sc.current
    deg = math.degrees
    sections: list[tuple[str, Mapping[str, Any]]] = [
        ("vehicle", {
            "length": v.length_m, "diameter": v.diameter_m, "surge_min": v.surge_min_mps,
            "surge_max": v.surge_max_mps, "sway_max": v.sway_max_mps,
            "heave_max": v.heave_max_mps, "pitch_max_deg": deg(v.pitch_max_rad),
            "yaw_rate_max_deg": deg(v.yaw_rate_max_rad_s), "accel_max": v.accel_max_mps2,
            "depth_min": v.depth_min_m, "depth_max": v.depth_max_m}),
        ("start", {"position": list(s.position_ned_m), "yaw_deg": deg(s.yaw_rad),
                   "pitch_deg": deg(s.pitch_rad), "speed": s.speed_mps}),
        ("dock", {
            "position": list(d.position_ned_m), "yaw_deg": deg(d.yaw_rad),
            "pitch_deg": deg(d.pitch_rad), "length": d.length_m,
            "mouth_radius": d.mouth_radius_m, "throat_radius": d.throat_radius_m,
            "entrance_angle_deg": deg(d.entrance_angle_rad),
            "approach_speed": d.approach_speed_mps, "approach_length": d.approach_length_m,
            **({"max_entry_speed": d.max_entry_speed_mps} if d.max_entry_speed_mps else {})}),
        ("current", {"speed": c.speed_mps, "direction_deg": deg(c.direction_rad)}),
        ("planner", {PLANNER_KEYS.get(f.name, f.name): getattr(sc.planner, f.name)
                     for f in fields(sc.planner)}),
        ("companion", {f.name: getattr(sc.companion, f.name) for f in fields(sc.companion)}),
    ]
    if sc.sim:
        sections.append(("sim", sc.sim))
    out = [f"name = {_value(sc.name)}"]
    for z in sc.no_fly:
        out += ["", "[[no_fly]]", f"center = {_value(list(z.center_ned_m))}",
                f"radius = {_value(z.radius_m)}"]
    for name, table in sections:
        out += ["", *_table(name, table)]
    return "\n".join(out) + "\n"
