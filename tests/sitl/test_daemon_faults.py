"""The daemon docks despite faults: packet loss, a telemetry blackout (and ends at its max
time when the telemetry never comes back), the operator taking over, a dock that is not
where the config says (also one seen only at the mouth, which takes a retry), junk
datagrams, MAVProxy in between, and with signing on at both ends."""

from __future__ import annotations

import math
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from companion.config import load_scenario
from tests.sitl.daemon_harness import docking_scenario, loop, read_topics, stop
from tests.sitl.emulator_harness import Client, free_udp_port

pytestmark = pytest.mark.sitl

MAVPROXY = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")
HULL_RADIUS = 0.095

LONG = docking_scenario(75.0)  # about 50 s of vehicle time from start to mouth


def with_sections(companion: str = "", sim: str = "") -> str:
    return LONG + f"\n[companion]\n{companion}\n[sim]\n{sim}\n"


def assert_docked(result: dict[str, Any], out: str) -> None:
    assert result["outcome"] == "docked", (result, out)
    assert result["mouth_offset_m"] < 0.6 - HULL_RADIUS, result
    assert result["approach_angle_deg"] < 20.0, result


def docked_at_5x(tmp_path: Path, text: str) -> Path:
    """Fly ``text`` with the emulator at 5x; assert the daemon ended 0 and the vehicle
    docked; the session log."""
    with loop(tmp_path, text) as lp:
        lp.start_emulator(speedup=5.0)
        result = lp.wait_result(90.0)
        assert lp.wait_daemon(20.0) == 0, lp.output()
    assert_docked(result, lp.output())
    return lp.session_log()


def states(log: Path) -> list[tuple[int, dict[str, Any]]]:
    return read_topics(log, "/guidance/state")["/guidance/state"]


def test_docks_with_5_percent_packet_loss_each_way(tmp_path: Path) -> None:
    text = with_sections(sim="[sim.faults]\nloss_in = 0.05\nloss_out = 0.05")
    with loop(tmp_path, text) as lp:
        # at 20x a 2 s link timeout is 100 ms of wall time and a setpoint slot 5 ms: a busy
        # 2-core machine stalls a process that long, which reads as link loss
        lp.start_emulator(speedup=10.0)
        result = lp.wait_result(90.0)
        assert lp.wait_daemon(20.0) == 0, lp.output()
    assert_docked(result, lp.output())
    # the loss happened at its rate each way: within 4 binomial sigmas of 5 % of the frames
    faults = result["faults"]
    for way in ("in", "out"):
        n, lost = faults[f"drawn_{way}"], faults[f"dropped_{way}"]
        assert n > 300, faults
        assert abs(lost / n - 0.05) < 4.0 * math.sqrt(0.05 * 0.95 / n), faults


@pytest.mark.parametrize(("fault", "lost_why"), [
    ("blackout_start_s = 15.0\nblackout_duration_s = 3.0", "no telemetry for"),
    # LOCAL_POSITION_NED stops, ATTITUDE goes on: each attitude made a fresh-looking
    # snapshot with the last position in it, and the stream went on against it
    ("position_loss_start_s = 15.0\nposition_loss_duration_s = 3.0",
     "no position for"),
], ids=["blackout", "position-lost"])
def test_telemetry_blackout_stops_the_stream_then_replans_and_docks(
        tmp_path: Path, fault: str, lost_why: str) -> None:
    # one link loss is asserted: at 20x the 1 s timeout is 50 ms of wall time, a stall
    # a busy machine can give a process and a second, spurious loss; at 5x it is 200 ms
    log = docked_at_5x(tmp_path, with_sections(companion="link_timeout_s = 1.0",
                                               sim=f"[sim.faults]\n{fault}"))
    st = [m for _lt, m in states(log)]
    lost = [m for m in st if m["state"] == "link_lost"]
    assert len(lost) == 1, st
    assert lost[0]["reason"].startswith(lost_why), lost[0]
    # a blackout of the link is counted as one; the position's alone is not
    blackouts = read_topics(log, "/link/stats")["/link/stats"][-1][1]["blackouts"]
    assert blackouts == (1 if lost_why == "no telemetry for" else 0), blackouts
    i = st.index(lost[0])
    back = st[i + 1]
    assert back["state"] in ("tracking", "planning") and "telemetry back" in back["reason"], st
    t_lost = lost[0]["t_boot_s"]
    assert 15.0 < t_lost < 15.0 + 1.0 + 0.5, f"want link loss noticed ~1 s in, got {t_lost}"
    sps = [m["t_boot_s"] for _lt, m in read_topics(log, "/setpoint")["/setpoint"]]
    during = [t for t in sps if t_lost + 0.1 < t < back["t_boot_s"]]
    assert not during, f"want no setpoint while the link is lost, got {during[:5]}"


