"""The daemon docks the emulated vehicle (two processes, real UDP on 127.0.0.1, sped up);
its session log holds up (schemas, counts, SIGKILL recovery); infeasible and SIGTERM."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from companion.review.reader import open_recording
from tests.sitl.daemon_harness import SHORT, loop, read_topics, sigterm
from tests.sitl.emulator_harness import ROOT

pytestmark = pytest.mark.sitl

PAPER = (ROOT / "configs" / "paper.toml").read_text()
HULL_RADIUS = 0.095
COUNTS = re.compile(r"frames in (\d+), out (\d+), setpoints (\d+)")


def flown_path_error_rms(log: Path) -> float:
    """RMS distance of the flown path (tracking and terminal, up to the mouth) from the
    plan being followed (its nearest point)."""
    t = read_topics(log, "/plan", "/vehicle/state", "/guidance/state")
    states = [(lt, m["state"]) for lt, m in t["/guidance/state"]]
    start = next(lt for lt, s in states if s == "tracking")
    end = next((lt for lt, s in states if s == "docked"), math.inf)
    errors = []
    for lt, v in t["/vehicle/state"]:
        if not start <= lt < end:
            continue
        plans = [m for plt, m in t["/plan"] if plt <= lt and m["status"] == "feasible"]
        path = np.asarray(plans[-1]["trajectory"]["position_ned_m"])
        errors.append(float(np.min(np.linalg.norm(path - np.asarray(v["position_ned_m"]),
                                                  axis=1))))
    assert len(errors) > 100, f"want a flown path, got {len(errors)} samples"
    return float(np.sqrt(np.mean(np.square(errors))))


def test_docks_in_paper_scenario_and_logs_a_valid_session(tmp_path: Path) -> None:
    truth = tmp_path / "truth.mcap"
    with loop(tmp_path, PAPER) as lp:
        # 10x, not 20x: on a busy machine a starved companion tracks worse at 20x
        lp.start_emulator("--log", str(truth), speedup=10.0)
        result = lp.wait_result(90.0)
        code = lp.wait_daemon(20.0)
        out = lp.output()
    assert result["outcome"] == "docked", (result, out)
    assert code == 0, out
    assert result["mouth_offset_m"] < 0.6 - HULL_RADIUS, result
    assert result["approach_angle_deg"] < 20.0, result
    log = lp.session_log()
    rms = flown_path_error_rms(log)
    assert rms < 1.0, f"want the flown path within 1 m RMS of the plan, got {rms:.2f} m"
    # issue 5: every JSON message validates against its channel's schema
    with log.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        validators = {cid: jsonschema.Draft202012Validator(json.loads(
            summary.schemas[ch.schema_id].data)) for cid, ch in summary.channels.items()
            if ch.message_encoding == "json"}
        checked = 0
        for _s, ch, msg in reader.iter_messages():
            if ch.id in validators:
                validators[ch.id].validate(json.loads(msg.data))
                checked += 1
        counts = {summary.channels[cid].topic: n
                  for cid, n in summary.statistics.channel_message_counts.items()}
    assert checked > 1000
    # per-topic counts equal what the daemon counted
    m = COUNTS.search(out)
    assert m, f"want the daemon's counters in its last line, got:\n{out}"
    frames_in, frames_out, sent = (int(x) for x in m.groups())
    assert counts["/mavlink/in"] == frames_in, (counts, frames_in)
    assert counts["/mavlink/out"] == frames_out, (counts, frames_out)
    assert counts["/setpoint"] == sent, (counts, sent)

    # the emulator's ground truth (sitl-sim --log) beside it: 10 Hz state, dock, outcome
    t = read_topics(truth, "/truth/state", "/truth/dock", "/truth/outcome")
    times = np.asarray([m["time_s"] for _lt, m in t["/truth/state"]])
    assert np.median(np.diff(times)) == pytest.approx(0.1, abs=0.01)
    assert times[-1] == pytest.approx(result["sim_time_s"], abs=0.5)
    assert t["/truth/outcome"][-1][1]["result"]["outcome"] == "docked"
    assert t["/truth/dock"][0][1]["position_ned_m"] == pytest.approx([150.0, 75.0, 10.0])
    review = subprocess.run([sys.executable, "-m", "companion", "review", str(log), "--truth",
                             str(truth), "--json"], cwd=ROOT, capture_output=True,
                            check=False, timeout=120)
    assert review.returncode == 0, review.stderr
    assert json.loads(review.stdout)["outcome"]["outcome"] == "docked"


def test_infeasible_scenario_sends_no_setpoint_and_exits_3(tmp_path: Path) -> None:
    # a current across the dock axis stronger than the funnel allows: no surge and crab
    # bring the course within 20 deg of the axis at 1.5 m/s
    text = SHORT.replace("speed = 0.2\ndirection_deg = 45.0", "speed = 1.5\ndirection_deg = 90.0")
    with loop(tmp_path, text) as lp:
        lp.start_emulator("--max-time", "20")
        code = lp.wait_daemon(60.0)
        out = lp.output()
    assert code == 3, out
    assert "no feasible plan" in out and "approach_course" in out, out
    t = read_topics(lp.session_log(), "/setpoint", "/mavlink/out", "/guidance/state",
                    "/plan")
    assert t["/setpoint"] == []
    # the plan that stopped the run is in the log (it was not: a review showed no plan)
    plans = [m for _lt, m in t["/plan"]]
    assert [(m["trigger"], m["status"]) for m in plans] == [("preflight", "infeasible")]
    assert plans[0]["violations"]["approach_course"] > 0.0, plans[0]["violations"]
    assert not [f for _lt, f in t["/mavlink/out"] if f[7:10] == bytes([84, 0, 0])], \
        "no SET_POSITION_TARGET_LOCAL_NED (id 84) on the wire"
    reasons = [m["reason"] for _lt, m in t["/guidance/state"] if m["state"] == "failed"]
    assert reasons and "approach_course" in reasons[0]


def _wait_for_state(log_dir: Path, lp_out: callable, state: str, wall_s: float) -> None:
    deadline = time.monotonic() + wall_s
    while f"-> {state}" not in lp_out():
        assert time.monotonic() < deadline, f"want state {state}; got:\n{lp_out()}"
        time.sleep(0.02)


def test_sigterm_mid_approach_holds_closes_the_log_and_exits_0(tmp_path: Path) -> None:
    with loop(tmp_path, SHORT) as lp:
        lp.start_emulator(speedup=5.0)
        _wait_for_state(lp.log_dir, lp.output, "tracking", 60.0)
        time.sleep(0.5)
        t0 = time.monotonic()
        sigterm(lp.daemon)
        code = lp.wait_daemon(10.0)
        took = time.monotonic() - t0
    assert code == 0, lp.output()
    # measured 0.17-0.27 s here; the bound is one a busy machine's scheduling cannot break
    # but a stop that waits on anything (a plan, a timeout) would
    assert took < 5.0, f"want exit within 5 s of SIGTERM, got {took:.2f} s"
    rec = open_recording(lp.session_log())
    assert rec.clean, rec.banner
    frames = read_topics(lp.session_log(), "/mavlink/out")["/mavlink/out"]
    last = frames[-1][1]
    assert last[7:10] == bytes([84, 0, 0]), "want a setpoint as the last message sent"
    sp = read_topics(lp.session_log(), "/setpoint")["/setpoint"][-1][1]
    assert sp["type_mask"] == 2552, f"want a hold (2552) last, got {sp}"


def test_ctrl_c_to_the_process_group_mid_approach_holds_and_exits_0_quietly(
        tmp_path: Path) -> None:
    # a terminal's Ctrl-C reaches the planning worker too: it used to die printing
    # "Process SpawnProcess-1:" and a partial traceback on the user's terminal
    with loop(tmp_path, SHORT, own_group=True) as lp:
        lp.start_emulator(speedup=5.0)
        _wait_for_state(lp.log_dir, lp.output, "tracking", 60.0)
        time.sleep(0.5)
        os.killpg(lp.daemon.pid, signal.SIGINT)
        code = lp.wait_daemon(10.0)
    out = lp.output()
    assert code == 0, out
    for said in ("Traceback", "KeyboardInterrupt", "SpawnProcess"):
        assert said not in out, out
    assert "stop requested: holding position and stopping the stream" in out, out
    rec = open_recording(lp.session_log())
    assert rec.clean, rec.banner
    sp = read_topics(lp.session_log(), "/setpoint")["/setpoint"][-1][1]
    assert sp["type_mask"] == 2552, f"want a hold (2552) last, got {sp}"


def test_sigkill_leaves_a_log_that_review_recovers_and_repairs(tmp_path: Path) -> None:
    with loop(tmp_path, SHORT) as lp:
        lp.start_emulator(speedup=5.0)
        _wait_for_state(lp.log_dir, lp.output, "tracking", 60.0)
        time.sleep(3.0)
        kill_ns = time.time_ns()
        lp.daemon.send_signal(signal.SIGKILL)
        lp.daemon.wait(timeout=10.0)
    rec = open_recording(lp.session_log())
    assert not rec.clean and "not closed cleanly" in rec.banner
    sp = rec.raw("/setpoint")
    times = np.asarray(sp.log_time_ns)
    assert times.size > 0 and times[-1] >= kill_ns - 2_000_000_000, (
        f"want every message older than 2 s before the kill; last setpoint "
        f"{(kill_ns - times[-1]) / 1e9:.2f} s before it")
    gaps = np.diff(times[times < kill_ns - 2_000_000_000])
    assert gaps.size == 0 or gaps.max() < 0.5e9, "a hole in the recovered setpoints"
    repaired = tmp_path / "repaired.mcap"
    proc = subprocess.run([sys.executable, "-m", "companion", "review", str(lp.session_log()),
                           "--repair", str(repaired)], cwd=ROOT, capture_output=True, check=False,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    with repaired.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count >= rec.message_count


def test_without_auto_start_it_waits_for_the_operator_and_gives_up_at_max_time(
        tmp_path: Path) -> None:
    with loop(tmp_path, SHORT, "--max-time", "20", auto_start=False) as lp:
        lp.start_emulator(speedup=10.0)
        code = lp.wait_daemon(60.0)
    assert code == 4, lp.output()  # gave up: max time
    log = lp.session_log()
    t = read_topics(log, "/guidance/state", "/setpoint")
    last = t["/guidance/state"][-1][1]
    assert (last["previous"], last["state"], last["reason"]) == (
        "waiting_guided", "failed", "max time 20 s of vehicle time reached"), last
    assert t["/setpoint"] == [], "nothing streamed to a vehicle the operator has not handed over"


def test_max_time_while_streaming_fails_holding(tmp_path: Path) -> None:
    # the max time goes through the guidance's fail-safe: a logged change into failed and
    # one hold setpoint last (the loop used to stop with a tracking setpoint last)
    with loop(tmp_path, PAPER, "--max-time", "10") as lp:
        lp.start_emulator(speedup=10.0)
        code = lp.wait_daemon(60.0)
    out = lp.output()
    assert code == 4, out
    log = lp.session_log()
    t = read_topics(log, "/guidance/state", "/setpoint")
    last = t["/guidance/state"][-1][1]
    assert (last["state"], last["reason"]) == (
        "failed", "max time 10 s of vehicle time reached: holding"), last
    assert last["previous"] in ("planning", "tracking"), last  # it was streaming
    masks = [m["type_mask"] for _lt, m in t["/setpoint"]]
    assert masks[-1] == 2552 and masks.count(2552) == 1, masks[-5:]
    assert "companion run: failed: max time 10 s of vehicle time reached: holding" in out, out
    assert open_recording(log).clean


def test_sigterm_before_guided_sends_no_hold_and_exits_0(tmp_path: Path) -> None:
    with loop(tmp_path, SHORT, auto_start=False) as lp:
        lp.start_emulator(speedup=5.0)
        _wait_for_state(lp.log_dir, lp.output, "waiting_guided", 60.0)
        sigterm(lp.daemon)
        code = lp.wait_daemon(10.0)
    assert code == 0, lp.output()
    frames = read_topics(lp.session_log(), "/mavlink/out")["/mavlink/out"]
    assert frames, "heartbeats were sent"
    assert all(f[7:10] != bytes([84, 0, 0]) for _lt, f in frames), "a setpoint was sent"
    assert open_recording(lp.session_log()).clean
    # and it says so (it said "holding position" with nothing sent)
    assert "stop requested: the vehicle is not guided and armed: no hold sent" in \
        lp.output(), lp.output()
