"""Setpoint type masks (mavlink.md values) and the encoding round trip through pymavlink."""

from __future__ import annotations

import math
import os

os.environ["MAVLINK20"] = "1"

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.setpoint import (
    FLOAT32_MAX,
    TYPE_MASK_POSITION_VELOCITY_ACCEL_YAW,
    TYPE_MASK_POSITION_VELOCITY_YAW,
    TYPE_MASK_POSITION_YAW,
    Setpoint,
)

P = (10.0, -4.0, 25.0)
V = (1.5, 0.25, -0.125)
A = (0.1, 0.0, 0.05)


@pytest.mark.parametrize(
    ("setpoint", "mask"),
    [
        (Setpoint(0.0, P, V, yaw_rad=0.3), 2496),
        (Setpoint.hold(P, 0.3, 0.0), 2552),
        (Setpoint(0.0, P, None), 3576),
        (Setpoint(0.0, P, V), 3520),
        (Setpoint(0.0, P, V, A), 3072),
        (Setpoint(0.0, P, V, A, yaw_rad=0.3), 2048),
        (Setpoint(0.0, P, V, yaw_rad=0.3, yaw_rate_rad_s=0.1), 448),
    ],
)
def test_type_mask_matches_the_mavlink_notes(setpoint, mask):
    assert setpoint.type_mask == mask


def test_named_masks():
    assert TYPE_MASK_POSITION_VELOCITY_YAW == 2496
    assert TYPE_MASK_POSITION_YAW == 2552
    assert TYPE_MASK_POSITION_VELOCITY_ACCEL_YAW == 2048


def test_encode_round_trips_through_pymavlink():
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    sp = Setpoint(123.4567, P, V, yaw_rad=-2.5)
    frame = sp.encode(sender, target_system=1, target_component=1).pack(sender)
    got = mavlink.MAVLink(None).parse_char(frame)
    assert got.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
    assert (got.time_boot_ms, got.target_system, got.target_component, got.coordinate_frame,
            got.type_mask) == (123457, 1, 1, 1, 2496)
    assert (got.x, got.y, got.z) == pytest.approx(P)
    assert (got.vx, got.vy, got.vz) == pytest.approx(V)
    assert got.yaw == pytest.approx(-2.5)
    # ignored fields are zeros, never NaN
    assert (got.afx, got.afy, got.afz, got.yaw_rate) == (0.0, 0.0, 0.0, 0.0)
    assert (got.get_srcSystem(), got.get_srcComponent()) == (1, 191)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"t_boot_s": math.nan},
        {"t_boot_s": -1.0},
        {"position_ned_m": (0.0, math.inf, 0.0)},
        {"velocity_ned_mps": (0.0, 0.0)},
        {"yaw_rad": math.nan},
        {"frame": 3},
        # finite but past float32: the wire's pack would fail with an OverflowError
        {"position_ned_m": (1e39, 0.0, 0.0)},
        {"accel_ned_mps2": (0.0, -4e38, 0.0)},
        {"yaw_rate_rad_s": 1e300},
    ],
)
def test_rejects_invalid_setpoints(kwargs):
    fields = {"t_boot_s": 1.0, "position_ned_m": P, "velocity_ned_mps": V, "yaw_rad": 0.0}
    fields.update(kwargs)
    with pytest.raises(ValueError, match="setpoint"):
        Setpoint(**fields)


def test_the_largest_float32_still_packs():
    sp = Setpoint(t_boot_s=1.0, position_ned_m=(FLOAT32_MAX, -FLOAT32_MAX, 0.0),
                  velocity_ned_mps=V)
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    got = mavlink.MAVLink(None).parse_char(sp.encode(sender, 1).pack(sender))
    assert (got.x, got.y) == (FLOAT32_MAX, -FLOAT32_MAX)


def test_as_dict_carries_mask_and_frame():
    record = Setpoint.hold(P, 0.5, 2.0).as_dict()
    assert (record["type_mask"], record["frame"], record["velocity_ned_mps"]) == (2552, 1, None)
