"""Links over loopback UDP: signing rejects and counts, faults drop and delay; the stream
schedule, the clock's pacing and the [sim] table's validation."""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from companion.errors import ConfigError
from sitl_sim.autopilot_messages import MavResult
from sitl_sim.clock import SimClock
from sitl_sim.faults import Faults
from sitl_sim.links import Link, check_url, load_signing_key
from sitl_sim.sim_config import FaultConfig, parse_sim_config
from sitl_sim.telemetry_out import MSG_ATTITUDE, MSG_HEARTBEAT, StreamSchedule
from tests.sitl.emulator_harness import free_udp_port

KEY = bytes(range(32))


@contextmanager
def pair(faults: FaultConfig | None = None, key: bytes | None = None,
         client_key: bytes | None = None) -> Iterator[tuple[Link, object]]:
    port = free_udp_port()
    link = Link(f"udpin:127.0.0.1:{port}", system_id=1, component_id=1,
                faults=Faults(faults or FaultConfig(), np.random.default_rng(0)), signing_key=key)
    peer = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=250,
                                      source_component=190)
    if client_key is not None:
        peer.setup_signing(client_key, sign_outgoing=True)
    try:
        yield link, peer
    finally:
        peer.close()
        link.close()


def poll_until(link: Link, now_s: float, count: int, wall_s: float = 2.0) -> list:
    got: list = []
    deadline = time.monotonic() + wall_s
    while len(got) < count and time.monotonic() < deadline:
        got += link.poll(now_s)
        time.sleep(0.005)
    return got


def send_commands(peer: object, n: int) -> None:
    for _ in range(n):
        peer.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # type: ignore[attr-defined]


def test_unsigned_link_passes_commands_both_ways() -> None:
    with pair() as (link, peer):
        send_commands(peer, 3)
        got = poll_until(link, 0.0, 3)
        assert [m.get_type() for m in got] == ["COMMAND_LONG"] * 3
        link.send(link.mav.command_ack_encode(400, 0), 0.0)
        ack = peer.recv_match(type="COMMAND_ACK", blocking=True, timeout=2.0)  # type: ignore[attr-defined]
        assert ack is not None and ack.command == 400


def test_signed_link_rejects_and_counts_unsigned_commands() -> None:
    with pair(key=KEY) as (link, peer):
        send_commands(peer, 4)
        got = poll_until(link, 0.0, 1, wall_s=0.5)
        assert got == []
        assert link.counters.rejected_unsigned == 4
        assert link.counters.rejected_guarded == 4


def test_signed_link_rejects_a_wrong_key_and_accepts_the_right_one() -> None:
    with pair(key=KEY, client_key=bytes(32)) as (link, peer):
        send_commands(peer, 2)
        assert poll_until(link, 0.0, 1, wall_s=0.5) == []
        assert link.counters.rejected_guarded == 2
    with pair(key=KEY, client_key=KEY) as (link, peer):
        send_commands(peer, 2)
        assert len(poll_until(link, 0.0, 2)) == 2
        assert link.counters.rejected_unsigned == 0
        link.send(link.mav.command_ack_encode(400, 0), 0.0)
        ack = peer.recv_match(type="COMMAND_ACK", blocking=True, timeout=2.0)  # type: ignore[attr-defined]
        assert ack is not None and ack.get_signed()


def test_loss_in_drops_everything_at_probability_one() -> None:
    with pair(FaultConfig(loss_in=1.0)) as (link, peer):
        send_commands(peer, 5)
        assert poll_until(link, 0.0, 1, wall_s=0.5) == []
        assert link.faults.counters.dropped_in == 5


def test_latency_delays_received_frames_in_vehicle_time() -> None:
    with pair(FaultConfig(latency_s=1.0)) as (link, peer):
        send_commands(peer, 1)
        assert poll_until(link, 0.0, 1, wall_s=0.5) == []
        assert len(link.poll(0.99)) == 0
        assert len(link.poll(1.0)) == 1


def test_blackout_window_drops_what_is_sent() -> None:
    faults = Faults(FaultConfig(blackout_start_s=10.0, blackout_duration_s=5.0),
                    np.random.default_rng(0))
    assert [faults.drop_out(t) for t in (9.9, 10.0, 14.9, 15.0)] == [False, True, True, False]
    assert faults.counters.blacked_out == 2


