"""The session log writer: schemas, counts, NaN, crash recovery, repair."""

from __future__ import annotations

import datetime as dt
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from companion import foxglove
from companion.mcap_json import PART_ITEMS, McapJsonWriter, _parts, dumps_json, dumps_json_in_parts
from companion.review.reader import open_recording
from companion.review.repair import repair
from companion.session_log import SessionLog, session_file_name
from tests.golden.make_golden import write_synthetic_session

GOLDEN = Path(__file__).resolve().parents[1] / "golden"
FOXGLOVE_TOPICS = {"/scene": "foxglove.SceneUpdate", "/tf": "foxglove.FrameTransform",
                   "/vehicle/pose": "foxglove.PoseInFrame", "/log": "foxglove.Log"}


def validate_all(path: Path) -> int:
    """Validate every message of every JSON channel against its registered schema."""
    rec = open_recording(path)
    checked = 0
    for topic, info in rec.channels.items():
        if info.message_encoding != "json":
            assert info.schema_name == "", topic
            continue
        assert info.schema_encoding == "jsonschema", topic
        schema = json.loads(info.schema_data)
        assert schema["type"] == "object"
        validator = jsonschema.Draft202012Validator(schema)
        for data in rec.raw(topic).data:
            validator.validate(json.loads(data))
            checked += 1
    return checked


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory):
    return write_synthetic_session(tmp_path_factory.mktemp("fresh"), flight_s=30.0,
                                   telemetry_hz=20.0, setpoint_hz=10.0, deterministic=False)


def test_every_message_of_a_fresh_session_validates_against_its_schema(fresh) -> None:
    assert validate_all(fresh.session) == sum(
        n for t, n in fresh.counters.items() if not t.startswith("/mavlink"))
    assert validate_all(fresh.truth) > 0


def test_every_message_of_the_golden_files_validates_against_its_schema() -> None:
    assert validate_all(GOLDEN / "session.mcap") > 4000
    assert validate_all(GOLDEN / "session.truth.mcap") > 1000


def test_foxglove_topics_carry_foxglove_schema_names(fresh) -> None:
    rec = open_recording(fresh.session)
    for topic, name in FOXGLOVE_TOPICS.items():
        assert rec.channels[topic].schema_name == name
    assert rec.channels["/mavlink/in"].message_encoding == "mavlink"


def test_plain_reader_summary_counts_equal_the_writer_counters(fresh) -> None:
    with fresh.session.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    counts = summary.statistics.channel_message_counts
    by_topic = {c.topic: counts.get(cid, 0) for cid, c in summary.channels.items()}
    assert by_topic == fresh.counters
    assert fresh.counters["/mavlink/in"] == fresh.frames_in


def test_session_metadata_holds_config_version_and_identities(fresh) -> None:
    meta = open_recording(fresh.session).metadata["session"]
    assert meta["version"] == "0.1.0-golden"
    assert "[vehicle]" in meta["config_text"]
    assert json.loads(meta["identities"]) == {"vehicle": "1:1", "companion": "1:191"}


def test_file_is_named_by_utc_time_and_scenario(tmp_path: Path) -> None:
    utc = dt.datetime(2026, 3, 4, 5, 6, 7, tzinfo=dt.UTC)
    assert session_file_name("paper", utc) == "20260304T050607Z_paper.mcap"
    assert session_file_name("a b/../c", utc) == "20260304T050607Z_a-b-..-c.mcap"
    # a 300-character name: "File name too long" once the preflight and the link were up
    long = session_file_name("x" * 300, utc)
    assert long == f"20260304T050607Z_{'x' * 100}.mcap"
    SessionLog.open(tmp_path / "long", "x" * 300, "", "v", {}, now_utc=utc).close()
    log = SessionLog.open(tmp_path / "logs", "paper", "", "v", {}, now_utc=utc)
    again = SessionLog.open(tmp_path / "logs", "paper", "", "v", {}, now_utc=utc)
    log.close()
    again.close()
    assert log.path.name == "20260304T050607Z_paper.mcap"
    assert again.path != log.path and again.path.exists()


