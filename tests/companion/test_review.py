"""The review against the checked-in golden session (nothing is regenerated here)."""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import argparse
import contextlib
import csv
import errno
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion import atomic_write
from companion.review import export
from companion.review.cli_review import add_review_arguments, review_main, run_review
from companion.review.export import export_csv, export_tlog
from companion.review.reader import open_recording
from companion.review.session_data import load_session
from companion.review.summary import render, summarize

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
SESSION, TRUTH = GOLDEN / "session.mcap", GOLDEN / "session.truth.mcap"


def assert_same(got: Any, want: Any, where: str = "") -> None:
    """Equal, floats to 1e-9 relative."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), where
        for k in want:
            assert_same(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_same(g, w, f"{where}[{i}]")
    elif isinstance(want, float):
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12), where
    else:
        assert got == want, where


@pytest.fixture(scope="module")
def rec():
    return open_recording(SESSION)


@pytest.fixture(scope="module")
def data(rec):
    return load_session(rec, open_recording(TRUTH))


def test_golden_summary_equals_the_checked_in_review(data) -> None:
    want = json.loads((GOLDEN / "session.review.json").read_text(encoding="utf-8"))
    assert_same(summarize(data), want)


def test_golden_summary_says_what_happened(data) -> None:
    s = summarize(data)
    assert s["clean"] and s["banner"] == ""
    assert s["outcome"] == {"outcome": "docked", "source": "truth"}
    assert s["plans"]["count"] == 2 and s["plans"]["replans"] == 1
    assert s["plans"]["triggers"] == {"start": 1, "tracking error": 1}
    assert s["setpoints"]["rate_hz"] == pytest.approx(5.0)
    assert 0.0 < s["tracking_error_m"]["rms"] < s["tracking_error_m"]["max"] < 1.0
    assert [c["min_clearance_m"] > 0 for c in s["no_fly_clearance"]] == [True] * 3
    assert s["link"]["bad_packets"] == 1 and s["link"]["blackouts"] == 1


def test_clean_file_counts_agree_with_its_summary(rec) -> None:
    assert rec.clean
    assert rec.summary_counts == {t: rec.count(t) for t in rec.channels}


def test_without_truth_the_mouth_is_estimated_from_the_flown_path(rec, data) -> None:
    alone = summarize(load_session(rec))
    truth = summarize(data)["mouth"]
    assert alone["mouth"]["source"] == "flown path"
    assert alone["mouth"]["mouth_offset_m"] == pytest.approx(truth["mouth_offset_m"], abs=0.01)
    assert alone["outcome"] == {"outcome": "docked", "source": "/guidance/state"}


def test_without_truth_the_docks_own_verdict_is_the_outcome(tmp_path) -> None:
    # a collision ends in the guidance state "failed"; the dock said "collision" (its
    # STATUSTEXT, logged as the autopilot's), and that was read as failed
    from companion.session_log import SessionLog  # noqa: PLC0415

    log = SessionLog.open(tmp_path, "t", "", "v", {})
    log.vehicle_state(10.0, [0.0, 0.0, 5.0], [1.0, 0.0, 0.0], 0, 0, 0, 0, "GUIDED", True)
    log.guidance_state(10.0, "terminal", "tracking", "15 m from the mouth")
    log.event(56.3, "error", "autopilot says: Dock: collision off 0.42m ang 14.1deg v 1.6")
    log.guidance_state(56.4, "failed", "terminal", "max time reached: holding")
    log.close()
    s = summarize(load_session(open_recording(log.path)))
    assert s["outcome"] == {"outcome": "collision", "source": "the dock's report (/log)"}


def test_a_pass_inside_the_safety_margin_is_flagged(tmp_path) -> None:
    # the paper's first zone (radius 8 m at north 80, east 55, 6 m deep), the hull radius
    # 0.095 m, the safety margin 0.5 m: passes with the hull 0.3 m and 1.0 m off it
    from companion.review.summary import render  # noqa: PLC0415
    from companion.session_log import SessionLog  # noqa: PLC0415

    config = (Path(__file__).resolve().parents[2] / "configs" / "paper.toml").read_text()
    for east_m, flagged in ((55.0 + 8.0 + 0.095 + 0.3, True), (55.0 + 8.0 + 0.095 + 1.0, False)):
        log = SessionLog.open(tmp_path / str(flagged), "paper", config, "v", {})
        log.vehicle_state(10.0, [80.0, east_m, 6.0], [1.0, 0.0, 0.0], 0, 0, 0, 0, "GUIDED",
                          True)
        log.close()
        s = summarize(load_session(open_recording(log.path)))
        zone = s["no_fly_clearance"][0]
        assert zone["safety_margin_m"] == 0.5
        line = next(x for x in render(s).splitlines() if x.startswith("no-fly 0:"))
        assert ("inside the 0.5 m safety margin" in line) is flagged, line


def test_tracking_error_is_zero_when_the_vehicle_flies_its_setpoints(tmp_path) -> None:
    # setpoints at 10 Hz along a line at (1, 2) m/s; the vehicle on that line, its position
    # sampled 0.01 s after each setpoint, and each position repeated 0.05 s later by a row
    # that brought only a new attitude (the daemon logs one on either sample)
    from companion.session_log import SessionLog  # noqa: PLC0415

    log = SessionLog.open(tmp_path, "t", "", "v", {})
    for k in range(50):
        t = 10.0 + 0.1 * k
        log.setpoint(t, [k, 2 * k, 5.0], [10, 20, 0], None, 0.0, None, 2496, 1)
        on_line = [k + 0.1, 2 * (k + 0.1), 5.0]
        log.vehicle_state(t + 0.01, on_line, [10, 20, 0], 0, 0, 0, 0, "GUIDED", True,
                          t + 0.01, t)
        log.vehicle_state(t + 0.06, on_line, [10, 20, 0], 0, 0, 0, 0, "GUIDED", True,
                          t + 0.01, t + 0.06)
    log.vehicle_state(20.0, [0, 0, 5.0], [0, 0, 0], 0, 0, 0, 0, "GUIDED", True)  # after: ignored
    log.close()
    s = summarize(load_session(open_recording(log.path)))
    # the last position comes after the last setpoint: out of the stream
    assert s["tracking_error_m"] == {"rms": 0.0, "max": 0.0, "samples": 49}
    assert s["setpoints"]["rate_hz"] == pytest.approx(10.0)


def test_a_session_stopped_by_an_infeasible_preflight_says_so_without_a_setpoint_rate(
        tmp_path) -> None:
    # the daemon logs the preflight plan that stopped it; no setpoint was sent, so there is
    # no rate: null and n/a (it read "0 at 0.0 Hz")
    from companion.session_log import SessionLog  # noqa: PLC0415

    log = SessionLog.open(tmp_path, "t", "", "v", {})
    empty = {k: [] for k in ("t_s", "position_ned_m", "velocity_ned_mps", "yaw_rad",
                             "pitch_rad", "yaw_rate_rad_s", "body_velocity_mps")}
    log.plan(0.0, "preflight", "infeasible", "route-refine", float("inf"), float("nan"),
             float("inf"), 0, 0, 0.01, {"approach_course": 0.1}, empty)
    log.close()
    s = summarize(load_session(open_recording(log.path)))
    assert s["setpoints"] == {"count": 0, "rate_hz": None, "period_s": None,
                              "longest_gap_s": None, "late": 0}
    text = render(s)
    assert "plans: 1 (0 replans, 1 not feasible); triggers: preflight x1" in text, text
    assert "setpoints: 0 at n/a of vehicle time" in text, text


def test_plots_of_a_log_without_vehicle_states_say_they_are_empty(tmp_path, capsys) -> None:
    # a log cut inside its first chunk recovers nothing: the figures were written empty
    # with "plots: 5 figures" and nothing else said
    from companion.cli import main  # noqa: PLC0415
    from companion.session_log import SessionLog  # noqa: PLC0415

    log = SessionLog.open(tmp_path, "t", "", "v", {})
    log.event(1.0, "info", "nothing flown")
    log.close()
    assert main(["review", str(log.path), "--plots", str(tmp_path / "p")]) == 0
    out = capsys.readouterr().out
    assert "(empty: the log holds no vehicle state)" in out, out


def test_late_setpoints_are_counted_while_following_a_reference(tmp_path) -> None:
    # 10 Hz while tracking, two steps of 0.3 s (a loaded machine at 20x); then a hold and
    # the stream stopped on purpose for 5 s: not late
    from companion.review.summary import render  # noqa: PLC0415
    from companion.session_log import SessionLog  # noqa: PLC0415

    log = SessionLog.open(tmp_path, "t", "", "v", {})
    log.guidance_state(10.0, "tracking", "planning", "plan ready")
    log.guidance_state(15.05, "paused", "tracking", "mode MANUAL")
    times = [10.0 + 0.1 * k for k in range(51) if k not in (11, 12, 31, 32)]
    for t in [*times, 20.0]:
        log.setpoint(t, [t, 0.0, 5.0], [1, 0, 0], None, 0.0, None, 2496, 1)
    log.close()
    s = summarize(load_session(open_recording(log.path)))
    assert s["setpoints"]["late"] == 2
    assert s["setpoints"]["longest_gap_s"] == pytest.approx(0.3)
    assert s["setpoints"]["period_s"] == pytest.approx(0.1)
    assert "2 late (longest gap 0.3 s)" in render(s)


def test_tracking_error_leaves_out_gaps_and_setpoints_sent_ahead_of_time(tmp_path) -> None:
    # on the line of the test above: setpoints 10-12 s; then three stamped 12.1-12.3 s on
    # a clock that ran ahead, pointing far off, before the clock was taken back to the
    # vehicle's and the stream went on from 12.05 s to 13 s; none for 3 s (a link loss);
    # 16-17 s. The vehicle is on the line throughout, 1 m off it in the gap
    from companion.session_log import SessionLog  # noqa: PLC0415

    log = SessionLog.open(tmp_path, "t", "", "v", {})

    def line(t: float) -> list[float]:
        return [10.0 * (t - 10.0), 20.0 * (t - 10.0), 5.0]

    stamps = ([10.0 + 0.1 * k for k in range(21)] + [12.1, 12.2, 12.3]
              + [12.05 + 0.1 * k for k in range(10)] + [16.0 + 0.1 * k for k in range(11)])
    for t in stamps:
        where = [0.0, 0.0, 50.0] if t in (12.1, 12.2, 12.3) else line(t)
        log.setpoint(t, where, [10, 20, 0], None, 0.0, None, 2496, 1)
    times = [10.005 + 0.05 * k for k in range(140)]
    for t in times:
        p = line(t)
        if 13.0 < t < 16.0:
            p[2] += 1.0
        log.vehicle_state(t, p, [10, 20, 0], 0, 0, 0, 0, "GUIDED", True)
    log.close()
    s = summarize(load_session(open_recording(log.path)))
    inside = sum(1 for t in times if not 12.95 < t < 16.0)  # 12.95: the last setpoint
    assert s["tracking_error_m"] == {"rms": 0.0, "max": 0.0, "samples": inside}


def _session_ending_short(tmp_path: Path, gap_m: float, speed_mps: float,
                          nose_ahead_m: float = 0.0) -> dict[str, Any]:
    """A paper-scenario session (``nose_ahead_m`` its nose) whose last positions run down
    the dock axis (north, 0.3 m east of it) at ``speed_mps`` and stop ``gap_m`` before the
    mouth (north 150 m)."""
    from companion.session_log import SessionLog  # noqa: PLC0415

    config = (Path(__file__).resolve().parents[2] / "configs" / "paper.toml").read_text()
    assert "\nnose_ahead_m = 0.611\n" in config
    config = config.replace("\nnose_ahead_m = 0.611\n", f"\nnose_ahead_m = {nose_ahead_m}\n")
    log = SessionLog.open(tmp_path, "paper", config, "v", {})
    for k in range(20):
        t = 50.0 + 0.05 * k
        north = 150.0 - gap_m - speed_mps * 0.05 * (19 - k)
        log.vehicle_state(t, [north, 75.3, 10.0], [speed_mps, 0, 0], 0, 0, 0, 0, "GUIDED",
                          True)
    log.close()
    return summarize(load_session(open_recording(log.path)))["mouth"]


def test_a_path_ending_just_short_of_the_mouth_is_carried_on_to_it(tmp_path) -> None:
    # the log of a docking ends at the dock's report, up to a sample before the plane
    mouth = _session_ending_short(tmp_path, gap_m=0.05, speed_mps=1.3)
    assert mouth["source"] == "flown path, carried 0.05 m on to the mouth plane"
    assert mouth["mouth_offset_m"] == pytest.approx(0.3, abs=1e-6)
    assert mouth["approach_angle_deg"] == pytest.approx(0.0, abs=1e-6)
    assert mouth["speed_mps"] == pytest.approx(1.3)


def test_a_path_that_stops_short_of_the_mouth_never_crossed_it(tmp_path) -> None:
    # 0.5 m short at 1.3 m/s is 7.7 telemetry periods of 0.05 s away: not carried on
    far = _session_ending_short(tmp_path / "far", gap_m=0.5, speed_mps=1.3)
    assert far["source"] == "flown path (never crossed the mouth plane)"
    assert far["mouth_offset_m"] is None
    stopped = _session_ending_short(tmp_path / "stopped", gap_m=0.01, speed_mps=0.0)
    assert stopped["mouth_offset_m"] is None


def test_the_mouth_is_the_last_crossing_at_the_dock_estimate(tmp_path) -> None:
    # the dock estimated 3 m east of the configured one (north 150, east 75): a back-off
    # passes the configured mouth plane 1.7 m off, then a retry docks 0.2 m off the
    # estimate. The review judged the first crossing at the configured dock: 1.7 m
    from companion.session_log import SessionLog  # noqa: PLC0415

    config = (Path(__file__).resolve().parents[2] / "configs" / "paper.toml").read_text()
    config = config.replace("\nnose_ahead_m = 0.611\n", "\nnose_ahead_m = 0.0\n")
    log = SessionLog.open(tmp_path, "paper", config, "v", {})
    log.dock_estimate(1.0, [150.0, 78.0, 10.0], "beacon")
    t = 10.0
    for north, east in [(149.0, 76.7), (151.0, 76.7),  # the back-off's pass, turning away
                        (140.0, 90.0), (149.0, 78.2), (151.0, 78.2)]:  # the retry docks
        log.vehicle_state(t, [north, east, 10.0], [1.3, 0, 0], 0, 0, 0, 0, "GUIDED", True)
        t += 1.0
    log.close()
    mouth = summarize(load_session(open_recording(log.path)))["mouth"]
    assert mouth["mouth_offset_m"] == pytest.approx(0.2, abs=1e-6)
    assert mouth["source"] == ("flown path, at the dock estimate 3.00 m from the configured "
                               "dock, the last of 2 crossings")


def test_an_aborts_setpoints_are_no_tracking_error(tmp_path) -> None:
    # tracking on its setpoints (error 0.1 m), then an abort heading for an escape point
    # 20 m off: the error was counted over both (RMS 14 m)
    from companion.session_log import SessionLog  # noqa: PLC0415

    log = SessionLog.open(tmp_path, "t", "", "v", {})
    log.guidance_state(10.0, "tracking", "planning", "plan ready")
    log.guidance_state(15.0, "abort", "tracking", "approach lost")
    for k in range(100):
        t = 10.0 + 0.1 * k
        escape = t >= 15.0
        log.setpoint(t, [20.0, 0.0, 5.0] if escape else [k, 0.0, 5.0], [0, 0, 0], None,
                     0.0, None, 2552 if escape else 2496, 1)
        log.vehicle_state(t + 0.01, [0.5 * k if escape else k + 0.1, 0.1, 5.0], [1, 0, 0],
                          0, 0, 0, 0, "GUIDED", True)
    log.close()
    s = summarize(load_session(open_recording(log.path)))
    te = s["tracking_error_m"]
    # 0.1 m beside the line, on the 49 samples between two tracking setpoints (the 50th
    # lies between the last of them and the abort's first)
    assert te["max"] == pytest.approx(0.1, abs=1e-9) and te["samples"] == 49
    assert te["rms"] == pytest.approx(0.1, abs=1e-9)


def test_a_log_with_no_link_figures_says_so(tmp_path) -> None:
    # no /link/stats and no /log event: nothing is known of the link (it said 0 from /log)
    from companion.review.summary import render  # noqa: PLC0415
    from companion.session_log import SessionLog  # noqa: PLC0415

    log = SessionLog.open(tmp_path, "t", "", "v", {})
    log.vehicle_state(10.0, [0.0, 0.0, 5.0], [1.0, 0.0, 0.0], 0, 0, 0, 0, "GUIDED", True)
    log.close()
    s = summarize(load_session(open_recording(log.path)))
    assert s["link"] == {"source": "none", "bad_packets": None, "rejected_signatures": None,
                         "blackouts": None}
    assert ("link: bad packets n/a, rejected signatures n/a, blackouts n/a (no link topic or "
            "event)") in render(s).splitlines()


def test_the_crossing_is_the_noses(tmp_path) -> None:
    # the paper's vehicle reports its centre 0.611 m behind the nose, and a docking's log
    # ends when the nose is in the mouth: the centre 0.64 m short of the plane, the nose
    # 0.03 m short, carried on to it (the centre's path "never crossed")
    mouth = _session_ending_short(tmp_path, gap_m=0.64, speed_mps=1.3, nose_ahead_m=0.611)
    assert mouth["source"] == ("flown path of the nose, 0.611 m ahead, carried 0.03 m on to "
                               "the mouth plane")
    assert mouth["mouth_offset_m"] == pytest.approx(0.3, abs=1e-6)
    assert mouth["speed_mps"] == pytest.approx(1.3)
    centre = _session_ending_short(tmp_path / "centre", gap_m=0.64, speed_mps=1.3)
    assert centre["source"] == "flown path (never crossed the mouth plane)"


def test_tlog_reads_back_with_pymavlink_with_the_same_messages(rec, tmp_path) -> None:
    path = tmp_path / "session.tlog"
    n = export_tlog(rec, path)
    parser = mavlink2.MAVLink(None)
    want = []
    for topic in ("/mavlink/in", "/mavlink/out"):
        for frame in rec.raw(topic).data:
            want += [m.get_type() for m in parser.parse_buffer(frame) or []]
    conn = mavutil.mavlink_connection(str(path))
    got, stamps = [], []
    try:
        while (m := conn.recv_match()) is not None:
            if m.get_type() != "BAD_DATA":
                got.append(m.get_type())
                stamps.append(m._timestamp)
    finally:
        conn.close()
    assert n == len(want) == len(got) == rec.count("/mavlink/in") + rec.count("/mavlink/out")
    assert sorted(got) == sorted(want)
    assert {"HEARTBEAT", "LOCAL_POSITION_NED", "ATTITUDE",
            "SET_POSITION_TARGET_LOCAL_NED"} == set(got)
    assert stamps[0] == pytest.approx(rec.raw("/mavlink/in").log_time_ns[0] / 1e9, abs=1e-6)
    assert all(np.diff(stamps) >= 0)


def test_csv_has_one_file_per_topic_with_flat_columns(rec, tmp_path) -> None:
    files = {p.name: p for p in export_csv(rec, tmp_path)}
    topics = [t for t in rec.channels if rec.count(t)]
    assert len(files) == len(topics) + 1  # plus plan_trajectory.csv
    with files["vehicle_state.csv"].open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == rec.count("/vehicle/state")
    first = rec.json("/vehicle/state")[0]
    assert float(rows[0]["position_ned_m.1"]) == first["position_ned_m"][1]
    assert rows[0]["mode"] == first["mode"]
    with files["plan_trajectory.csv"].open(encoding="utf-8") as f:
        samples = list(csv.DictReader(f))
    plans = rec.json("/plan")
    assert len(samples) == sum(len(p["trajectory"]["t_s"]) for p in plans)
    assert "body_velocity_mps.0" in samples[0]
    with files["mavlink_out.csv"].open(encoding="utf-8") as f:
        out_rows = list(csv.DictReader(f))
    assert {r["msgid"] for r in out_rows} == {"0", "84"}  # HEARTBEAT, SET_POSITION_TARGET


def test_csv_written_in_chunks_is_the_same_file(rec, tmp_path, monkeypatch) -> None:
    # a table is written a chunk of rows at a time (an hour's session has 180,000 rows in
    # one); chunks of 7 rows, a last one short, give the same bytes as one chunk
    whole = {p.name: p.read_bytes() for p in export_csv(rec, tmp_path / "whole")}
    monkeypatch.setattr(export, "_CSV_CHUNK", 7)
    chunked = {p.name: p.read_bytes() for p in export_csv(rec, tmp_path / "chunked")}
    assert chunked == whole
    assert max(rec.count(t) for t in rec.channels) > 7 * 3


def _run(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = review_main(list(args))
    return code, out.getvalue(), err.getvalue()


def test_cli_json_matches_the_summary_and_does_the_exports(data, tmp_path) -> None:
    code, out, err = _run(str(SESSION), "--truth", str(TRUTH), "--json", "--tlog",
                          str(tmp_path / "x.tlog"), "--repair", str(tmp_path / "r.mcap"))
    assert code == 0 and err == ""
    got = json.loads(out)
    assert len(got.pop("exports")) == 2
    assert_same(got, summarize(data))
    repaired = open_recording(tmp_path / "r.mcap")
    assert repaired.clean and repaired.message_count == data.recording.message_count


SCREEN_LINES, SCREEN_COLUMNS = 32, 110  # one screen: the text with its event listing


def test_cli_text_summary_is_one_screen(tmp_path) -> None:
    code, out, _ = _run(str(SESSION))
    assert code == 0
    lines = out.splitlines()
    assert "outcome: docked" in out and len(lines) <= SCREEN_LINES
    assert max(map(len, lines)) <= SCREEN_COLUMNS


@pytest.mark.parametrize("content", [None, b"", b"not an mcap file at all"])
def test_cli_bad_or_missing_file_is_one_line_exit_2(tmp_path, content) -> None:
    path = tmp_path / "bad.mcap"
    if content is not None:
        path.write_bytes(content)
    code, out, err = _run(str(path))
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "bad.mcap" in err


@pytest.mark.parametrize(("args", "named"), [
    ((str(TRUTH),), "not a companion session log"),
    ((str(SESSION), "--truth", str(SESSION)), "not an emulator truth log"),
])
def test_cli_a_log_in_the_wrong_place_is_one_line_exit_2(args, named) -> None:
    code, out, err = _run(*args)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and named in err, err


@pytest.mark.parametrize(("option", "where", "named"), [
    ("--tlog", "no/such/x.tlog", "its folder does not exist"),
    ("--repair", "taken", "is a folder"),
    ("--plots", "file.txt", "is a file"),
    ("--plots", "file.txt/sub", "cannot be created"),
    ("--csv", "file.txt/sub", "cannot be created"),
])
def test_cli_an_unusable_output_is_refused_before_any_export(tmp_path, option, where,
                                                             named) -> None:
    (tmp_path / "taken").mkdir()
    (tmp_path / "file.txt").write_text("mine")
    code, out, err = _run(str(SESSION), "--csv", str(tmp_path / "csv"), option,
                          str(tmp_path / where))
    assert code == 2 and out == "" and named in err and option in err, err
    assert not (tmp_path / "csv").exists(), "an export written before the refusal"
    assert (tmp_path / "file.txt").read_text() == "mine"


@pytest.mark.parametrize(("outputs", "named"), [
    (("--tlog", "{log}"), "--tlog {log}: is the log being read"),
    (("--repair", "{log}"), "--repair {log}: is the log being read"),
    (("--repair", "{truth}", "--truth", "{truth}"), "is the truth log being read"),
    (("--tlog", "{dir}/x", "--repair", "{dir}/./x"), "--tlog and --repair name the same file"),
    (("--tlog", "{dir}/csv/setpoint.csv"), "is in the --csv folder, where that export writes"),
    (("--repair", "{dir}/p/paths.png", "--plots", "{dir}/p"), "is in the --plots folder"),
])
def test_cli_no_output_overwrites_a_log_or_another_output(tmp_path, outputs, named) -> None:
    log, truth = tmp_path / "session.mcap", tmp_path / "truth.mcap"
    log.write_bytes(SESSION.read_bytes())
    truth.write_bytes(TRUTH.read_bytes())
    for folder in ("csv", "p"):  # an earlier export's folders
        (tmp_path / folder).mkdir()
    fill = {"log": str(log), "truth": str(truth), "dir": str(tmp_path)}
    args = [a.format(**fill) for a in outputs]
    code, out, err = _run(str(log), "--csv", str(tmp_path / "csv"), *args)
    assert code == 2 and out == "" and named.format(**fill) in err, err
    assert log.read_bytes() == SESSION.read_bytes()
    assert truth.read_bytes() == TRUTH.read_bytes()
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == [
        "csv", "p", "session.mcap", "truth.mcap"]


def test_run_review_takes_a_namespace_from_add_review_arguments(tmp_path) -> None:
    parser = argparse.ArgumentParser()
    add_review_arguments(parser)
    ns = parser.parse_args([str(SESSION), "--csv", str(tmp_path / "csv")])
    with contextlib.redirect_stdout(io.StringIO()):
        assert run_review(ns) == 0
    assert (tmp_path / "csv" / "setpoint.csv").exists()


def test_review_of_a_cut_file_shows_the_banner(tmp_path) -> None:
    blob = SESSION.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(blob[: len(blob) // 2])
    code, out, _ = _run(str(cut))
    assert code == 0
    assert out.startswith("!! not closed cleanly: ")
    rec = open_recording(cut)
    assert 0 < rec.message_count < open_recording(SESSION).message_count


def test_reading_only_the_session_topics_gives_the_same_summary(data) -> None:
    from companion.review.session_data import SESSION_TOPICS  # noqa: PLC0415

    rec = open_recording(SESSION, SESSION_TOPICS)
    assert "/tf" in rec.channels and "/tf" not in rec.messages  # counted, not kept
    assert_same(summarize(load_session(rec, open_recording(TRUTH))), summarize(data))


def test_a_folder_made_for_one_export_is_removed_when_the_next_cannot_be(tmp_path) -> None:
    # a dangling link passes the checks (nothing is there) but cannot be made a folder
    (tmp_path / "plots").symlink_to(tmp_path / "nowhere")
    code, out, err = _run(str(SESSION), "--csv", str(tmp_path / "new" / "csv"), "--plots",
                          str(tmp_path / "plots"))
    assert code == 2 and out == "" and "--plots" in err and "cannot create" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plots"]  # no new/csv left


def test_a_folder_name_too_long_is_refused_before_any_folder_is_made(tmp_path) -> None:
    # the --plots folder under the --csv one, its own name too long for the file system:
    # refused by the checks, so neither folder nor any parent is made
    long = "x" * 300
    code, _out, err = _run(str(SESSION), "--csv", str(tmp_path / "q" / "csv"), "--plots",
                           str(tmp_path / "q" / "csv" / "sub" / long))
    assert code == 2 and err.count("\n") == 1, err
    assert "--plots" in err and "300 bytes long, over the limit" in err, err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("outputs", [
    ("--csv", "{dir}/cs4", "--repair", "{dir}/cs4"),
    ("--tlog", "{dir}/cs5", "--csv", "{dir}/cs5"),
    ("--plots", "{dir}/pl6", "--tlog", "{dir}/./pl6"),
    ("--csv", "{dir}/out/csv", "--tlog", "{dir}/out"),  # a folder above the --csv one
])
def test_a_file_output_naming_a_folder_output_is_refused_before_anything_is_made(
        tmp_path, outputs) -> None:
    # the folder does not exist yet, so no output check alone sees a folder there
    code, out, err = _run(str(SESSION), *(a.format(dir=tmp_path) for a in outputs))
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert outputs[0] in err and outputs[2] in err, err
    assert list(tmp_path.iterdir()) == [], "made before the refusal"


@pytest.mark.parametrize("exists", [False, True])
def test_csv_and_plots_in_one_folder_are_refused_before_anything_is_written(
        tmp_path, exists) -> None:
    if exists:
        (tmp_path / "pl7").mkdir()
    code, out, err = _run(str(SESSION), "--plots", str(tmp_path / "pl7"), "--csv",
                          str(tmp_path / "." / "pl7"))
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert "--csv and --plots name the same folder" in err, err
    assert [p.name for p in tmp_path.rglob("*")] == (["pl7"] if exists else [])


class _DiskFullAfter:
    """``os`` for companion.atomic_write: files opened after the first ``files_ok`` take
    no byte (their write raises ENOSPC, as a full disk's does)."""

    def __init__(self, files_ok: int) -> None:
        self.files_ok = files_ok

    def __getattr__(self, name: str) -> Any:
        return getattr(os, name)

    def fdopen(self, fd: int, mode: str) -> Any:
        f = os.fdopen(fd, mode)
        self.files_ok -= 1
        return f if self.files_ok >= 0 else _FullFile(f)


class _FullFile:
    """The file, but every write raises ENOSPC (the rest, for a text wrapper, is the file's)."""

    def __init__(self, f: Any) -> None:
        self.f = f

    def __getattr__(self, name: str) -> Any:
        return getattr(self.f, name)

    def __enter__(self) -> _FullFile:
        return self

    def __exit__(self, *exc: object) -> None:
        self.f.close()

    def write(self, data: bytes) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize(("option", "target", "files_ok"), [
    ("--csv", "csv", 4),
    ("--csv", "old", 4),  # an earlier export's folder: its files are left as they were
    ("--plots", "plots", 2),
    ("--tlog", "x.tlog", 0),
    ("--repair", "r.mcap", 0),
])
def test_a_full_disk_names_the_option_and_file_and_leaves_no_part_of_the_export(
        tmp_path, monkeypatch, option, target, files_ok) -> None:
    named = f"{target}/" if option in {"--csv", "--plots"} else target  # a file in it
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "setpoint.csv").write_text("old")
    monkeypatch.setattr(atomic_write, "os", _DiskFullAfter(files_ok))
    code, out, err = _run(str(SESSION), option, str(tmp_path / target))
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert f"{option} {tmp_path / named}" in err, err
    assert err.endswith(": cannot write (No space left on device)\n"), err
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == [
        "old", "old/setpoint.csv"]
    assert (tmp_path / "old" / "setpoint.csv").read_text() == "old"