def test_schedule_rates_and_set_message_interval() -> None:
    s = StreamSchedule()
    dt = 0.01
    counts: dict[int, int] = {}
    for k in range(1000):  # 10 s
        for mid in s.due(k * dt):
            counts[mid] = counts.get(mid, 0) + 1
    assert counts[MSG_HEARTBEAT] == 10 and counts[MSG_ATTITUDE] == 100
    assert s.set_interval_us(MSG_ATTITUDE, 250_000, 10.0) == MavResult.ACCEPTED
    n = sum(MSG_ATTITUDE in list(s.due(10.0 + k * dt)) for k in range(1000))
    assert n == 40
    assert s.set_interval_us(MSG_ATTITUDE, -1, 20.0) == MavResult.ACCEPTED
    assert s.interval_s(MSG_ATTITUDE) is None
    assert s.set_interval_us(MSG_ATTITUDE, 0, 20.0) == MavResult.ACCEPTED
    assert s.interval_s(MSG_ATTITUDE) == pytest.approx(0.1)
    assert s.set_interval_us(999, 1e5, 20.0) == MavResult.FAILED
    s.request_data_stream(10, 4, True, 20.0)  # EXTRA1 (attitude) at 4 Hz
    assert s.interval_s(MSG_ATTITUDE) == pytest.approx(0.25)


def test_clock_paces_on_an_absolute_schedule_and_rebases_when_far_behind() -> None:
    wall = [0.0]
    clock = SimClock(0.01, 20.0, max_lag_s=0.5, wall=lambda: wall[0])
    assert clock.steps_due(1000) == 0
    wall[0] = 0.1  # 0.1 s wall = 2 s sim = 200 steps
    n = clock.steps_due(1000)
    assert n == 200
    for _ in range(n):
        clock.advance()
    assert clock.now_s == pytest.approx(2.0)
    assert clock.steps_due(1000) == 0
    assert clock.wall_until_next_s() == pytest.approx(0.0005)
    wall[0] = 5.0  # far behind: rebase, no burst
    assert clock.steps_due(1000) == 1 and clock.lag_events == 1
    wall[0] = 5.3
    clock.start()  # pace from here: the 0.3 s before it is no backlog
    assert clock.steps_due(1000) == 0 and clock.lag_events == 1
    wall[0] = 5.4
    assert clock.steps_due(1000) == 200
    assert SimClock(0.01, None).steps_due(50) == 50


def test_urls_and_signing_key(tmp_path: Path) -> None:
    assert check_url("udpin:127.0.0.1:14550")
    for bad in ("127.0.0.1:14550", "udpin:127.0.0.1", "serial:/dev/x:1", "udpout:h:99999"):
        with pytest.raises(ValueError, match="--mavlink"):
            check_url(bad)
    key_file = tmp_path / "key.txt"
    key_file.write_text("  secret phrase\n")
    import hashlib  # noqa: PLC0415

    assert load_signing_key(str(key_file)) == hashlib.sha256(b"secret phrase").digest()
    with pytest.raises(ConfigError, match="signing_key_file"):
        load_signing_key(str(tmp_path / "missing"))


def test_sim_table_defaults_and_errors_name_the_key() -> None:
    cfg = parse_sim_config("s.toml", {})
    assert cfg.ardusub_version == "4.7" and not cfg.accel_with_posvel
    assert cfg.failsafe_gcs == "disarm" and cfg.failsafe_gcs_timeout_s == 5.0
    cfg = parse_sim_config("s.toml", {"ardusub_version": "4.8", "faults": {"loss_in": 0.1}})
    assert cfg.accel_with_posvel and cfg.faults.loss_in == 0.1
    for table, key in (({"bogus": 1}, "[sim].bogus"),
                       ({"faults": {"loss_in": 1.5}}, "[sim.faults].loss_in"),
                       ({"beacon": {"x": 1}}, "[sim.beacon].x"),
                       ({"ardusub_version": "4.6"}, "[sim].ardusub_version"),
                       ({"failsafe_gcs": "explode"}, "[sim].failsafe_gcs"),
                       ({"dock_truth": {"offset_m": [1, 2]}}, "[sim.dock_truth].offset_m")):
        with pytest.raises(ConfigError) as info:
            parse_sim_config("s.toml", table)
        assert str(info.value).startswith(f"s.toml: {key}: "), str(info.value)
