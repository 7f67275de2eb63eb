"""Telemetry decoding (drops and counts impossible values) and the state fuser."""

from __future__ import annotations

import math
import os

os.environ["MAVLINK20"] = "1"

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from companion.decoder import DecoderLimits, TelemetryDecoder
from companion.telemetry import (
    Attitude,
    AutopilotHeartbeat,
    LandingTarget,
    LocalPosition,
    TelemetryFuser,
    ardusub_mode_name,
)

_SENDER = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def wire(msg):
    """Pack and parse, as the message would arrive."""
    return mavlink.MAVLink(None).parse_char(msg.pack(_SENDER))


def attitude(t_ms, roll=0.0, pitch=0.1, yaw=0.5, yawspeed=0.02):
    return wire(_SENDER.attitude_encode(t_ms, roll, pitch, yaw, 0.0, 0.0, yawspeed))


def position(t_ms, x=1.0, vx=0.5):
    return wire(_SENDER.local_position_ned_encode(t_ms, x, 2.0, 3.0, vx, 0.0, 0.1))


def heartbeat(custom_mode=4, base_mode=1 | 8 | 128):
    return wire(_SENDER.heartbeat_encode(12, 3, base_mode, custom_mode, 4))


def test_heartbeat_flags_and_mode_names():
    hb = TelemetryDecoder().decode(heartbeat())
    assert isinstance(hb, AutopilotHeartbeat)
    assert (hb.mode_name, hb.armed, hb.guided, hb.custom_mode, hb.system_id) == (
        "GUIDED", True, True, 4, 1)
    assert ardusub_mode_name(19) == "MANUAL"
    assert ardusub_mode_name(99) == "MODE_99"


def test_decodes_local_position_in_ned():
    sample = TelemetryDecoder().decode(position(1500))
    assert sample == LocalPosition(1.5, (1.0, 2.0, 3.0), pytest.approx((0.5, 0.0, 0.1)))


@pytest.mark.parametrize(
    ("msg", "counter"),
    [
        (attitude(1000, yaw=math.nan), "dropped_non_finite"),
        (attitude(1000, roll=math.inf), "dropped_non_finite"),
        (attitude(1000, yaw=4.0), "dropped_out_of_range"),
        (attitude(1000, pitch=2.0), "dropped_out_of_range"),
        (attitude(1000, yawspeed=100.0), "dropped_out_of_range"),
        (position(1000, x=math.nan), "dropped_non_finite"),
        (position(1000, x=1e7), "dropped_out_of_range"),
        (position(1000, vx=300.0), "dropped_out_of_range"),
    ],
)
def test_drops_and_counts_impossible_values(msg, counter):
    decoder = TelemetryDecoder()
    assert decoder.decode(msg) is None
    stats = decoder.stats()
    assert getattr(stats, counter) == 1
    assert stats.dropped == 1 and stats.decoded == 0
    assert decoder.latest_t_boot_s is None  # a dropped sample does not move vehicle time


def test_time_going_backwards_is_dropped_per_type_within_tolerance():
    decoder = TelemetryDecoder(DecoderLimits(time_backwards_tolerance_s=0.01))
    assert decoder.decode(attitude(2000)) is not None
    assert decoder.decode(position(1000)) is not None  # another type: its own clock
    assert decoder.decode(attitude(1995)) is not None  # 5 ms back: within tolerance
    assert decoder.decode(attitude(1500)) is None
    assert decoder.stats().dropped_time_backwards == 1
    assert decoder.stats().dropped_by_type == (("ATTITUDE", 1),)
    assert decoder.latest_t_boot_s == pytest.approx(2.0)


def test_reboot_is_accepted_after_consistent_samples():
    decoder = TelemetryDecoder(DecoderLimits(reboot_confirm_samples=3))
    assert decoder.decode(attitude(600_000)) is not None
    assert decoder.decode(attitude(100)) is None
    assert decoder.decode(attitude(200)) is None
    sample = decoder.decode(attitude(300))
    assert isinstance(sample, Attitude) and sample.t_boot_s == pytest.approx(0.3)
    assert decoder.reboots == 1
    assert decoder.latest_t_boot_s == pytest.approx(0.3)
    assert decoder.decode(position(400)) is not None  # other types start over too