def test_a_file_too_short_for_a_record_says_so_without_internal_names(tmp_path) -> None:
    tiny = tmp_path / "tiny.mcap"
    tiny.write_bytes(SESSION.read_bytes()[:20])  # the magic and part of the header record
    code, out, err = _run(str(tiny))
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert "file ends inside record 0x01" in err and "Error" not in err, err


def test_a_truth_log_of_another_session_is_refused(tmp_path) -> None:
    # the golden truth log's outcome, logged an hour after the session ended: another run's
    from sitl_sim.truth_log import TruthLog  # noqa: PLC0415

    session = open_recording(SESSION)
    outcome = open_recording(TRUTH).json("/truth/outcome")[-1]
    for name, shift_ns in (("later.mcap", 3_600_000_000_000), ("near.mcap", 20_000_000_000)):
        log = TruthLog.open(tmp_path / name, "")
        log.outcome(outcome["result"], time_s=outcome["time_s"],
                    log_time_ns=session.end_ns + shift_ns)
        log.close()
    code, out, err = _run(str(SESSION), "--truth", str(tmp_path / "later.mcap"))
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert f"--truth {tmp_path / 'later.mcap'}: not of this session: logged " in err, err
    # within the clocks' slack of the session: taken as its own
    code, out, err = _run(str(SESSION), "--truth", str(tmp_path / "near.mcap"))
    assert code == 0 and "(from truth)" in out, err


