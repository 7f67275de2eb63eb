"""Seeded random docking scenarios, for robustness suites and benchmarks.

A suite scenario keeps the paper scenario's vehicle, dock shape and planner settings and
draws the rest: the dock all around the start (ahead, abeam, behind: U-turns included) at
50 to 300 m, any start and dock heading, a current of up to 0.5 m/s from any direction
(redrawn while the final-course condition cannot be met at the dock), and 0 to 4 spheres
placed along the straight line between start and dock (never over the start, the dock or
the dock's approach corridor). Each draw is validated by the same config checks as a file.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from companion.config import Current, Dock, NoFlyZone, Scenario, StartPose
from companion.errors import ConfigError
from companion.planner.constraints import final_approach_errors
from companion.planner.problem import problem_from_scenario
from companion.scenario_geometry import check_geometry


def _check(sc: Scenario) -> bool:
    try:
        check_geometry("<suite>", sc)
    except ConfigError:
        return False
    # judged at planner.md's fixed entry (1 m/s along the axis), whatever the planner would
    # adapt: the suite is then the same set of scenarios for every planner build and option;
    # keep a margin so that a feasible plan exists, not only a feasible final course
    fixed = dataclasses.replace(
        sc, planner=dataclasses.replace(sc.planner, approach_speed_mode="fixed"))
    course, _ = final_approach_errors(problem_from_scenario(fixed))
    return course < 0.8 * 0.5 * sc.dock.entrance_angle_rad


def random_scenario(base: Scenario, rng: np.random.Generator, index: int = 0,
                    max_spheres: int = 4) -> Scenario:
    """One random scenario around ``base`` (its vehicle, dock shape and options)."""
    for _ in range(1000):
        start_pos = np.array([0.0, 0.0, rng.uniform(5.0, 30.0)])
        start_yaw = rng.uniform(-math.pi, math.pi)
        bearing = start_yaw + rng.uniform(-math.pi, math.pi)
        dist = rng.uniform(50.0, 300.0)
        dock_pos = start_pos + np.array([dist * math.cos(bearing), dist * math.sin(bearing),
                                         rng.uniform(-4.0, 10.0)])
        dock_pos[2] = float(np.clip(dock_pos[2], 3.0, 60.0))
        dock_yaw = bearing + rng.normal(0.0, math.radians(50.0))
        current = Current(speed_mps=rng.uniform(0.0, 0.5),
                          direction_rad=rng.uniform(-math.pi, math.pi))
        zones = []
        for _k in range(int(rng.integers(0, max_spheres + 1))):
            f = rng.uniform(0.2, 0.75)
            center = start_pos + f * (dock_pos - start_pos)
            center += np.array([rng.normal(0, 6.0), rng.normal(0, 6.0), rng.normal(0, 1.5)])
            zones.append(NoFlyZone((float(center[0]), float(center[1]), float(center[2])),
                                   float(rng.uniform(2.0, 9.0))))
        d = base.dock
        sc = dataclasses.replace(
            base, name=f"suite-{index}",
            start=StartPose((0.0, 0.0, float(start_pos[2])), start_yaw, 0.0,
                            base.start.speed_mps),
            dock=Dock((float(dock_pos[0]), float(dock_pos[1]), float(dock_pos[2])), dock_yaw,
                      0.0, d.length_m, d.mouth_radius_m, d.throat_radius_m,
                      d.entrance_angle_rad, d.approach_speed_mps, d.approach_length_m),
            current=current, no_fly=tuple(zones), text="")
        if _check(sc):
            return sc
    raise RuntimeError("no valid scenario drawn in 1000 tries")  # pragma: no cover


def suite(base: Scenario, count: int, seed: int) -> list[Scenario]:
    """``count`` seeded random scenarios (the same seed gives the same list)."""
    rng = np.random.default_rng(seed)
    return [random_scenario(base, rng, i) for i in range(count)]