def test_a_position_lost_on_the_terminal_run_is_flown_in_on_the_plan(tmp_path: Path) -> None:
    # back 4.4 m from the mouth, the daemon planned from there: the planner refused a
    # start so near, and the daemon failed (exit 3) where the emulator judged it docked;
    # a little farther out, the coast line streamed meanwhile ran into the rim
    fault = "position_loss_start_s = 34.0\nposition_loss_duration_s = 3.0"
    log = docked_at_5x(tmp_path, with_sections(sim=f"[sim.faults]\n{fault}"))
    st = [m for _lt, m in states(log)]
    lost = [i for i, m in enumerate(st) if m["state"] == "link_lost"]
    assert len(lost) == 1 and st[lost[0] - 1]["state"] == "terminal", st
    back = st[lost[0] + 1]
    assert back["state"] == "tracking" and "m from the mouth, on the last plan" in (
        back["reason"]), back
    triggers = [m["trigger"] for _lt, m in read_topics(log, "/plan")["/plan"]]
    assert "link return" not in triggers, triggers


def test_a_link_lost_for_good_ends_the_run_at_the_max_time(tmp_path: Path) -> None:
    # the telemetry stops at 15 s and never comes back: the run's time goes on at the
    # vehicle clock's last rate (5 vehicle s per wall s), so --max-time 25 ends the daemon;
    # before, the vehicle time stood still 0.5 s past the link timeout and it waited on
    text = with_sections(companion="link_timeout_s = 1.0",
                         sim="[sim.faults]\nblackout_start_s = 15.0\nblackout_duration_s = 1000.0")
    with loop(tmp_path, text, "--max-time", "25") as lp:
        lp.start_emulator(speedup=5.0)
        code = lp.wait_daemon(60.0)
    assert code == 4, lp.output()
    st = [m for _lt, m in states(lp.session_log())]
    assert [m["state"] for m in st[-2:]] == ["link_lost", "failed"], st
    # said on which clock: the event is stamped at the last telemetry, 15 s, not at 25 s
    said = re.fullmatch(r"max time 25 s of vehicle time reached \(on the vehicle clock "
                        r"estimated since the last telemetry, at (\d+\.\d) s\): holding",
                        st[-1]["reason"])
    assert said and 14.0 <= float(said.group(1)) <= 15.1, st[-1]


def test_operator_leaving_guided_for_5_s_pauses_the_stream(tmp_path: Path) -> None:
    op_port = free_udp_port()
    with loop(tmp_path, with_sections()) as lp:
        lp.start_emulator("--mavlink", f"udpin:127.0.0.1:{op_port}")
        op = Client(f"udpout:127.0.0.1:{op_port}")
        try:
            op.autopilot_heartbeat(lambda m: m.custom_mode == 4 and m.base_mode & 128,
                                   want="GUIDED and armed", vehicle_s=30.0, wall_s=30.0)
            op.run_for(8.0)
            assert op.command(176, 1, 2).result == 0  # ALT_HOLD
            op.run_for(5.0)
            assert op.command(176, 1, 4).result == 0  # GUIDED again
        finally:
            op.close()
        result = lp.wait_result(90.0)
        assert lp.wait_daemon(20.0) == 0, lp.output()
    assert_docked(result, lp.output())
    log = lp.session_log()
    t = read_topics(log, "/vehicle/state", "/setpoint")
    modes = [(lt, m["mode"]) for lt, m in t["/vehicle/state"]]
    out_at = next(lt for lt, mode in modes if mode == "ALT_HOLD")
    back_at = next(lt for lt, mode in modes if lt > out_at and mode == "GUIDED")
    sent = [lt for lt, _m in t["/setpoint"] if out_at <= lt < back_at]
    assert not sent, f"want no setpoint while out of GUIDED, got {len(sent)}"
    reasons = [m["reason"] for _lt, m in states(log)]
    assert any("operator took over (mode ALT_HOLD)" in r for r in reasons), reasons
    assert any(r.startswith("GUIDED and armed again") for r in reasons), reasons


