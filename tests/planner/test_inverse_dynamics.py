"""Inverse dynamics against analytic cases (paper eq. 1, 14-16)."""

from __future__ import annotations

import math

import numpy as np

from companion.geometry import body_to_ned
from companion.planner.kinematics import inverse_dynamics


def test_straight_line_in_cross_current_crabs_without_sway() -> None:
    ground = np.array([[1.5, 0.0, 0.0]] * 3)  # due north over ground
    current = np.array([0.0, 0.4, 0.0])  # flowing east
    yaw, pitch, rate, body = inverse_dynamics(ground, np.zeros_like(ground), current)
    np.testing.assert_allclose(yaw, math.atan2(-0.4, 1.5), atol=1e-12)  # nose into the current
    np.testing.assert_allclose(body[:, 0], math.hypot(1.5, 0.4), atol=1e-12)
    np.testing.assert_allclose(body[:, 1:], 0.0, atol=1e-12)
    np.testing.assert_allclose(rate, 0.0, atol=1e-12)
    np.testing.assert_allclose(pitch, 0.0, atol=1e-12)


def test_straight_line_in_cross_current_with_fixed_heading_needs_sway() -> None:
    ground = np.array([[1.5, 0.0, 0.0]])
    current = np.array([0.0, 0.4, 0.0])
    _, _, _, body = inverse_dynamics(ground, np.zeros_like(ground), current,
                                     yaw=np.array([0.0]), yaw_rate=np.array([0.0]))
    np.testing.assert_allclose(body[0], [1.5, -0.4, 0.0], atol=1e-12)  # sway against it


def test_constant_radius_turn_has_yaw_rate_speed_over_radius() -> None:
    radius, speed = 20.0, 1.5
    ang = np.linspace(0.0, 2.0, 50)
    velocity = speed * np.column_stack([-np.sin(ang), np.cos(ang), np.zeros_like(ang)])
    accel = speed**2 / radius * np.column_stack([-np.cos(ang), -np.sin(ang),
                                                 np.zeros_like(ang)])
    yaw, _, rate, body = inverse_dynamics(velocity, accel, np.zeros(3))
    np.testing.assert_allclose(rate, speed / radius, rtol=1e-12)
    np.testing.assert_allclose(body[:, 0], speed, rtol=1e-12)
    np.testing.assert_allclose(np.diff(yaw), np.diff(ang), atol=1e-12)  # unwrapped


def test_climb_gives_flight_path_pitch() -> None:
    ground = np.array([[1.0, 0.0, -0.2]])  # rising (z down)
    _, pitch, _, body = inverse_dynamics(ground, np.zeros_like(ground), np.zeros(3))
    assert math.isclose(pitch[0], math.atan2(0.2, 1.0), abs_tol=1e-12)
    np.testing.assert_allclose(body[0], [math.hypot(1.0, 0.2), 0.0, 0.0], atol=1e-12)


def test_kinematic_identity_holds_for_random_motion() -> None:
    rng = np.random.default_rng(5)
    ground = rng.normal(0.0, 1.0, size=(100, 3))
    accel = rng.normal(0.0, 0.2, size=(100, 3))
    current = np.array([0.3, -0.2, 0.0])
    yaw, pitch, _, body = inverse_dynamics(ground, accel, current)
    np.testing.assert_allclose(body_to_ned(yaw, pitch, body) + current, ground, atol=1e-12)
