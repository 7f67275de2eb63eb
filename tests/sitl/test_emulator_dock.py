"""End to end: the judge's verdict arrives as STATUSTEXT and as the result file; signing
keeps unsigned commands and setpoints out; the beacon reports the dock."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import pytest

from tests.sitl.emulator_harness import Client, client, emulator, scenario_text

pytestmark = pytest.mark.sitl

POS_VEL_YAW = 2496


def stream_along_north(c: Client, start_n: float, speed: float, depth: float):
    t0 = c.vehicle_s
    state = {"next": t0}

    def each() -> None:
        if c.vehicle_s >= state["next"]:
            state["next"] = c.vehicle_s + 0.1
            n = start_n + speed * (c.vehicle_s - t0 + 1.0)  # lead the vehicle by 1 s
            c.mav.set_position_target_local_ned_send(int(c.vehicle_s * 1000), 1, 1, 1,
                                                     POS_VEL_YAW, n, 0.0, depth, speed, 0.0,
                                                     0.0, 0, 0, 0, 0.0, 0)
    return each


def wait_exit(proc: subprocess.Popen[bytes], wall_s: float = 10.0) -> int:
    return proc.wait(timeout=wall_s)


def test_docks_straight_down_the_axis_and_reports_it(tmp_path: Path) -> None:
    result = tmp_path / "result.json"
    text = scenario_text(start=(170.0, 0.0, 10.0), speed=0.0, dock=(200.0, 0.0, 10.0),
                         sim="[sim.beacon]\nrate_hz = 2.0")
    with emulator(tmp_path, text, "--exit-on-dock", "--result", str(result),
                  "--max-time", "120") as (proc, ports), client(ports[0]) as c:
        assert c.command(176, 1, 4).result == 0
        assert c.command(400, 1).result == 0
        here = c.wait("LOCAL_POSITION_NED", lambda m: m.get_type() == "LOCAL_POSITION_NED")
        each = stream_along_north(c, here.x, 1.0, 10.0)
        beacon = c.wait("LANDING_TARGET", lambda m: m.get_type() == "LANDING_TARGET",
                        vehicle_s=3.0, each=each)
        assert beacon.position_valid == 1 and beacon.frame == 1
        assert (beacon.x, beacon.y, beacon.z) == pytest.approx((200.0, 0.0, 10.0))
        text_msg = c.wait("STATUSTEXT with the dock outcome",
                          lambda m: m.get_type() == "STATUSTEXT" and "Dock:" in m.text,
                          vehicle_s=60.0, each=each)
        assert "docked" in text_msg.text, text_msg.text
        assert wait_exit(proc) == 0
    data = json.loads(result.read_text())
    assert data["outcome"] == "docked", data
    assert data["mouth_offset_m"] < 0.6 - 0.095
    assert data["approach_angle_deg"] < 20.0
    assert data["speed_mps"] == pytest.approx(1.0, abs=0.3)
    assert data["setpoints_accepted"] > 50


def test_signing_rejects_and_counts_unsigned_commands_and_setpoints(tmp_path: Path) -> None:
    key_file = tmp_path / "key.txt"
    key_file.write_text("loop test passphrase\n")
    result = tmp_path / "result.json"
    import hashlib  # noqa: PLC0415

    key = hashlib.sha256(b"loop test passphrase").digest()
    text = scenario_text(sim=f'signing_key_file = "{key_file}"')
    with emulator(tmp_path, text, "--max-time", "60", "--result", str(result),
                  links=2) as (proc, ports), client(ports[0], signing_key=key) as signed:
        assert signed.command(176, 1, 4).result == 0
        assert signed.command(400, 1).result == 0
        with client(ports[1]) as unsigned:
            unsigned.mav.command_long_send(1, 1, 176, 0, 1, 2, 0, 0, 0, 0, 0)  # ALT_HOLD
            for _ in range(20):
                unsigned.mav.set_position_target_local_ned_send(
                    0, 1, 1, 1, POS_VEL_YAW, 30.0, 0.0, 10.0, 1.0, 0, 0, 0, 0, 0, 0.0, 0)
            got = unsigned.run_for(5.0)
            assert not [m for m in got if m.get_type() == "COMMAND_ACK"], "no ACK unsigned"
        msgs = signed.run_for(5.0)
        hbs = [m for m in msgs if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1]
        assert hbs and all(m.custom_mode == 4 for m in hbs), "unsigned mode change ignored"
        pos = [m for m in msgs if m.get_type() == "LOCAL_POSITION_NED"][-1]
        assert math.dist((pos.x, pos.y, pos.z), (0.0, 0.0, 10.0)) < 1.0, "setpoints ignored"
        assert wait_exit(proc, 15.0) == 0
    data = json.loads(result.read_text())
    assert data["links"][0]["signed"] and data["links"][1]["signed"]
    assert data["links"][1]["rejected_guarded"] >= 21, data["links"][1]
    assert data["setpoints_accepted"] == 0