def test_dock_3_m_off_revealed_by_landing_target_replans_and_docks(tmp_path: Path) -> None:
    text = with_sections(sim="[sim.dock_truth]\noffset_m = [0.0, 3.0, 0.0]")
    with loop(tmp_path, text) as lp:
        lp.start_emulator(speedup=10.0)  # the replan must land before the terminal run
        result = lp.wait_result(90.0)
        assert lp.wait_daemon(20.0) == 0, lp.output()
    assert_docked(result, lp.output())
    assert result["true_dock_position_ned_m"] == pytest.approx([75.0, 11.0, 10.0])
    log = lp.session_log()
    t = read_topics(log, "/plan", "/dock/estimate")
    est = np.asarray(t["/dock/estimate"][-1][1]["position_ned_m"])
    assert np.allclose(est, [75.0, 11.0, 10.0], atol=0.2), est
    moved = [m for _lt, m in t["/plan"] if m["trigger"].startswith("dock moved")]
    assert moved, [m["trigger"] for _lt, m in t["/plan"]]
    end = np.asarray(moved[-1]["trajectory"]["position_ned_m"][-1])
    assert np.allclose(end, [75.0, 11.0, 10.0], atol=0.01), f"want the true dock, got {end}"
    events = [m["message"] for _lt, m in read_topics(log, "/log")["/log"]]
    assert any(e.startswith("replanned (dock moved") for e in events), events
    # Foxglove draws the dock the last plan went to beside the configured one (ENU); the
    # preflight plan's scene, logged once the vehicle took it up, has the configured one only
    scenes = [[e["id"] for e in m["entities"]] for _lt, m in read_topics(log, "/scene")[
        "/scene"]]
    assert scenes[1] == ["dock", "no_fly_0", "planned_path"], scenes
    scene = {e["id"]: e for e in read_topics(log, "/scene")["/scene"][-1][1]["entities"]}
    assert {"dock", "dock_estimate", "planned_path"} <= set(scene), sorted(scene)
    drawn, told = (scene[k]["cylinders"][0]["pose"]["position"] for k in ("dock_estimate",
                                                                            "dock"))
    assert drawn["x"] - told["x"] == pytest.approx(3.0, abs=0.2), (drawn, told)


HOLD_TYPE_MASK = 2552  # position and yaw only (Setpoint.hold)