@pytest.mark.parametrize("content", [None, b"not an mcap file at all"])
def test_an_unreadable_truth_log_names_truth(tmp_path, content) -> None:
    truth = tmp_path / "missing.mcap"
    if content is not None:
        truth.write_bytes(content)
    code, out, err = _run(str(SESSION), "--truth", str(truth))
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert f"--truth {truth}: " in err, err


def _one_topic_log(path: Path, topic: str, encoding: str, data: bytes) -> Path:
    from mcap.writer import Writer  # noqa: PLC0415

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        schema = w.register_schema(name="x", encoding="jsonschema" if encoding == "json"
                                   else "protobuf", data=b"{}")
        channel = w.register_channel(topic=topic, message_encoding=encoding,
                                     schema_id=schema)
        w.add_message(channel_id=channel, log_time=1, data=data, publish_time=0)
        w.finish()
    return path


@pytest.mark.parametrize("case", [
    # Foxglove's own foxglove.Log in protobuf on a topic of this companion's name
    ("/log", "protobuf", b"\x08\x01\x12\x03abc", "/log: message encoding 'protobuf', not json"),
    ("/vehicle/state", "json", b"{not json", "/vehicle/state: a message is not JSON"),
    ("/link/stats", "json", b"3", "/link/stats: a message is not a JSON object"),
    ("/vehicle/state", "json", b'{"foo": 1}', "(KeyError: 't_boot_s')"),
    ("/plan", "json", b"{}", "(KeyError: 'trigger')"),
    ("/log", "json", b'{"level": "high"}', "(ValueError: invalid literal"),
])
def test_a_log_of_other_messages_on_the_session_topics_is_bad_input(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        case: tuple[str, str, bytes, str]) -> None:
    # each ended in a traceback (exit 1): JSONDecodeError, KeyError, ValueError, TypeError
    topic, encoding, data, why = case
    log = _one_topic_log(tmp_path / "other.mcap", topic, encoding, data)
    assert review_main([str(log)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"companion review: {log}: "), err
    assert why in err, err


def test_topics_that_map_to_one_csv_name_each_get_a_file(tmp_path: Path) -> None:
    # /vehicle/state and /vehicle_state were both vehicle_state.csv: one was lost, silently
    from mcap.writer import Writer  # noqa: PLC0415

    from companion.review.export import csv_tables  # noqa: PLC0415

    path = tmp_path / "two.mcap"
    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        schema = w.register_schema(name="x", encoding="jsonschema", data=b"{}")
        for i, topic in enumerate(("/vehicle/state", "/vehicle_state", "/a\0b")):
            channel = w.register_channel(topic=topic, message_encoding="json",
                                         schema_id=schema)
            w.add_message(channel_id=channel, log_time=1, data=json.dumps({"i": i}).encode(),
                          publish_time=0)
        w.finish()
    tables = csv_tables(open_recording(path))
    assert sorted(tables) == ["a_b.csv", "vehicle_state.csv", "vehicle_state_2.csv"]


def test_a_ctrl_c_while_the_plots_are_drawn_leaves_no_folder_the_review_made(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # it left the empty plots folder it had made
    from companion.review import plots  # noqa: PLC0415

    def interrupted(*_a: object) -> list[Path]:
        raise KeyboardInterrupt

    monkeypatch.setattr(plots, "save_plots", interrupted)
    out = tmp_path / "a" / "p"
    with pytest.raises(KeyboardInterrupt):
        review_main([str(SESSION), "--plots", str(out)])
    assert not (tmp_path / "a").exists()