def test_a_session_log_never_opens_a_name_already_taken(tmp_path: Path) -> None:
    # the name was checked with exists(), then opened for writing: a name taken between the
    # two (another session in the same second), or a dangling link, which exists() calls
    # free, was written over or through. Now the file is created exclusively
    utc = dt.datetime(2026, 3, 4, 5, 6, 7, tzinfo=dt.UTC)
    logs = tmp_path / "logs"
    logs.mkdir()
    elsewhere = tmp_path / "elsewhere.mcap"
    (logs / session_file_name("paper", utc)).symlink_to(elsewhere)  # dangling
    log = SessionLog.open(logs, "paper", "", "v", {}, now_utc=utc)
    log.close()
    assert log.path.name == session_file_name("paper-1", utc)
    assert not elsewhere.exists()


def test_every_scene_message_holds_the_whole_scene(tmp_path: Path) -> None:
    # a plan's /scene held its path alone: Foxglove, seeking past the first plan, shows the
    # last /scene message before that time and lost the dock and the spheres
    log = SessionLog.open(tmp_path, "scene", "", "v", {})
    log.scene([75.0, 8.0, 10.0], 0.0, 0.0, 1.5, 0.5, 0.3, [([20.0, 12.0, 8.0], 3.0)])
    # the first plan for an estimate on the dock (no second cone); then the beacon puts the
    # dock 3 m east (logged before the first plan came back: that plan's scene keeps the
    # dock it was asked for), and the second plan goes there
    asked_for = ([75.0, 8.0, 10.0], [75.0, 11.0, 10.0])
    log.dock_estimate(0.5, asked_for[1], "landing_target")
    for shift, dock in zip((0.0, 1.0), asked_for, strict=True):
        ts = np.linspace(0.0, 10.0, 5)
        pos = np.stack([ts * 7.5, ts * 0.8 + shift, ts * 0.0 + 10.0], axis=1)
        log.plan(0.0, "initial", "feasible", "route-refine", 10.0, 75.0, 10.0, 1, 1, 0.01,
                 {}, {"t_s": ts, "position_ned_m": pos, "velocity_ned_mps": 0 * pos,
                      "yaw_rad": 0 * ts, "pitch_rad": 0 * ts, "yaw_rate_rad_s": 0 * ts,
                      "body_velocity_mps": 0 * pos}, dock_estimate_ned_m=dock)
    log.close()
    scenes = open_recording(log.path).json("/scene")
    ids = [[e["id"] for e in m["entities"]] for m in scenes]
    assert ids == [["dock", "no_fly_0"], ["dock", "no_fly_0", "planned_path"],
                   ["dock", "dock_estimate", "no_fly_0", "planned_path"]]
    last_path = scenes[-1]["entities"][-1]["lines"][0]["points"]
    assert last_path[0] == {"x": 1.0, "y": 0.0, "z": -10.0}  # the second plan's (ENU)
    dock, estimate = (scenes[-1]["entities"][k]["cylinders"][0]["pose"]["position"]
                      for k in (0, 1))
    assert (estimate["x"] - dock["x"], estimate["y"] - dock["y"]) == pytest.approx((3.0, 0.0))
    assert validate_all(log.path) == 6  # 3 scenes, 2 plans, 1 estimate