def test_unknown_strong_cross_current_aborts_retries_then_gives_up_holding(
        tmp_path: Path) -> None:
    # 12 s in, the current steps to 1.5 m/s across the dock axis, which the companion was
    # not told about. Any ground track down the axis then needs the hull yawed at least
    # asin(1.5 / 2.0) = 49 deg into the current, past the funnel wall's 20 deg: no entry
    # can dock, so whatever the order of events the run must end in the fail-safe.
    # The retry's plan is searched for 2-4 s of wall time before it is found infeasible or
    # not: a plan timeout of 300 vehicle s gives it 30 s at 10x (60 s, 6 s at 10x, ran out
    # on a busy machine and the run ended on the timeout instead)
    text = with_sections(companion="abort_error_m = 4.0\nmax_retries = 1\n"
                                   "plan_timeout_s = 300.0",
                         sim="[sim.current]\nchange_time_s = 12.0\nchange_speed = 1.5\n"
                             "change_direction_deg = 90.0")
    with loop(tmp_path, text) as lp:
        lp.start_emulator(speedup=10.0)
        code = lp.wait_daemon(120.0)
    assert code == 4, lp.output()  # gave up after the retries
    log = lp.session_log()
    st = [m for _lt, m in states(log)]
    names = [m["state"] for m in st]
    first = names.index("abort")
    assert "back off to the stand-off point" in st[first]["reason"], st
    retry = next(m for m in st[first:] if "retry 1 of 1" in m["reason"])
    assert retry["state"] in ("planning", "tracking"), st
    assert st[-1]["state"] == "failed", st
    # the retry either flies and is lost again (the retries are spent) or finds no
    # feasible plan at all: where the vehicle has drifted to by then decides which
    why = st[-1]["reason"]
    assert why.endswith("gave up after 1 retries: holding") or (
        why.startswith("no feasible plan (retry 1): violated: ")
        and why.endswith(": holding")), st[-1]
    # the retry was planned after backing off: at the stand-off distance (15 m before the
    # mouth at north 75 m; within 3 m of the point, or past it moving away) plus at most a
    # planning latency's travel
    plans = [m for _lt, m in read_topics(log, "/plan")["/plan"]]
    again = next(m for m in plans if m["trigger"] == "retry 1")
    start_north = again["trajectory"]["position_ned_m"][0][0]
    assert start_north < 75.0 - 15.0 + 3.0 + 2.0, again["trajectory"]["position_ned_m"][0]
    # the last setpoint holds the position: no velocity, sent when the guidance failed
    sps = [m for _lt, m in read_topics(log, "/setpoint")["/setpoint"]]
    assert sps[-1]["type_mask"] == HOLD_TYPE_MASK, sps[-1]
    assert all(m["type_mask"] != HOLD_TYPE_MASK for m in sps[:-1])
    assert sps[-1]["t_boot_s"] >= st[-1]["t_boot_s"] - 0.5, (sps[-1], st[-1])


def _replaced(text: str, old: str, new: str) -> str:
    assert old in text, f"want {old!r} in the scenario to replace"
    return text.replace(old, new)


# LONG in still water, with surge_min 0.8, not 0.5: the retry turns round at the yaw-rate
# limit, and with 0.5 its plans did so at 0.55-0.9 m/s, which the emulated vehicle does
# not follow (README, emulator: sharp turns at 0.5 m/s are beyond it): 3-5 replans on a
# 3 m tracking error in four runs of six, and one of the six gave up after both retries.
STILL = _replaced(_replaced(LONG, "[current]\nspeed = 0.2\ndirection_deg = 45.0",
                            "[current]\nspeed = 0.0"),
                  "surge_min = 0.5", "surge_min = 0.8")


def _seen_at_the_mouth(offset_m: float) -> str:
    """STILL with the dock really ``offset_m`` to the side and a beacon of 7.5 m range."""
    return STILL + ("\n[companion]\n\n[sim]\n[sim.dock_truth]\n"
                    f"offset_m = [0.0, {offset_m}, 0.0]\n[sim.beacon]\nmax_range_m = 7.5\n")


def _docked_loop(tmp_path: Path, text: str) -> tuple[dict[str, Any], Any]:
    """Fly ``text`` at 5x; the emulator's result and the loop, which has docked and whose
    daemon exited 0. At 10x (plans in time, as the other replanning loops) CI once saw the
    3 m case's retry pass the mouth plane 1.27 m off the mouth (0.9 m to the side and 0.9 m
    deep), which 20 runs here did not give again: a busy machine's stall is twice the
    vehicle time at 10x, and these loops fly close to the mouth twice."""
    with loop(tmp_path, text) as lp:
        lp.start_emulator(speedup=5.0)
        result = lp.wait_result(90.0)
        assert lp.wait_daemon(20.0) == 0, lp.output()
    assert_docked(result, lp.output())
    return result, lp


