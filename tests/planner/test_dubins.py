"""The shortest bounded-turn path between two horizontal poses."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from companion.planner.dubins import ARC_STEP_RAD, shortest_path

RADIUS = 7.0
coord = st.floats(min_value=-30.0, max_value=30.0, allow_nan=False)
angle = st.floats(min_value=-math.pi, max_value=math.pi, allow_nan=False)


def _unit(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


pose = st.tuples(coord, coord, angle)


@settings(max_examples=300, deadline=None)
@given(start=pose, end=pose)
# two poses 6e-8 m apart on one heading, whose circles on either side touch to 4e-15 m: the
# turn one way and back was refused as overlapping, and the path was a 44 m loop (CI found it)
@example(start=(-5.960464477539063e-08, 0.0, -5.960464477539063e-08),
         end=(0.0, 0.0, -5.960464477539063e-08))
def test_the_path_joins_the_poses_and_turns_no_tighter_than_its_radius(
        start: tuple[float, float, float], end: tuple[float, float, float]) -> None:
    (x0, y0, a0), (x1, y1, a1) = start, end
    p0, p1 = np.array([x0, y0, 5.0]), np.array([x1, y1, 9.0])
    length, pts = shortest_path(p0, _unit(a0), p1, _unit(a1), RADIUS)
    np.testing.assert_allclose(pts[0], p0, atol=1e-9)
    np.testing.assert_allclose(pts[-1], p1, atol=1e-9)
    if length < 1e-6:  # one pose seen from above: the two ends only
        assert pts.shape == (2, 3)
        return
    seg = np.diff(pts[:, :2], axis=0)
    seg_m = np.linalg.norm(seg, axis=1)
    assert seg_m.min() > 1e-7, "no repeated point"
    d = seg / seg_m[:, None]
    half_step = math.cos(0.5 * ARC_STEP_RAD) - 1e-9
    # leaving along the start heading, arriving along the end heading (a chord of the
    # first or last arc is half a step off its tangent)
    assert d[0] @ _unit(a0) >= half_step and d[-1] @ _unit(a1) >= half_step
    # the chords turn by at most one step, and each arc's chords are those of its circle
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", d[1:], d[:-1]), -1.0, 1.0))
    assert turn.size == 0 or turn.max() <= ARC_STEP_RAD + 1e-6
    # the polyline is the path's chords: a little shorter, never longer; no shorter path
    # than the straight line between the ends
    assert half_step * length - 1e-6 <= seg_m.sum() <= length + 1e-6
    assert length >= math.dist(p0[:2], p1[:2]) - 1e-9
    # depth goes linearly from one end's to the other's
    assert np.all(np.diff(pts[:, 2]) >= -1e-12)


@pytest.mark.parametrize("heading_deg", [0.0, 52.0, 137.0, -101.0])
def test_a_straight_ahead_pose_is_the_straight_line(heading_deg: float) -> None:
    # off the axes, an arc that should be none came out as a whole circle by rounding
    # (52 deg, 20 m ahead: 22.28 m and 9 points)
    h = _unit(math.radians(heading_deg))
    p0 = np.array([3.0, -4.0, 5.0])
    p1 = p0 + np.r_[20.0 * h, 0.0]
    length, pts = shortest_path(p0, h, p1, h, RADIUS)
    assert math.isclose(length, 20.0, abs_tol=1e-9)
    assert pts.shape == (2, 3)


@pytest.mark.parametrize("heading_deg", [0.0, 52.0, 137.0, -101.0])
@pytest.mark.parametrize("side", [1, -1])
def test_a_quarter_turn_is_the_quarter_circle(heading_deg: float, side: int) -> None:
    a = math.radians(heading_deg)
    h0, h1 = _unit(a), _unit(a + side * math.pi / 2.0)
    p0 = np.array([1.0, 2.0, 5.0])
    centre = p0[:2] + side * RADIUS * np.array([-h0[1], h0[0]])
    p1 = np.r_[centre - side * RADIUS * np.array([-h1[1], h1[0]]), 5.0]
    length, _pts = shortest_path(p0, h0, p1, h1, RADIUS)
    assert math.isclose(length, 0.5 * math.pi * RADIUS, rel_tol=1e-9)


def test_turning_round_to_a_point_just_ahead_is_a_loop_of_three_turns() -> None:
    # the retry's case: heading away from the corridor's end, to be at a point 5.7 m
    # further out heading back. The loop stays out there (never nearer the dock, at +x,
    # than the start) and is shorter than going out, a half turn and an S-bend back onto
    # the line (about (pi + 6) R)
    p0 = np.array([-15.0, 0.0, 10.0])
    length, pts = shortest_path(p0, _unit(math.pi), np.array([-20.7, 0.0, 10.0]), _unit(0.0),
                                RADIUS)
    assert pts[:, 0].max() <= -15.0 + 1e-9
    assert 2.0 * math.pi * RADIUS < length < (math.pi + 6.0) * RADIUS
    seg = np.diff(pts[:, :2], axis=0)
    d = seg / np.linalg.norm(seg, axis=1)[:, None]
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    assert np.all(np.abs(cross) > 1e-6), "turning all the way: no straight"
    assert np.any(cross > 0.0) and np.any(cross < 0.0), "both ways"
