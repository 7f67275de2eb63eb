"""The scenario's geometry checks: where the start and the dock may be, and a clear
approach corridor. Shared by the loader (:func:`companion.config.parse_scenario`) and the
generated scenarios (Monte Carlo draws, the benchmark suites)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from companion.errors import ConfigError

if TYPE_CHECKING:
    from companion.config import Scenario


def check_geometry(path: str, sc: Scenario) -> None:
    """The mouth must be wider than the hull; start and dock must be inside the depth band,
    outside the grown no-fly zones, and the dock's approach corridor (``approach_length``
    straight out of the mouth) must be clear."""
    v = sc.vehicle
    if sc.dock.mouth_radius_m <= v.radius_m:
        raise ConfigError(path, "[dock].mouth_radius",
                          f"{sc.dock.mouth_radius_m} m is no wider than the hull (radius "
                          f"{v.radius_m} m, [vehicle].diameter {v.diameter_m} m): no entry "
                          "can clear the rim")
    grow = v.radius_m + sc.planner.safety_margin_m
    for section, pos in (("start", sc.start.position_ned_m), ("dock", sc.dock.position_ned_m)):
        depth = pos[2]
        if not v.depth_min_m <= depth <= v.depth_max_m:
            raise ConfigError(path, f"[{section}].position",
                              f"depth {depth} m is outside the vehicle's depth limits "
                              f"[{v.depth_min_m}, {v.depth_max_m}]")
        for i, z in enumerate(sc.no_fly):
            gap = math.dist(pos, z.center_ned_m) - z.radius_m - grow
            if gap <= 0.0:
                raise ConfigError(path, f"[{section}].position",
                                  f"{list(pos)} is inside no_fly[{i}] (centre "
                                  f"{list(z.center_ned_m)}, radius {z.radius_m} m, grown by "
                                  f"{grow:.2f} m)")
    mouth = np.asarray(sc.dock.position_ned_m)
    axis = sc.dock.axis_ned
    # the corridor: points from the mouth back along the axis for approach_length
    for i, z in enumerate(sc.no_fly):
        c = np.asarray(z.center_ned_m)
        along = float(np.clip(np.dot(mouth - c, axis), 0.0, sc.dock.approach_length_m))
        closest = mouth - along * axis
        if np.linalg.norm(c - closest) < z.radius_m + grow:
            raise ConfigError(path, f"no_fly[{i}]",
                              f"blocks the dock's approach corridor ({sc.dock.approach_length_m}"
                              f" m straight out of the mouth along the dock axis)")
    end_depth_lo = mouth[2] - sc.dock.approach_length_m * axis[2]
    if end_depth_lo < v.depth_min_m:
        raise ConfigError(path, "[dock].pitch_deg",
                          f"the approach corridor reaches depth {end_depth_lo:.1f} m, above "
                          f"depth_min {v.depth_min_m} m")
