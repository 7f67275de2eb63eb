"""The review's events (autopilot mode and arming beside /log and the guidance states) and
the text summary's times, identities, rates and event listing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from companion.review.events import Event, collapse_copies, vehicle_events
from companion.review.reader import open_recording
from companion.review.session_data import load_session
from companion.review.summary import (
    SUMMARY_EVENT_HEAD,
    SUMMARY_EVENT_ROWS,
    render,
    summarize,
)

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
SESSION, TRUTH = GOLDEN / "session.mcap", GOLDEN / "session.truth.mcap"


@pytest.fixture(scope="module")
def summary():
    return summarize(load_session(open_recording(SESSION), open_recording(TRUTH)))


def _autopilot(events: list[dict]) -> list[tuple[float, str, str]]:
    return [(e["t_boot_s"], e["kind"], e["text"]) for e in events
            if e["kind"] in {"mode", "arming"}]


def test_the_golden_log_gives_its_initial_mode_its_arming_and_its_mode_change(summary) -> None:
    # make_golden: MANUAL and disarmed from 100.0 s, armed at 100.5 s, GUIDED at 101.0 s
    assert _autopilot(summary["events"]) == [
        (100.0, "mode", "mode MANUAL, disarmed at the log's start"),
        (100.5, "arming", "armed"),
        (101.0, "mode", "mode GUIDED (was MANUAL)")]


def test_the_json_lists_every_event_in_time_order(summary) -> None:
    events = summary["events"]
    assert [sorted(e) for e in events] == [["kind", "level", "t_boot_s", "text"]] * len(events)
    assert [e["kind"] for e in events].count("log") == summary["topics"]["/log"]["count"]
    assert [e["kind"] for e in events].count("state") == len(summary["guidance_states"])
    times = [e["t_boot_s"] for e in events]
    assert times == sorted(times)
    assert json.loads(json.dumps(events, allow_nan=False)) == events


def test_a_change_is_an_event_at_the_first_row_that_has_it(tmp_path) -> None:
    # telemetry at 2 Hz from 10 s: disarmed in MANUAL; armed at 11.0; GUIDED at 12.5;
    # MANUAL and disarmed on one row at 14.0 (a failsafe); a repeated row changes nothing
    from companion.session_log import SessionLog  # noqa: PLC0415

    rows = [(10.0, "MANUAL", False), (10.5, "MANUAL", False), (11.0, "MANUAL", True),
            (11.5, "MANUAL", True), (12.5, "GUIDED", True), (13.0, "GUIDED", True),
            (13.5, "GUIDED", True), (14.0, "MANUAL", False), (14.5, "MANUAL", False)]
    log = SessionLog.open(tmp_path, "t", "", "v", {})
    for t, mode, armed in rows:
        log.vehicle_state(t, [0.0, 0.0, 5.0], [0.0, 0.0, 0.0], 0, 0, 0, 0, mode, armed)
    log.close()
    data = load_session(open_recording(log.path))
    got = [(e.t_boot_s, e.kind, e.text) for e in data.events]
    assert got == [(10.0, "mode", "mode MANUAL, disarmed at the log's start"),
                   (11.0, "arming", "armed"),
                   (12.5, "mode", "mode GUIDED (was MANUAL)"),
                   (14.0, "arming", "disarmed"),
                   (14.0, "mode", "mode MANUAL (was GUIDED)")]


def test_no_telemetry_gives_no_autopilot_event() -> None:
    assert vehicle_events(np.zeros(0), [], np.zeros(0, bool)) == []


def test_copies_are_the_same_kind_and_text_in_a_row_within_a_second() -> None:
    verdict = [Event(50.0 + 0.4 * k, "log", 2, "Dock: docked") for k in range(3)]
    rows = collapse_copies([Event(50.1, "arming", 2, "Dock: docked"), *verdict,
                            Event(52.0, "log", 2, "Dock: docked")])
    assert [(e.t_boot_s, e.kind, n) for e, n in rows] == [
        (50.0, "log", 1), (50.1, "arming", 1), (50.4, "log", 2), (52.0, "log", 1)]


def test_the_text_gives_start_and_end_identities_and_rates_per_host_second(summary) -> None:
    lines = render(summary).splitlines()
    assert lines[1].startswith("start 2026-01-02T03:04:05.000Z  end 2026-01-02T03:06:00.600Z"
                               "  duration 115.6 s"), lines[1]
    assert "identities: vehicle 1:1, companion 1:191" in lines
    messages = " ".join(ln for ln in lines if ln.startswith(("messages", "  /")))
    assert messages.startswith("messages (count, rate per host second): ")
    for topic in ("/vehicle/state 1157 (10.01/s)", "/setpoint 559 (4.84/s)", "/log 5 (0.04/s)"):
        assert topic in messages, messages


def test_the_text_has_no_identities_line_without_identities(summary) -> None:
    assert not any(ln.startswith("identities") for ln in render(
        {**summary, "identities": {}}).splitlines())


def test_the_text_lists_the_events_on_the_vehicle_clock(summary) -> None:
    lines = render(summary).splitlines()
    at = lines.index("events (15, on the vehicle clock):")
    listed = lines[at + 1:]
    assert listed[:3] == ["    100.0 s  mode    mode MANUAL, disarmed at the log's start",
                          "    100.0 s  state   idle -> waiting: session start",
                          "    100.5 s  arming  armed"]
    assert "    101.0 s  mode    mode GUIDED (was MANUAL)" in listed
    # 15 events, one row each: past the rows listed, the first 6 and the last 7 around a
    # count of the other 2 (the end, how the session ended, was cut off)
    assert len(listed) == SUMMARY_EVENT_ROWS
    assert listed[SUMMARY_EVENT_HEAD] == "  ... 2 more (all in --json)"
    last = summary["events"][-1]
    assert listed[-1].endswith(f"{last['kind']:<6}  {last['text']}"), listed[-1]


def test_a_long_event_list_is_cut_to_a_screen_with_copies_once(summary) -> None:
    many = [{"t_boot_s": float(k), "kind": "log", "level": 2, "text": f"event {k}"}
            for k in range(40)]
    verdict = [{"t_boot_s": 0.5 + 0.1 * k, "kind": "log", "level": 2, "text": "Dock: docked"}
               for k in range(3)]
    lines = render({**summary, "events": sorted(many + verdict,
                                                key=lambda e: e["t_boot_s"])}).splitlines()
    at = lines.index("events (43, on the vehicle clock):")
    listed = lines[at + 1:]
    assert len(listed) == SUMMARY_EVENT_ROWS
    assert listed[1] == "      0.5 s  log     Dock: docked  (x3)"
    left_out = 41 - (SUMMARY_EVENT_ROWS - 1)
    assert listed[SUMMARY_EVENT_HEAD] == f"  ... {left_out} more (all in --json)"
    assert listed[-1] == "     39.0 s  log     event 39"


def test_an_event_off_the_vehicle_clock_lists_as_n_a(summary) -> None:
    # a /log message in a log without telemetry has no vehicle time (null in the JSON)
    lines = render({**summary, "events": [{"t_boot_s": None, "kind": "log", "level": 4,
                                           "text": "no telemetry"}]}).splitlines()
    assert lines[-1] == "      n/a    log     no telemetry"
