"""The companion Link over real UDP on 127.0.0.1 against an in-test fake autopilot."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from companion.connection import connect
from companion.errors import LinkError
from companion.link import VehicleIdentified
from companion.setpoint import Setpoint
from companion.telemetry import Attitude, AutopilotHeartbeat, LocalPosition, VehicleState
from tests.companion.conftest import of_type, pump


def _identify(link, fake) -> None:
    fake.heartbeat()
    pump(link, lambda ev: bool(of_type(ev, VehicleIdentified)), what="VehicleIdentified")


def test_learns_identity_only_from_the_autopilot_heartbeat(make_link, make_autopilot):
    link = make_link()
    camera = make_autopilot(link, system_id=7, component_id=100)
    invalid = make_autopilot(link, system_id=7, component_id=1)
    autopilot = make_autopilot(link, system_id=7, component_id=1)

    camera.heartbeat()  # same system, another component
    invalid.heartbeat(autopilot=8)  # MAV_AUTOPILOT_INVALID
    invalid.heartbeat(vehicle_type=6)  # a GCS
    pump(link, lambda _ev: link.stats().ignored_frames >= 3, what="3 ignored heartbeats")
    assert not link.identified
    assert link.system_id is None

    autopilot.heartbeat()
    events = pump(link, lambda ev: bool(of_type(ev, AutopilotHeartbeat)), what="heartbeat")
    assert of_type(events, VehicleIdentified) == [VehicleIdentified(7, 1, 12, 3)]
    assert link.system_id == 7
    heartbeat = of_type(events, AutopilotHeartbeat)[0]
    assert (heartbeat.mode_name, heartbeat.armed, heartbeat.vehicle_type) == ("MANUAL", False, 12)

    # The companion now speaks as component 191 of system 7.
    link.send_setpoint(Setpoint.hold((0.0, 0.0, 5.0), 0.0, 1.0))
    frames = [m for m in autopilot.drain(timeout_s=0.5)
              if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    assert [(m.get_srcSystem(), m.get_srcComponent(), m.target_system) for m in frames] == [
        (7, 191, 7)
    ]


def test_heartbeat_runs_at_1hz_of_vehicle_time(make_link, make_autopilot, clock):
    frames_out: list[bytes] = []
    link = make_link(monotonic_ns=clock, on_frame_out=lambda b, _t: frames_out.append(b))
    fake = make_autopilot(link)
    _identify(link, fake)
    # 10 s of vehicle time in 100 ms steps, far faster than real time; wall clock frozen.
    for step in range(1, 101):
        fake.system_time(step * 100)
        pump(link, lambda _ev, t=step * 0.1: link.vehicle_time_s == pytest.approx(t),
             what=f"vehicle time {step * 0.1:.1f}")
    got = [m for m in fake.drain(timeout_s=0.5) if m.get_type() == "HEARTBEAT"]
    # One heartbeat on the wall clock before vehicle time flowed, then t = 0.1, 1.1, ... 9.1.
    assert len(got) == 11, f"want 11 heartbeats, got {len(got)}"
    assert {(m.type, m.autopilot, m.get_srcSystem(), m.get_srcComponent()) for m in got} == {
        (18, 8, 1, 191)
    }
    # The frame hook saw exactly the bytes on the wire.
    assert [bytes(m.get_msgbuf()) for m in got] == [
        f for f in frames_out if f[7] == 0 and f[8] == 0 and f[9] == 0  # msgid 0 (HEARTBEAT)
    ]
    assert link.stats().heartbeats_sent == 11


def test_heartbeat_falls_back_to_wall_clock_without_vehicle_time(make_link, make_autopilot,
                                                                 clock):
    link = make_link(monotonic_ns=clock)
    fake = make_autopilot(link)
    _identify(link, fake)
    for _ in range(4):
        clock.advance(1.0)
        link.poll()
    assert link.stats().heartbeats_sent == 5


def test_decodes_telemetry_into_vehicle_state_and_records_frames_in(make_link, make_autopilot):
    frames_in: list[bytes] = []
    link = make_link(on_frame_in=lambda b, _t: frames_in.append(b))
    fake = make_autopilot(link)
    _identify(link, fake)
    fake.attitude(1000, yaw=0.25)
    fake.local_position(1010, x=4.0)
    events = pump(link, lambda ev: bool(of_type(ev, VehicleState)), what="VehicleState")
    state = of_type(events, VehicleState)[-1]
    assert state.position_ned_m == pytest.approx((4.0, 2.0, 3.0))
    assert state.yaw_rad == pytest.approx(0.25)
    assert (state.t_boot_s, state.mode_name, state.armed) == (pytest.approx(1.01), "MANUAL", False)
    assert frames_in == fake.sent


def test_drops_and_counts_nan_and_backwards_telemetry(make_link, make_autopilot):
    link = make_link()
    fake = make_autopilot(link)
    _identify(link, fake)
    fake.attitude(2000, yaw=float("nan"))
    fake.local_position(2000)
    fake.local_position(1500)  # backwards by 0.5 s
    fake.attitude(2100)
    events = pump(link, lambda ev: bool(of_type(ev, Attitude)), what="the good attitude")
    assert [e.t_boot_s for e in of_type(events, Attitude)] == [pytest.approx(2.1)]
    assert [e.t_boot_s for e in of_type(events, LocalPosition)] == [pytest.approx(2.0)]
    stats = link.stats()
    assert (stats.decoder.dropped_non_finite, stats.decoder.dropped_time_backwards) == (1, 1)
    assert stats.dropped_telemetry == 2


def test_garbage_datagrams_are_counted_and_telemetry_still_decodes(make_link, make_autopilot):
    link = make_link()
    fake = make_autopilot(link)
    _identify(link, fake)
    rng = np.random.default_rng(20240611)
    address = link.local_address
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as garbage:
        for _batch in range(20):
            for _ in range(100):
                data = bytearray(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8))
                if rng.random() < 0.3:
                    data[0] = 0xFD  # looks like a MAVLink 2 start
                garbage.sendto(bytes(data), address)
                sent += 1
            pump(link, lambda _ev, n=sent: (
                link.stats().bad_data + link.stats().unknown_messages >= n),
                what=f"{sent} garbage datagrams counted")
    fake.attitude(5000)
    events = pump(link, lambda ev: bool(of_type(ev, Attitude)), what="attitude after garbage")
    assert of_type(events, Attitude)[0].t_boot_s == pytest.approx(5.0)
    assert link.stats().bad_data >= 1900


def test_requests_message_intervals_and_rerequests_when_a_rate_falls(make_link, make_autopilot,
                                                                    clock):
    link = make_link(monotonic_ns=clock)
    fake = make_autopilot(link)
    _identify(link, fake)
    link.poll()
    first = [m for m in fake.drain(timeout_s=0.5) if m.get_type() == "COMMAND_LONG"]
    # not LANDING_TARGET (149): ArduPilot has no schedule for it and said so at each request
    assert sorted((int(m.param1), int(m.param2)) for m in first if m.command == 511) == [
        (2, 500000), (30, 50000), (32, 50000)
    ]

    def run(start_ms: int, seconds: float, with_attitude: bool) -> list[int]:
        for k in range(int(seconds * 20)):
            t = start_ms + 50 * k
            fake.system_time(t)
            fake.local_position(t)
            if with_attitude:
                fake.attitude(t)
            pump(link, lambda _ev, t=t: link.vehicle_time_s == pytest.approx(t / 1000),
                 what=f"vehicle time {t} ms")
        return [int(m.param1) for m in fake.drain(timeout_s=0.2)
                if m.get_type() == "COMMAND_LONG" and m.command == 511]

    assert run(1000, 8.0, with_attitude=True) == []
    # ATTITUDE falls below half its rate 1.5 s after it stops: one re-request (the next
    # would come 5 s of vehicle time later).
    assert run(9000, 4.0, with_attitude=False) == [30]


def test_connect_rejects_bad_urls_with_one_line_errors():
    for url in ["", "udpout:127.0.0.1:notaport", "udpin:no.such.host.invalid:1",
                "/dev/no-such-serial-device"]:
        with pytest.raises(LinkError) as info:
            connect(url)
        assert "\n" not in str(info.value)
    with pytest.raises(LinkError, match="255"):
        connect("udpin:127.0.0.1:0", system_id=255)


def test_a_truncated_frame_does_not_swallow_the_next_datagram(make_link, make_autopilot):
    link = make_link()
    fake = make_autopilot(link)
    _identify(link, fake)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as garbage:
        # A MAVLink 2 start claiming a 255-byte payload, then nothing: a stream parser would
        # take the next datagrams as the rest of this frame.
        garbage.sendto(bytes([0xFD, 0xFF, 0, 0, 0, 1, 1, 30]), link.local_address)
    pump(link, lambda _ev: link.stats().bad_data >= 1, what="the truncated frame counted")
    fake.attitude(3000)
    events = pump(link, lambda ev: bool(of_type(ev, Attitude)), what="the next attitude")
    assert of_type(events, Attitude)[0].t_boot_s == pytest.approx(3.0)


def test_a_serial_device_takes_its_baud_rate_after_a_comma(monkeypatch) -> None:
    from companion import connection  # noqa: PLC0415

    seen = {}

    def fake(device, baud, **_kw):
        seen.update(device=device, baud=baud)
        raise OSError("no such device")

    monkeypatch.setattr(connection.mavutil, "mavlink_connection", fake)
    with pytest.raises(LinkError, match="no such device"):
        connection.open_connection("/dev/ttyACM0,57600", source_system=1, source_component=191)
    assert seen == {"device": "/dev/ttyACM0", "baud": 57600}
    with pytest.raises(LinkError):
        connection.open_connection("/dev/ttyACM0", source_system=1, source_component=191)
    assert seen == {"device": "/dev/ttyACM0", "baud": 115200}