def test_nan_is_written_as_null_and_close_is_idempotent(tmp_path: Path) -> None:
    log = SessionLog.open(tmp_path, "nan", "", "v", {})
    log.vehicle_state(1.0, [1.0, math.nan, 3.0], [0, 0, math.inf], 0, 0, 0, 0, "GUIDED", True)
    log.setpoint(1.0, [0, 0, 5], [1, 0, 0], None, math.nan, None, 2496, 1)
    log.close()
    log.close()
    log.event(2.0, "info", "after close")  # dropped, never raised
    rec = open_recording(log.path)
    state = rec.json("/vehicle/state")[0]
    assert state["position_ned_m"] == [1.0, None, 3.0]
    assert state["velocity_ned_mps"][2] is None
    assert rec.json("/setpoint")[0]["yaw_rad"] is None
    assert rec.count("/log") == 0 and log.dropped() == {"/log": 1}
    assert rec.count("/vehicle/pose") == 0 and rec.count("/tf") == 0  # no place to draw
    assert validate_all(log.path) == 2  # state, setpoint


def test_dumps_json_never_emits_nan() -> None:
    text = dumps_json({"a": [math.nan, 1.0], "b": {"c": -math.inf}})
    assert json.loads(text) == {"a": [None, 1.0], "b": {"c": None}}


def test_a_large_message_is_encoded_in_pieces_to_the_same_bytes() -> None:
    # a plan's JSON in one json.dumps held the interpreter for 8 ms, and the daemon's loop
    # waited: it is encoded a slice of a long list at a time instead
    rows = np.arange(3.0 * (2 * PART_ITEMS + 7)).reshape(-1, 3) / 7.0
    message = {"t_boot_s": 1.5, "violations": {"depth": 0.0},
               "trajectory": {"t_s": rows[:, 0].tolist(), "position_ned_m": rows.tolist(),
                              "pair": (1, 2)}, "status": "feasible"}
    assert dumps_json_in_parts(message) == dumps_json(message)
    assert len(list(_parts(rows.tolist()))) == 5  # brackets and three slices
    nan = {"a": [1.0] * (PART_ITEMS + 1) + [math.nan], 2: "key not a string"}
    assert dumps_json_in_parts(nan) == dumps_json(nan)
    assert json.loads(dumps_json_in_parts(nan))["a"][-1] is None


def test_a_built_message_is_built_on_the_writer_thread(tmp_path: Path) -> None:
    w = McapJsonWriter(tmp_path / "b.mcap")
    h = w.register_json("/big", "", {})
    builders: list[str] = []

    def build() -> dict[str, object]:
        builders.append(threading.current_thread().name)
        return {"x": list(range(1000))}

    def broken() -> dict[str, object]:
        raise RuntimeError("a builder's bug")

    w.write_json_built(h, build)
    w.write_json_built(h, broken)  # costs its own message only
    w.write_json(h, {"x": [1]})
    w.finish()
    assert builders == [f"mcap-writer:{w.path.name}"]
    rec = open_recording(tmp_path / "b.mcap")
    assert [m["x"][-1] for m in rec.json("/big")] == [999, 1]
    assert w.dropped() == {"/big": 1}


def test_every_write_is_either_written_or_counted_as_dropped(tmp_path: Path) -> None:
    w = McapJsonWriter(tmp_path / "q.mcap", queue_limit=50)
    h = w.register_raw("/raw")
    for i in range(5000):
        w.write_raw(h, i.to_bytes(4, "little"))
    w.finish()
    assert w.counters()["/raw"] + w.dropped().get("/raw", 0) == 5000
    assert open_recording(tmp_path / "q.mcap").count("/raw") == w.counters()["/raw"]


def test_a_file_that_lost_messages_says_so_in_itself_and_in_the_review(
        tmp_path: Path) -> None:
    # the drops reached only the writing process's logger: the file, and so the review and
    # Foxglove, showed a log with gaps as whole
    w = McapJsonWriter(tmp_path / "d.mcap", queue_limit=0)  # every message dropped
    raw, log = w.register_raw("/raw"), w.register_raw("/other")
    for i in range(3):
        w.write_raw(raw, bytes([i]))
    w.write_raw(log, b"x")
    w.finish()
    rec = open_recording(tmp_path / "d.mcap")
    assert rec.clean and rec.message_count == 0
    assert rec.metadata["dropped"] == {"/raw": "3", "/other": "1"}
    assert rec.banner == "the writer dropped 4 messages, its queue full (/other 1, /raw 3)"
    kept = McapJsonWriter(tmp_path / "k.mcap")
    kept.write_raw(kept.register_raw("/raw"), b"x")
    kept.finish()
    whole = open_recording(tmp_path / "k.mcap")
    assert "dropped" not in whole.metadata and whole.banner == ""