def test_dock_seen_only_at_the_mouth_aborts_backs_off_and_retries_in_still_water(
        tmp_path: Path) -> None:
    # The dock is really 6 m to the side of where the config says, and its beacon reaches
    # 7.5 m: the companion learns where it is only on the terminal run, a few metres before
    # the mouth, 6 m off the true axis: too late to get onto it (too near to line up). The
    # guidance aborts, backs off to the stand-off point on the true axis and
    # plans a retry from there, heading away from the dock (about 140 deg off the axis
    # here), in still water, where a plan once turned back on itself on the spot. That
    # cusp needed a start exactly on the axis heading exactly away, which a loop does not
    # give (tests/planner/test_plan.py has it); here the plan's heading steps are checked.
    result, lp = _docked_loop(tmp_path, _seen_at_the_mouth(6.0))
    dock = np.array([75.0, 14.0, 10.0])
    assert result["true_dock_position_ned_m"] == pytest.approx(dock.tolist())
    sc = load_scenario(lp.config)
    assert sc.current.speed_mps == 0.0 and "current" not in sc.sim
    log = lp.session_log()
    t = read_topics(log, "/guidance/state", "/plan", "/dock/estimate")
    st = [m for _lt, m in t["/guidance/state"]]
    names = [m["state"] for m in st]
    # the first approach: the dock seen only on the terminal run, then lost near the mouth
    terminal = st[names.index("terminal")]
    seen = t["/dock/estimate"][0][1]
    assert seen["t_boot_s"] > terminal["t_boot_s"], (seen, terminal)
    first = st[names.index("abort")]
    assert "m off the dock axis" in first["reason"], st
    assert "before the mouth: too near to line up" in first["reason"], st
    assert ": back off to the stand-off point" in first["reason"], st
    retry = next(m for m in st[names.index("abort"):] if "retry 1 of" in m["reason"])
    assert retry["state"] in ("planning", "tracking"), st
    assert st[-1]["state"] == "docked", st
    # the retry: planned from the stand-off point (15 m before the true mouth, within 3 m
    # of it or past it moving away), 15 s round the loiter circle that turns away from the
    # dock, so heading away from it, to the dock the beacon showed
    plans = [m for _lt, m in t["/plan"]]
    again = next(m for m in plans if m["trigger"] == "retry 1")
    assert again["status"] == "feasible", {k: v for k, v in again.items() if k != "trajectory"}
    tr = again["trajectory"]
    pos = np.asarray(tr["position_ned_m"])
    assert pos[0][0] < dock[0] - 15.0 + 3.0 + 2.0, pos[0]
    assert np.cos(tr["yaw_rad"][0]) < 0.0, f"want a start heading away, got {tr['yaw_rad'][0]}"
    assert np.allclose(pos[-1], dock, atol=0.01), pos[-1]
    # no heading step between samples faster than the yaw-rate limit (a cusp was a half
    # turn in one step at a zero sampled rate)
    yaw, ts = np.asarray(tr["yaw_rad"]), np.asarray(tr["t_s"])
    step = np.abs(np.remainder(np.diff(yaw) + np.pi, 2.0 * np.pi) - np.pi) / np.diff(ts)
    limit = sc.vehicle.yaw_rate_max_rad_s
    worst = int(np.argmax(step))
    assert step[worst] <= 1.05 * limit, (
        f"want heading steps <= {math.degrees(1.05 * limit):.2f} deg/s, got "
        f"{math.degrees(step[worst]):.1f} deg/s at t = {ts[worst]:.2f} s")


def test_a_dock_seen_too_late_is_left_turning_away_and_the_retry_docks(
        tmp_path: Path) -> None:
    # The same dock seen only at the mouth, 3 m to the side. The guidance used to try the
    # run down the axis until the approach was lost 3 m before the mouth, then fly straight
    # for the stand-off point: the short way round, which swept across the mouth (the
    # emulator judged a pass 1.1 m off the axis, a miss; 0.05-0.5 m in other currents, a
    # strike on the rim). Now it gives up as soon as it sees the dock is too far to the
    # side to line up on, and the back-off turns away from the axis first: no pass of the
    # mouth plane within the judged 3 m of the axis, then the retry docks
    result, lp = _docked_loop(tmp_path, _seen_at_the_mouth(3.0))
    log = lp.session_log()
    t = read_topics(log, "/guidance/state", "/plan")
    st = [m for _lt, m in t["/guidance/state"]]
    assert result["misses_before"] == [], result["misses_before"]
    names = [m["state"] for m in st]
    first = st[names.index("abort")]
    assert "before the mouth: too near to line up" in first["reason"], st
    assert "back off to the stand-off point, turning away from the dock by" in first["reason"]
    assert names[-1] == "docked", names
    assert any(m["trigger"] == "retry 1" for _lt, m in t["/plan"])