def test_landing_target_needs_a_valid_local_ned_position():
    decoder = TelemetryDecoder()
    decoder.decode(attitude(5000))
    good = wire(_SENDER.landing_target_encode(0, 0, 1, 0, 0, 12.0, 0, 0, 40.0, 5.0, 20.0,
                                              (1.0, 0.0, 0.0, 0.0), 0, 1))
    sample = decoder.decode(good)
    assert isinstance(sample, LandingTarget)
    assert sample.position_ned_m == (40.0, 5.0, 20.0)
    assert sample.t_boot_s == pytest.approx(5.0)  # no boot time given: latest vehicle time
    assert sample.orientation_wxyz == (1.0, 0.0, 0.0, 0.0)
    invalid = wire(_SENDER.landing_target_encode(0, 0, 1, 0, 0, 12.0, 0, 0, 40.0, 5.0, 20.0,
                                                 (1.0, 0.0, 0.0, 0.0), 0, 0))
    assert decoder.decode(invalid) is None
    assert decoder.stats().dropped_unusable == 1


def test_a_dock_report_in_another_frame_is_said_once_then_counted(caplog):
    # a sensor reporting in BODY_FRD (precision landing's frame) was dropped with a count only
    decoder = TelemetryDecoder()
    body = wire(_SENDER.landing_target_encode(0, 0, mavlink.MAV_FRAME_BODY_FRD, 0, 0, 12.0, 0,
                                              0, 4.0, 0.5, 1.0, (1.0, 0.0, 0.0, 0.0), 0, 1))
    with caplog.at_level("WARNING", logger="companion.decoder"):
        assert decoder.decode(body) is None
        assert decoder.decode(body) is None
    said = [r.getMessage() for r in caplog.records]
    assert said == ["LANDING_TARGET from 1:1 in frame 12 ignored: only MAV_FRAME_LOCAL_NED "
                    "positions are used (later ones counted as unusable)"]
    assert decoder.stats().dropped_unusable == 2


def test_other_messages_are_ignored_and_counted():
    decoder = TelemetryDecoder()
    assert decoder.decode(wire(_SENDER.vfr_hud_encode(0, 0, 0, 0, 0, 0))) is None
    assert decoder.stats().ignored == 1


def test_fuser_builds_state_once_position_attitude_and_heartbeat_are_known():
    decoder, fuser = TelemetryDecoder(), TelemetryFuser()
    assert fuser.update(decoder.decode(position(1000))) is None
    assert fuser.update(decoder.decode(attitude(1020, yaw=0.7))) is None
    state = fuser.update(decoder.decode(heartbeat()))
    assert state is not None
    assert (state.t_boot_s, state.position_t_boot_s, state.attitude_t_boot_s) == pytest.approx(
        (1.02, 1.0, 1.02))
    assert state.position_ned_m == (1.0, 2.0, 3.0)
    assert state.yaw_rad == pytest.approx(0.7)
    assert (state.mode_name, state.armed) == ("GUIDED", True)
    # the same mode and arming state again: nothing new
    assert fuser.update(decoder.decode(heartbeat())) is None
    assert fuser.update(decoder.decode(heartbeat(custom_mode=19, base_mode=1))).mode_name == (
        "MANUAL")
    # a sample older than the one held is ignored
    assert fuser.update(LocalPosition(0.5, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))) is None
    fuser.reset()
    assert fuser.snapshot() is None


@pytest.mark.parametrize(("severity", "level"), [
    (mavlink.MAV_SEVERITY_EMERGENCY, "fatal"), (mavlink.MAV_SEVERITY_ALERT, "fatal"),
    (mavlink.MAV_SEVERITY_CRITICAL, "error"), (mavlink.MAV_SEVERITY_ERROR, "error"),
    (mavlink.MAV_SEVERITY_WARNING, "warning"), (mavlink.MAV_SEVERITY_NOTICE, "info"),
    (mavlink.MAV_SEVERITY_INFO, "info"), (mavlink.MAV_SEVERITY_DEBUG, "debug")])
def test_a_status_text_keeps_its_severity_as_a_log_level(severity, level):
    # every autopilot text went to /log as info: a failsafe looked routine in Foxglove
    text = TelemetryDecoder().decode(wire(_SENDER.statustext_encode(severity, b"Leak!")))
    assert text.text == "Leak!" and text.severity == severity
    assert text.level == level