def test_pose_and_transform_are_enu() -> None:
    msg = foxglove.pose_in_frame(1_500_000_000, [10.0, 20.0, 5.0], 0.0, 0.0)
    assert msg["timestamp"] == {"sec": 1, "nsec": 500_000_000}
    assert msg["pose"]["position"] == {"x": 20.0, "y": 10.0, "z": -5.0}
    tf = foxglove.frame_transform(0, [10.0, 20.0, 5.0], math.pi / 2, 0.0)
    q = tf["rotation"]
    forward = foxglove.rotate((q["x"], q["y"], q["z"], q["w"]), (1.0, 0.0, 0.0))
    assert forward == pytest.approx([1.0, 0.0, 0.0], abs=1e-12)  # NED east is ENU x


def test_the_pose_keeps_the_roll(tmp_path: Path) -> None:
    # roll was left out of /tf and /vehicle/pose: in Foxglove the vehicle never rolled
    log = SessionLog.open(tmp_path, "roll", "", "v", {})
    log.vehicle_state(1.0, [0, 0, 5], [1, 0, 0], math.radians(30.0), 0.0, 0.0, 0.0,
                      "GUIDED", True)
    log.close()
    rec = open_recording(log.path)
    for q in (rec.json("/tf")[0]["rotation"], rec.json("/vehicle/pose")[0]["pose"][
            "orientation"]):
        starboard = foxglove.rotate((q["x"], q["y"], q["z"], q["w"]), (0.0, -1.0, 0.0))
        # heading north (ENU y), starboard (east, ENU x) rolled 30 deg down
        assert starboard == pytest.approx([math.cos(math.radians(30.0)), 0.0, -0.5],
                                          abs=1e-12)


def test_dock_cone_points_along_the_dock_axis_and_narrows_to_the_throat() -> None:
    yaw, pitch = math.radians(30.0), math.radians(10.0)
    ent = foxglove.dock_entity(0, [150.0, 75.0, 10.0], yaw_rad=yaw, pitch_rad=pitch,
                               length_m=1.2, mouth_radius_m=0.6, throat_radius_m=0.15)
    cyl = ent["cylinders"][0]
    o = cyl["pose"]["orientation"]
    z_axis = foxglove.rotate((o["x"], o["y"], o["z"], o["w"]), (0.0, 0.0, 1.0))
    axis_ned = [math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw),
                -math.sin(pitch)]
    assert z_axis == pytest.approx([axis_ned[1], axis_ned[0], -axis_ned[2]], abs=1e-12)
    c = cyl["pose"]["position"]
    mouth_enu = [75.0, 150.0, -10.0]
    assert [c["x"], c["y"], c["z"]] == pytest.approx(
        [m + 0.6 * a for m, a in zip(mouth_enu, z_axis, strict=True)], abs=1e-12)
    assert cyl["top_scale"] == pytest.approx(0.25) and cyl["bottom_scale"] == 1.0


