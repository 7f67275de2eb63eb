"""The emulator speaks MAVLink like ArduSub: heartbeats, modes, arming, ACKs, rates."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.sitl.emulator_harness import Client, client, emulator, scenario_text

pytestmark = pytest.mark.sitl

MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
ATTITUDE = 30


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Client]:
    tmp = tmp_path_factory.mktemp("emu")
    with emulator(tmp, scenario_text()) as (_proc, ports), client(ports[0]) as c:
        yield c


def test_heartbeat_has_ardusub_fields(vehicle: Client) -> None:
    hb = vehicle.autopilot_heartbeat()
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.type == 12, f"want MAV_TYPE_SUBMARINE (12), got {hb.type}"
    assert hb.autopilot == 3, f"want ARDUPILOTMEGA (3), got {hb.autopilot}"
    assert hb.base_mode & 1, f"want CUSTOM_MODE_ENABLED in base_mode, got {hb.base_mode}"
    assert not hb.base_mode & 128, "disarmed at boot"
    assert hb.custom_mode == 19, f"want MANUAL (19) at boot, got {hb.custom_mode}"
    assert hb.system_status == 3, f"want STANDBY (3), got {hb.system_status}"


def test_unknown_command_is_unsupported(vehicle: Client) -> None:
    ack = vehicle.command(31000)  # MAV_CMD_USER_1
    assert ack.result == 3, f"want UNSUPPORTED (3), got {ack.result}"


def test_guided_and_arm_are_acked_and_seen_in_the_next_heartbeat(vehicle: Client) -> None:
    ack = vehicle.command(MAV_CMD_DO_SET_MODE, 1, 4)
    assert ack.result == 0, f"want ACCEPTED for GUIDED, got {ack.result}"
    ack = vehicle.command(MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert ack.result == 0, f"want ACCEPTED for arming, got {ack.result}"
    hb = vehicle.autopilot_heartbeat(vehicle_s=3.0)
    assert hb.custom_mode == 4, f"want GUIDED (4), got {hb.custom_mode}"
    assert hb.base_mode & 128 and hb.base_mode & 8, f"armed + guided flags, got {hb.base_mode}"
    assert hb.system_status == 4, f"want ACTIVE (4), got {hb.system_status}"
    ack = vehicle.command(MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert ack.result == 0
    hb = vehicle.autopilot_heartbeat(vehicle_s=3.0)
    assert not hb.base_mode & 128, f"want disarmed, got base_mode {hb.base_mode}"
    # back to MANUAL as at boot: the module's other tests share this vehicle, in any order
    assert vehicle.command(MAV_CMD_DO_SET_MODE, 1, 19).result == 0
    hb = vehicle.autopilot_heartbeat(vehicle_s=3.0)
    assert hb.custom_mode == 19 and hb.system_status == 3, (hb.custom_mode, hb.system_status)


def test_set_message_interval_changes_the_rate_in_vehicle_time(vehicle: Client) -> None:
    ack = vehicle.command(MAV_CMD_SET_MESSAGE_INTERVAL, ATTITUDE, 500_000)  # 2 Hz
    assert ack.result == 0, f"want ACCEPTED, got {ack.result}"
    vehicle.run_for(1.0)  # let the new schedule settle
    msgs = vehicle.run_for(10.0)
    times = [m.time_boot_ms for m in msgs if m.get_type() == "ATTITUDE"]
    span_s = (times[-1] - times[0]) / 1000.0
    rate = (len(times) - 1) / span_s
    assert rate == pytest.approx(2.0, rel=0.1), f"want 2 Hz of vehicle time, got {rate:.2f} Hz"
    ack = vehicle.command(MAV_CMD_SET_MESSAGE_INTERVAL, ATTITUDE, 50_000)  # 20 Hz
    assert ack.result == 0
    vehicle.run_for(0.5)
    msgs = vehicle.run_for(5.0)
    times = [m.time_boot_ms for m in msgs if m.get_type() == "ATTITUDE"]
    rate = (len(times) - 1) / ((times[-1] - times[0]) / 1000.0)
    assert rate == pytest.approx(20.0, rel=0.1), f"want 20 Hz, got {rate:.2f} Hz"


def test_guided_is_refused_without_a_position_estimate(tmp_path: Path) -> None:
    text = scenario_text(sim="ekf_origin_delay_s = 10000.0")
    with emulator(tmp_path, text) as (_proc, ports), client(ports[0]) as c:
        ack = c.command(MAV_CMD_DO_SET_MODE, 1, 4)
        assert ack.result == 4, f"want FAILED (4) for GUIDED without position, got {ack.result}"
        msgs = c.run_for(3.0)
        modes = {m.custom_mode for m in msgs if m.get_type() == "HEARTBEAT"
                 and m.get_srcComponent() == 1}
        assert modes == {19}, f"want the mode unchanged (MANUAL), got {modes}"
        kinds = {m.get_type() for m in msgs}
        assert "LOCAL_POSITION_NED" not in kinds, "no local position before the EKF origin"
        assert "ATTITUDE" in kinds


def test_request_message_sends_it_once_and_refuses_unknown_ids(vehicle: Client) -> None:
    assert vehicle.command(MAV_CMD_SET_MESSAGE_INTERVAL, 2, -1).result == 0  # SYSTEM_TIME off
    vehicle.run_for(1.0)
    ack = vehicle.command(512, 2)  # MAV_CMD_REQUEST_MESSAGE, SYSTEM_TIME
    assert ack.result == 0, f"want ACCEPTED, got {ack.result}"
    got = [m for m in vehicle.run_for(3.0) if m.get_type() == "SYSTEM_TIME"]
    assert len(got) == 1, f"want SYSTEM_TIME exactly once, got {len(got)}"
    assert vehicle.command(MAV_CMD_SET_MESSAGE_INTERVAL, 2, 0).result == 0  # default again
    ack = vehicle.command(512, 9999)
    assert ack.result == 4, f"want FAILED (4) for an unknown message id, got {ack.result}"


def test_set_mode_message_is_acked_with_its_message_id(vehicle: Client) -> None:
    vehicle.drain()
    vehicle.mav.set_mode_send(1, 1, 2)  # SET_MODE: ALT_HOLD
    ack = vehicle.wait("COMMAND_ACK for SET_MODE (11)",
                       lambda m: m.get_type() == "COMMAND_ACK" and m.command == 11,
                       vehicle_s=3.0)
    assert ack.result == 0
    hb = vehicle.autopilot_heartbeat(lambda m: m.custom_mode == 2, want="ALT_HOLD",
                                     vehicle_s=3.0)
    assert not hb.base_mode & 8, "ALT_HOLD is not a guided mode"