def _throw_junk(port: int, n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for i in range(n):
            size = int(rng.integers(1, 280))
            junk = bytes([0xFD]) + rng.integers(0, 256, size, dtype=np.uint8).tobytes()
            s.sendto(junk, ("127.0.0.1", port))
            if i % 200 == 199:
                time.sleep(0.005)  # spread over about a quarter of a second


def test_docks_while_10000_malformed_datagrams_hit_its_port(tmp_path: Path) -> None:
    with loop(tmp_path, with_sections()) as lp:
        lp.start_emulator(speedup=10.0)  # the flood takes CPU from the companion: give it time
        deadline = time.monotonic() + 30.0
        while "-> tracking" not in lp.output():
            assert time.monotonic() < deadline, lp.output()
            time.sleep(0.02)
        _throw_junk(lp.port, 10_000, seed=7)
        result = lp.wait_result(90.0)
        assert lp.wait_daemon(20.0) == 0, lp.output()
    assert_docked(result, lp.output())
    stats = read_topics(lp.session_log(), "/link/stats")["/link/stats"]
    bad = stats[-1][1]["bad_packets"]
    assert bad >= 9_000, f"want the junk counted (>= 9000 of 10000 after socket drops), got {bad}"


def test_docks_with_signing_at_both_ends_and_ignores_unsigned_setpoints(tmp_path: Path) -> None:
    key = tmp_path / "key.bin"
    key.write_bytes(os.urandom(32))  # a raw 32-byte key: both ends must read it the same way
    text = with_sections(companion=f'signing_key_file = "{key}"\nsigning_required = true',
                         sim=f'signing_key_file = "{key}"')
    third = free_udp_port()
    with loop(tmp_path, text) as lp:
        lp.start_emulator("--mavlink", f"udpin:127.0.0.1:{third}")
        intruder = Client(f"udpout:127.0.0.1:{third}")
        try:
            deadline = time.monotonic() + 30.0
            while "-> tracking" not in lp.output():
                assert time.monotonic() < deadline, lp.output()
                time.sleep(0.02)
            for _ in range(30):  # unsigned setpoints far off the approach
                intruder.mav.set_position_target_local_ned_send(
                    0, 1, 1, 1, 2496, 0.0, -40.0, 20.0, 0.0, -1.0, 0.0, 0, 0, 0, 0.0, 0)
                time.sleep(0.01)
        finally:
            intruder.close()
        result = lp.wait_result(90.0)
        assert lp.wait_daemon(20.0) == 0, lp.output()
    assert_docked(result, lp.output())
    assert result["links"][0]["signed"] and result["links"][0]["rejected_unsigned"] == 0
    assert result["links"][1]["rejected_guarded"] >= 30, result["links"][1]
    stats = read_topics(lp.session_log(), "/link/stats")["/link/stats"]
    assert stats[-1][1]["rejected_signatures"] == 0


@pytest.mark.skipif(not Path(MAVPROXY).exists(), reason="MAVProxy is not installed")
def test_docks_through_mavproxy_as_router(tmp_path: Path) -> None:
    emu_port = free_udp_port()
    text = with_sections(sim='failsafe_gcs = "warn"')
    with loop(tmp_path, text) as lp:
        out = (tmp_path / "mavproxy.log").open("wb")
        router = subprocess.Popen(
            [sys.executable, MAVPROXY, f"--master=udpout:127.0.0.1:{emu_port}",
             f"--out=udpout:127.0.0.1:{lp.port}", "--daemon", "--non-interactive",
             "--streamrate=-1", "--no-state", f"--state-basedir={tmp_path}"],
            cwd=tmp_path, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT)
        out.close()
        try:
            lp.start_emulator(url=f"udpin:127.0.0.1:{emu_port}")
            result = lp.wait_result(120.0)
            assert lp.wait_daemon(20.0) == 0, lp.output()
        finally:
            stop(router)
    assert_docked(result, lp.output())
