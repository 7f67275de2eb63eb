"""The planner's start state taken from the reference the vehicle flies."""

from __future__ import annotations

import math

import numpy as np

from companion.guidance_reference import start_of
from companion.guidance_types import Reference
from companion.planner import PlanResult, PlanStatus, Trajectory


def circle_plan(radius_m: float = 20.0, speed_mps: float = 1.0) -> PlanResult:
    """A plan round a horizontal circle, counter-clockwise seen from above in NED (north
    then east): its acceleration points to the centre."""
    t = np.linspace(0.0, 60.0, 601)
    w = speed_mps / radius_m
    pos = np.column_stack([radius_m * np.sin(w * t), radius_m * (1 - np.cos(w * t)),
                           np.full(t.size, 10.0)])
    vel = np.column_stack([speed_mps * np.cos(w * t), speed_mps * np.sin(w * t),
                           np.zeros(t.size)])
    acc = np.column_stack([-speed_mps * w * np.sin(w * t), speed_mps * w * np.cos(w * t),
                           np.zeros(t.size)])
    yaw = w * t
    z = np.zeros(t.size)
    traj = Trajectory(t, pos, vel, acc, yaw, z, np.full(t.size, w), vel.copy())
    return PlanResult(PlanStatus.FEASIBLE, "test", traj, {}, 1.0, 1, 1, 0.1)


def test_a_start_from_the_plan_carries_its_turn() -> None:
    plan = circle_plan()
    ref = Reference("plan", 100.0, plan=plan)
    start = start_of(ref, 110.0)
    w = 1.0 / 20.0
    np.testing.assert_allclose(start.accel_ned_mps2,
                               (-w * math.sin(w * 10.0), w * math.cos(w * 10.0), 0.0),
                               atol=1e-4)
    assert math.isclose(start.yaw_rate_rad_s, w)


def test_a_start_from_a_line_has_no_acceleration() -> None:
    ref = Reference("line", 0.0, origin_ned_m=(0.0, 0.0, 10.0), velocity_ned_mps=(1.0, 0.0, 0.0))
    assert start_of(ref, 5.0).accel_ned_mps2 == (0.0, 0.0, 0.0)
