"""The constraint hinges against their definitions, one constraint and one node at a time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.config import Scenario
from companion.planner import CONSTRAINTS, problem_from_scenario
from companion.planner.constraints import EXACT, Margins, describe_violations, hinges
from companion.planner.kinematics import Kinematics
from companion.planner.problem import DockingProblem


def random_kinematics(problem: DockingProblem, rng: np.random.Generator, batch: int,
                      nodes: int) -> Kinematics:
    """Samples that break every limit somewhere: around the spheres and the dock mouth,
    speeds and angles beyond their limits."""
    centers = np.vstack([problem.sphere_centers_ned_m, problem.end_position[None]])
    near = centers[rng.integers(0, centers.shape[0], (batch, nodes))]
    position = near + rng.normal(0.0, 8.0, (batch, nodes, 3))
    position[0, :3, 2] = [-1.0, 0.5, 200.0]  # above and below the depth limits
    body = rng.normal(0.0, 1.0, (batch, nodes, 3))
    body[..., 0] += 1.2
    z = np.zeros((batch, nodes))
    return Kinematics(position=position, velocity=np.zeros_like(position),
                      accel=np.zeros_like(position), speed=z + 1.0, arc_m=z, t_s=z,
                      pitch=rng.normal(0.0, 0.4, (batch, nodes)),
                      yaw_rate=rng.normal(0.0, 0.2, (batch, nodes)), body=body,
                      surge_accel=rng.normal(0.0, 0.3, (batch, nodes - 1)),
                      turn_per_m=z, water=np.zeros_like(position))


def by_definition(problem: DockingProblem, kin: Kinematics, m: Margins, b: int, i: int
                  ) -> dict[str, float]:
    """The violation of every node constraint at node ``i`` of candidate ``b``."""
    lim = problem.limits
    f = m.limit_factor
    depth = kin.position[b, i, 2]
    u, v, w = kin.body[b, i]
    half = 0.5 * problem.dock.entrance_angle_rad
    rel = kin.position[b, i] - problem.end_position
    dist = float(np.linalg.norm(rel))
    along = float(rel @ -problem.dock.axis_ned)
    cone = 0.0
    if dist <= problem.dock.approach_length_m:
        off_axis = math.sqrt(max(dist**2 - along**2, 0.0))
        cone = max(off_axis - math.tan(half * m.cone_factor) * along, 0.0) if along >= 0 \
            else dist
    grown = problem.sphere_radii_m + m.sphere_m
    cuts = [g - float(np.linalg.norm(kin.position[b, i] - c))
            for c, g in zip(problem.sphere_centers_ned_m, grown, strict=True)]
    return {
        "depth": max(lim.depth_min_m - depth, depth - lim.depth_max_m, 0.0),
        "surge": max(lim.surge_min_mps - u, u - lim.surge_max_mps, 0.0),
        "sway": max(abs(v) - lim.sway_max_mps * f, 0.0),
        "heave": max(abs(w) - lim.heave_max_mps * f, 0.0),
        "pitch": max(abs(kin.pitch[b, i]) - lim.pitch_max_rad * f, 0.0),
        "yaw_rate": max(abs(kin.yaw_rate[b, i]) - lim.yaw_rate_max_rad_s, 0.0),
        "approach_cone": cone,
        "no_fly": max(max(cuts, default=0.0), 0.0),
    }


@pytest.mark.parametrize("margins", [EXACT, Margins(sphere_m=0.3, limit_factor=0.9,
                                                    cone_factor=0.8)])
def test_hinges_match_the_definitions(paper: Scenario, margins: Margins) -> None:
    problem = problem_from_scenario(paper)
    kin = random_kinematics(problem, np.random.default_rng(3), batch=3, nodes=40)
    h = hinges(problem, kin, margins)
    assert set(h) == set(CONSTRAINTS)
    for b in range(3):
        for i in range(40):
            for name, value in by_definition(problem, kin, margins, b, i).items():
                assert h[name][b, i] == pytest.approx(value, abs=1e-9), (name, b, i)
    accel = np.maximum(np.abs(kin.surge_accel) - problem.limits.accel_max_mps2, 0.0)
    np.testing.assert_allclose(h["surge_accel"], accel, atol=1e-12)
    # the draw breaks every node constraint somewhere, and meets each somewhere
    for name in ("depth", "surge", "sway", "heave", "pitch", "yaw_rate", "approach_cone",
                 "no_fly", "surge_accel"):
        assert (h[name] > 0.0).any() and (h[name] == 0.0).any(), name
    # fixed by the boundary conditions: the paper's entry meets them
    for name in ("approach_course", "approach_pitch", "entry_speed"):
        assert h[name].shape == (3, 1) and not h[name].any()


def test_no_spheres_no_no_fly_violation(paper: Scenario) -> None:
    problem = problem_from_scenario(paper)
    empty = type(problem)(problem.start, problem.dock, problem.limits,
                          problem.current_ned_mps, np.zeros((0, 3)), np.zeros(0),
                          problem.options)
    kin = random_kinematics(problem, np.random.default_rng(4), batch=2, nodes=10)
    assert not hinges(empty, kin, EXACT)["no_fly"].any()
    assert hinges(problem, kin, EXACT)["no_fly"].any()


def test_violations_are_described_worst_first_against_their_scales() -> None:
    v = dict.fromkeys(CONSTRAINTS, 0.0)
    # against the penalty scales (0.5 m, 0.01 rad/s, 0.1 m): 0.9, 1.0 and 20
    v.update(depth=0.45, yaw_rate=0.01, no_fly=2.0)
    assert describe_violations(v) == "no_fly 2 m, yaw_rate 0.573 deg/s, depth 0.45 m"
    assert describe_violations(dict.fromkeys(CONSTRAINTS, 0.0)) == ""
