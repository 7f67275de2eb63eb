"""The entry the planner chooses at the mouth: surge and crab against the funnel's limits."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from companion.config import Scenario
from companion.planner.approach import approach_entry, entry_errors, entry_velocity_ned


def entry(paper: Scenario, speed: float, towards_deg: float, **planner: object
          ) -> tuple[float, float, np.ndarray]:
    """(surge, crab, ground velocity at the mouth) for a current relative to the dock axis."""
    d = paper.dock
    c = speed * np.array([math.cos(d.yaw_rad + math.radians(towards_deg)),
                          math.sin(d.yaw_rad + math.radians(towards_deg)), 0.0])
    opts = dataclasses.replace(paper.planner, **planner)
    u, crab = approach_entry(d, c, paper.vehicle, opts)
    v = entry_velocity_ned(d.yaw_rad + crab, d.pitch_rad, np.array([u]), c)[0]
    return u, crab, v


def course_off_axis_deg(paper: Scenario, v: np.ndarray) -> float:
    return math.degrees(float(entry_errors(paper.dock.yaw_rad, paper.dock.pitch_rad, v)[0][0]))


def test_the_nominal_entry_is_kept_when_it_has_its_margin(paper: Scenario) -> None:
    # the paper's 0.35 m/s at 45 deg to the axis: course 11.2 deg, 1.27 m/s over ground
    u, crab, v = entry(paper, 0.35, 45.0)
    assert (u, crab) == (paper.dock.approach_speed_mps, 0.0)
    assert course_off_axis_deg(paper, v) == pytest.approx(11.2, abs=0.05)


def test_a_cross_current_is_met_faster_before_any_crab(paper: Scenario) -> None:
    u, crab, v = entry(paper, 0.3, 90.0)  # nominal course: 16.7 deg
    assert crab == 0.0 and u > paper.dock.approach_speed_mps
    assert course_off_axis_deg(paper, v) < 15.0
    assert np.linalg.norm(v) <= paper.dock.entry_speed_limit_mps - 0.2
    # the slowest such surge: 0.01 m/s less loses the margin
    slower = entry_velocity_ned(paper.dock.yaw_rad, 0.0, np.array([u - 0.01]),
                                v - entry_velocity_ned(paper.dock.yaw_rad, 0.0,
                                                       np.array([u]), np.zeros(3))[0])[0]
    assert course_off_axis_deg(paper, slower) >= 15.0


def test_a_strong_cross_current_is_crabbed_into(paper: Scenario) -> None:
    _, crab, v = entry(paper, 0.6, 90.0)
    # the water flows to starboard of the axis: the bow turns to port, up into it...
    assert -15.0 - 1e-9 <= math.degrees(crab) < 0.0
    assert course_off_axis_deg(paper, v) < 15.0  # ...so the course keeps its margin
    assert np.linalg.norm(v) <= paper.dock.entry_speed_limit_mps - 0.2
    # without crab allowed, only the bare limits can be met, or none
    _, crab0, v0 = entry(paper, 0.6, 90.0, approach_crab_max_deg=0.0)
    assert crab0 == 0.0 and course_off_axis_deg(paper, v0) >= 15.0


def test_a_following_current_is_met_slower(paper: Scenario) -> None:
    u, crab, v = entry(paper, 0.6, 0.0)  # nominal: 1.6 m/s over ground, limit 1.5 - 0.2
    assert crab == 0.0 and u == pytest.approx(0.7, abs=1e-9)
    assert np.linalg.norm(v) == pytest.approx(1.3, abs=1e-9)


def test_fixed_mode_is_the_nominal_entry_whatever_the_current(paper: Scenario) -> None:
    u, crab, _ = entry(paper, 0.7, 90.0, approach_speed_mode="fixed")
    assert (u, crab) == (paper.dock.approach_speed_mps, 0.0)


def test_without_an_entry_that_keeps_the_margin_the_largest_share_is_taken(
        paper: Scenario) -> None:
    # 0.8 m/s across: no surge and crab keep 5 deg and 0.2 m/s on every limit
    u, crab, v = entry(paper, 0.8, 90.0)
    half, limit = 20.0, paper.dock.entry_speed_limit_mps

    def share(course_deg: float, crab_deg: float, speed: float) -> float:
        return min((half - max(course_deg, abs(crab_deg))) / 5.0, (limit - speed) / 0.2)

    chosen = share(course_off_axis_deg(paper, v), math.degrees(crab), float(np.linalg.norm(v)))
    assert 0.0 < chosen < 1.0
    c = v - entry_velocity_ned(paper.dock.yaw_rad + crab, 0.0, np.array([u]), np.zeros(3))[0]
    for other_u in (0.8, 1.2, 1.6, 2.0):  # no other entry keeps more of the margin
        for other_crab in (-15.0, -10.0, -5.0, 0.0):
            w = entry_velocity_ned(paper.dock.yaw_rad + math.radians(other_crab), 0.0,
                                   np.array([other_u]), c)[0]
            assert share(course_off_axis_deg(paper, w), other_crab,
                         float(np.linalg.norm(w))) <= chosen + 1e-9


@pytest.mark.parametrize("towards_deg", [0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0,
                                         210.0, 240.0, 270.0, 300.0, 330.0])
@pytest.mark.parametrize("speed", [0.2, 0.5, 0.8, 1.1])
def test_an_entry_chosen_without_crab_is_the_entry_with_crab_forbidden(
        paper: Scenario, speed: float, towards_deg: float) -> None:
    # problem_from_scenario relies on it: the retry without crab needs no second choice
    u, crab, _ = entry(paper, speed, towards_deg)
    u0, crab0, _ = entry(paper, speed, towards_deg, approach_crab_max_deg=0.0)
    assert crab0 == 0.0
    if crab == 0.0:
        assert u0 == u
