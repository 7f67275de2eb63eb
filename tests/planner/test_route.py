"""The coarse initial route: segment clearance and the route round the paper's spheres."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from companion.config import Scenario
from companion.planner import cone_entry, problem_from_scenario, segments
from companion.planner.constraints import OPTIMISE, cone_violation
from companion.planner.problem import DockingProblem
from companion.planner.route import initial_route, resample_polyline
from companion.planner.segments import pairs_clear, segment_clear
from companion.scenarios import suite

CENTER = np.array([[10.0, 0.0, 0.0]])
RADIUS = np.array([2.0])


def test_a_segment_through_a_sphere_is_not_clear_and_one_beside_it_is() -> None:
    a = np.array([[0.0, 0.0, 0.0], [0.0, 2.5, 0.0], [0.0, 1.9, 0.0]])
    b = np.array([[20.0, 0.0, 0.0], [20.0, 2.5, 0.0], [20.0, 1.9, 0.0]])
    np.testing.assert_array_equal(segment_clear(a, b, CENTER, RADIUS), [False, True, False])


def test_the_nearest_point_of_a_short_segment_is_its_end() -> None:
    # the line through it passes the centre; the segment stops 1 m short of the sphere
    a, b = np.array([[0.0, 0.0, 0.0]]), np.array([[7.0, 0.0, 0.0]])
    assert segment_clear(a, b, CENTER, RADIUS)[0]
    assert not segment_clear(a, np.array([[8.5, 0.0, 0.0]]), CENTER, RADIUS)[0]


def test_pairs_from_dot_products_agree_with_segment_clear() -> None:
    rng = np.random.default_rng(5)
    centers = rng.uniform(-20.0, 20.0, (4, 3))
    radii = rng.uniform(2.0, 8.0, 4)
    # nodes on and near the spheres' surfaces, where the answer is closest to flipping
    k = rng.integers(0, 4, 300)
    u = rng.normal(size=(300, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    nodes = centers[k] + u * (radii[k] * rng.uniform(0.9, 1.6, 300))[:, None]
    ii, jj = np.triu_indices(nodes.shape[0], 1)
    want = segment_clear(nodes[ii], nodes[jj], centers, radii)
    assert 0.05 < want.mean() < 0.95
    np.testing.assert_array_equal(pairs_clear(nodes, ii, jj, centers, radii), want)


def test_pairs_are_tested_in_blocks_with_the_same_answer(monkeypatch) -> None:
    # in one piece the (pairs, spheres) arrays took 5.9 GB at 60 spheres
    rng = np.random.default_rng(6)
    centers = rng.uniform(-30.0, 30.0, (7, 3))
    radii = rng.uniform(6.0, 12.0, 7)
    nodes = rng.uniform(-40.0, 40.0, (120, 3))
    ii, jj = np.triu_indices(nodes.shape[0], 1)
    whole = pairs_clear(nodes, ii, jj, centers, radii)
    assert ii.size * radii.size < segments.PAIR_BLOCK_ELEMENTS  # one block: the reference
    monkeypatch.setattr(segments, "PAIR_BLOCK_ELEMENTS", 100)  # 14 pairs a block, 510 blocks
    np.testing.assert_array_equal(pairs_clear(nodes, ii, jj, centers, radii), whole)
    assert 0.05 < whole.mean() < 0.95


def test_the_paper_route_runs_from_the_start_round_every_sphere_into_the_corridor(
        paper: Scenario) -> None:
    problem = problem_from_scenario(paper)
    route = initial_route(problem)
    np.testing.assert_allclose(route[0], problem.start_position)
    np.testing.assert_allclose(route[-1], problem.end_position)
    # the last leg runs down the dock axis from approach_length out
    np.testing.assert_allclose(
        route[-2], problem.end_position - problem.dock.axis_ned * problem.dock.approach_length_m)
    assert segment_clear(route[:-1], route[1:], problem.sphere_centers_ned_m,
                         problem.sphere_radii_m).all()
    # and it detours: longer than the straight line, which cuts a sphere
    straight = segment_clear(route[:1], route[-1:], problem.sphere_centers_ned_m,
                             problem.sphere_radii_m)[0]
    assert not straight
    assert np.linalg.norm(np.diff(route, axis=0), axis=1).sum() > problem.straight_distance_m


def _off_axis(problem: DockingProblem) -> DockingProblem:
    return problem.with_options(dataclasses.replace(problem.options, cone_entry="off-axis"))


def _length_m(route: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())


def test_asked_to_the_paper_route_cuts_the_corner_into_the_cone(paper: Scenario) -> None:
    # the minimum-time path enters the approach cone near its edge and flies straight to
    # the mouth: the route through an entry point off the axis is shorter than the one
    # held to the axis until approach_length out
    problem = problem_from_scenario(paper)
    on_axis, entered = initial_route(problem), initial_route(_off_axis(problem))
    last = entered[-1] - entered[-2]
    assert np.linalg.norm(last) == pytest.approx(problem.dock.approach_length_m)
    off_deg = math.degrees(math.acos(float(last @ problem.dock.axis_ned) / np.linalg.norm(last)))
    half_deg = 0.5 * math.degrees(problem.dock.entrance_angle_rad)
    assert off_deg == pytest.approx(cone_entry.ENTRY_SHARE * half_deg)
    assert _length_m(entered) < _length_m(on_axis) - 0.3
    assert segment_clear(entered[:-1], entered[1:], problem.sphere_centers_ned_m,
                         problem.sphere_radii_m).all()


def test_every_route_keeps_to_the_cone_near_the_mouth(paper: Scenario) -> None:
    # within approach_length of the mouth a path must lie inside the cone: the legs into an
    # entry point are checked against it, and the leg from one to the mouth is inside
    entered = 0
    for sc in [paper, *suite(paper, 30, 3)]:
        problem = _off_axis(problem_from_scenario(sc))
        route = initial_route(problem)
        dense, _ = resample_polyline(route, 2000)
        cut = cone_violation(problem, dense, OPTIMISE.cone_factor)
        assert float(cut.max()) <= 1e-9, sc.name
        last = route[-1] - route[-2]
        entered += float(last @ problem.dock.axis_ned) < 0.999 * np.linalg.norm(last)
    assert entered >= 10  # the entry points are taken, not only the axis
