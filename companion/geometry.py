"""Plain geometry shared by the companion and the emulator: rotations, angles, frames.

Rotation body to NED is ``R(yaw, pitch) = Rz(yaw) Ry(pitch)`` (paper eq. 2, roll ignored).
"""

from __future__ import annotations

import math

import numpy as np


def wrap_pi(angle_rad: np.ndarray | float) -> np.ndarray | float:
    """Wrap an angle (or array of angles) into [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def rotation_body_to_ned(yaw_rad: float, pitch_rad: float) -> np.ndarray:
    """``Rz(yaw) Ry(pitch)``, shape (3, 3)."""
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    return np.array([[cy * cp, -sy, cy * sp], [sy * cp, cy, sy * sp], [-sp, 0.0, cp]])


def hull_axis_ned(yaw_rad: float, pitch_rad: float) -> tuple[float, float, float]:
    """The body x axis in NED (the first column of :func:`rotation_body_to_ned`), in
    scalars: it is taken on every physics step and every telemetry sample."""
    c = math.cos(pitch_rad)
    return (c * math.cos(yaw_rad), c * math.sin(yaw_rad), -math.sin(pitch_rad))


def body_to_ned(yaw_rad: np.ndarray, pitch_rad: np.ndarray, body: np.ndarray) -> np.ndarray:
    """Rotate body-frame vectors to NED, vectorised: angles shape (N,), body shape (N, 3)."""
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    u, v, w = body[..., 0], body[..., 1], body[..., 2]
    return np.stack(
        [cy * cp * u - sy * v + cy * sp * w, sy * cp * u + cy * v + sy * sp * w, -sp * u + cp * w],
        axis=-1,
    )


def ned_to_body(yaw_rad: np.ndarray, pitch_rad: np.ndarray, ned: np.ndarray) -> np.ndarray:
    """Inverse of :func:`body_to_ned` (the transpose), same shapes."""
    cy, sy = np.cos(yaw_rad), np.sin(yaw_rad)
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    n, e, d = ned[..., 0], ned[..., 1], ned[..., 2]
    return np.stack(
        [cy * cp * n + sy * cp * e - sp * d, -sy * n + cy * e, cy * sp * n + sy * sp * e + cp * d],
        axis=-1,
    )


def ned_to_enu(ned: np.ndarray) -> np.ndarray:
    """NED vectors to ENU (Foxglove's frame): shape (..., 3) in, same shape out."""
    ned = np.asarray(ned, dtype=float)
    return np.stack([ned[..., 1], ned[..., 0], -ned[..., 2]], axis=-1)


def yaw_pitch_to_quaternion_enu(yaw_ned_rad: float, pitch_ned_rad: float,
                                roll_ned_rad: float = 0.0) -> tuple[float, float, float, float]:
    """Orientation of a body with NED yaw, pitch and roll, as an ENU quaternion (x, y, z, w)
    of the body's forward-left-up axes.

    In ENU the body's forward axis has heading ``pi/2 - yaw`` (counter-clockwise from east)
    and elevation ``pitch``; a rotation about z by that heading, then about the new y by
    ``-pitch``, then about the new x by ``roll`` (starboard down: the left side up).
    """
    heading = math.pi / 2.0 - yaw_ned_rad
    hz, hp, hr = 0.5 * heading, -0.5 * pitch_ned_rad, 0.5 * roll_ned_rad
    cz, sz, cp, sp = math.cos(hz), math.sin(hz), math.cos(hp), math.sin(hp)
    cr, sr = math.cos(hr), math.sin(hr)
    # q = qz(heading) * qy(-pitch) * qx(roll)
    return (cz * cp * sr - sz * sp * cr, cz * sp * cr + sz * cp * sr,
            sz * cp * cr - cz * sp * sr, cz * cp * cr + sz * sp * sr)