def test_killed_writer_leaves_everything_older_than_two_seconds(tmp_path: Path) -> None:
    child = Path(__file__).with_name("kill_writer_child.py")
    proc = subprocess.Popen([sys.executable, str(child), str(tmp_path)], stdout=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    # a child that falls silent would block the read below for ever: killed, it ends it
    watchdog = threading.Timer(60.0, proc.kill)
    watchdog.start()
    try:
        deadline = time.monotonic() + 20.0
        log_path = None
        assert proc.stdout is not None
        for line in proc.stdout:
            _, elapsed, log_path = line.split()
            if float(elapsed) >= 3.5 or time.monotonic() > deadline:
                break
        assert log_path is not None and time.monotonic() <= deadline, "child too slow"
        kill_ns = time.time_ns()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        watchdog.cancel()
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
        if proc.stdout is not None:
            proc.stdout.close()
    rec = open_recording(log_path)
    assert not rec.clean
    assert rec.banner.startswith(f"not closed cleanly: {rec.message_count} messages recovered")
    states = rec.json("/vehicle/state")
    index = [round(s["t_boot_s"] / 0.005) for s in states]
    assert index == list(range(len(index))), "recovered states must be a gap-free prefix"
    last_ns = int(rec.raw("/vehicle/state").log_time_ns[-1])
    assert last_ns >= kill_ns - 2_000_000_000, (
        f"lost {(kill_ns - last_ns) / 1e9:.2f} s before the kill (want < 2 s)")
    # repair: a cleanly finished copy that the plain reader opens with a summary
    out = tmp_path / "repaired.mcap"
    assert repair(rec, out) == rec.message_count
    with out.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == rec.message_count
    assert open_recording(out).metadata["session"]["scenario"] == "kill"


def test_unusable_log_dir_is_a_log_error(tmp_path: Path) -> None:
    from companion.errors import LogError  # noqa: PLC0415

    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(LogError, match="cannot create the log directory"):
        SessionLog.open(blocker / "logs", "paper", "", "v", {})


def test_truth_log_round_trip_and_outcome_needs_its_key(tmp_path: Path) -> None:
    from sitl_sim.truth_log import TruthLog  # noqa: PLC0415

    log = TruthLog.open(tmp_path / "t.mcap", "name = 'x'")
    log.state(1.0, [1, 2, 3], [0, 0, 0], 0, 0, 0, [0.1, 0, 0], yaw_rate_rad_s=0.5)
    log.current(1.0, [0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="outcome"):
        log.outcome({"sim_time_s": 3.0})
    log.outcome({"outcome": "missed", "sim_time_s": 3.0, "mouth_offset_m": 0.9})
    log.close()
    rec = open_recording(tmp_path / "t.mcap")
    assert rec.clean and rec.metadata["truth"]["scenario_text"] == "name = 'x'"
    assert rec.json("/truth/state")[0]["yaw_rate_rad_s"] == 0.5
    assert rec.json("/truth/outcome") == [{"time_s": 3.0, "result": {
        "outcome": "missed", "sim_time_s": 3.0, "mouth_offset_m": 0.9}}]
    assert validate_all(tmp_path / "t.mcap") == 3


class _FullDisk:
    """A buffered file on a full disk: writes are taken into the buffer, and every flush
    and close raises ENOSPC, as the kernel's answer comes back."""

    def __init__(self, f: object) -> None:
        self._f = f

    def write(self, data: bytes) -> int:
        return len(data)

    def flush(self) -> None:
        import errno  # noqa: PLC0415

        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    close = flush

    def __getattr__(self, name: str) -> object:
        return getattr(self._f, name)


def test_a_full_disk_from_the_start_stops_the_log_quietly_and_leaves_no_empty_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # finish() raised OSError from the file's close (the daemon ended in a traceback, exit
    # 1 instead of its own code) and left a 0-byte .mcap no reader could open
    path = tmp_path / "s.mcap"
    real_open = Path.open
    opened: list[object] = []

    def full_open(self: Path, *a: object, **k: object) -> object:
        f = real_open(self, *a, **k)  # type: ignore[call-overload]
        opened.append(f)
        return _FullDisk(f) if self == path else f

    monkeypatch.setattr(Path, "open", full_open)
    w = McapJsonWriter(path)
    h = w.register_json("/x", "x", {"type": "object"})
    w.write_json(h, {"a": 1}, 1)
    w.finish()  # no exception
    for f in opened:
        f.close()  # type: ignore[attr-defined]
    assert isinstance(w.error, OSError) and w.error.errno == 28, w.error
    assert not path.exists(), "an empty log is removed"
