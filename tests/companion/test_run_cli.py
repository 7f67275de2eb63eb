"""``companion run``'s answers to bad input and to a link it cannot open: one line, the
documented exit code, no traceback, no log started."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from contextlib import suppress
from pathlib import Path

import pytest

from companion.review.reader import open_recording
from tests.sitl.daemon_harness import read_topics
from tests.sitl.emulator_harness import free_udp_port
from tests.toml_text import with_keys

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "configs" / "paper.toml"


def run(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "companion", "run", *args], cwd=cwd,
                          check=False, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})


def one_line(proc: subprocess.CompletedProcess[str]) -> str:
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.count("\n") == 1, proc.stderr
    return proc.stderr


def test_a_bad_config_is_exit_2_naming_file_and_key(tmp_path: Path) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text(PAPER.read_text().replace("surge_min = 0.5 ", "surge_min = 3.0 ", 1))
    proc = run(str(cfg), "--connect", "udpin:127.0.0.1:14999")
    assert proc.returncode == 2
    err = one_line(proc)
    assert str(cfg) in err and "surge_min" in err


def test_a_log_dir_that_is_a_file_is_exit_2_and_the_file_is_kept(tmp_path: Path) -> None:
    taken = tmp_path / "taken"
    taken.write_text("mine")
    proc = run(str(PAPER), "--connect", "udpin:127.0.0.1:14999", "--log-dir", str(taken))
    assert proc.returncode == 2
    assert "--log-dir" in one_line(proc)
    assert taken.read_text() == "mine"


@pytest.mark.parametrize("url", ["tcp:127.0.0.1:1", "/dev/no_such_serial_port",
                                 "/dev/no_such_serial_port,57600"])
def test_a_link_that_cannot_be_opened_is_exit_1_and_logged(tmp_path: Path, url: str) -> None:
    logs = tmp_path / "logs"
    proc = run(str(PAPER), "--connect", url, "--log-dir", str(logs))
    assert proc.returncode == 1
    err = one_line(proc)
    assert "cannot open MAVLink connection" in err and url in err
    # the session log is closed cleanly and says why the session ended
    (log,) = logs.glob("*.mcap")
    assert open_recording(log).clean
    said = [m["message"] for _t, m in read_topics(log, "/log")["/log"]]
    assert any("cannot open MAVLink connection" in m for m in said), said


def test_a_run_without_a_log_folder_logs_into_logs_here(tmp_path: Path) -> None:
    # every session is logged: without --log-dir, in ./logs
    proc = run(str(PAPER), "--connect", "tcp:127.0.0.1:1", cwd=tmp_path)
    assert proc.returncode == 1
    assert "cannot open MAVLink connection" in one_line(proc)
    (log,) = (tmp_path / "logs").glob("*.mcap")
    assert open_recording(log).clean


def test_a_bad_option_value_is_exit_2(tmp_path: Path) -> None:
    proc = run(str(PAPER), "--connect", "udpin:127.0.0.1:14999", "--max-time", "-5")
    assert proc.returncode == 2
    assert "--max-time" in one_line(proc)


@pytest.mark.parametrize(("url", "named"), [
    ("bogus:xyz", "port 'xyz' is not a number"),  # pymavlink's HOST:PORT, UDP in
    ("/dev/ttyACM0,fast", "positive whole baud rate, got 'fast'"),
    ("udpin:127.0.0.1:notaport", "'notaport' is not a number"),
    ("udpin:127.0.0.1:99999", "out of range"),
    ("udpout:127.0.0.1", "want udpout:HOST:PORT"),
    # a second port, and IPv6: exit 1 "unknown host" after a session log was made
    ("udpin:127.0.0.1:45008:9", "host '127.0.0.1:45008' has a ':'"),
    ("udpin:[::1]:45009", "host '[::1]' has a ':'"),
])
def test_a_malformed_connection_string_is_bad_input(tmp_path: Path, url: str, named: str
                                                   ) -> None:
    logs = tmp_path / "logs"
    proc = run(str(PAPER), "--connect", url, "--log-dir", str(logs))
    assert proc.returncode == 2, proc.stderr
    err = one_line(proc)
    assert url in err and named in err, err
    assert not logs.exists() or not any(logs.iterdir()), "a log written for bad input"


def test_a_missing_signing_key_file_is_bad_input(tmp_path: Path) -> None:
    key = tmp_path / "none.key"
    proc = run(str(PAPER), "--connect", "udpin:127.0.0.1:14999", "--signing-key", str(key))
    assert proc.returncode == 2, proc.stderr
    err = one_line(proc)
    assert str(key) in err and "cannot read" in err


def test_a_missing_signing_key_file_of_the_config_names_the_config_and_the_key(
        tmp_path: Path) -> None:
    # it said only "signing key .../sub/nokey.bin: cannot read: ...", as if an option
    (tmp_path / "sub").mkdir()
    cfg = tmp_path / "sub" / "c3.toml"
    cfg.write_text(with_keys(PAPER.read_text(), "companion", 'signing_key_file = "nokey.bin"'))
    proc = run("sub/c3.toml", "--connect", "udpin:127.0.0.1:14999", cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    err = one_line(proc)
    assert err == ("companion run: sub/c3.toml: [companion].signing_key_file: sub/nokey.bin: "
                   "cannot read: No such file or directory\n"), err


def test_a_relative_signing_key_is_read_from_the_current_folder(tmp_path: Path) -> None:
    # the option is a path as the shell gave it; only [companion].signing_key_file is
    # relative to the config's folder. A 32-byte key beside the shell, none beside the
    # config: the daemon gets past the key and waits for a vehicle until it is stopped
    (tmp_path / "here.key").write_bytes(bytes(range(32)))
    proc = subprocess.Popen(
        [sys.executable, "-m", "companion", "run", str(PAPER), "--connect",
         "udpin:127.0.0.1:14998", "--signing-key", "here.key"], cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)}, stderr=subprocess.PIPE, text=True)
    try:
        with pytest.raises(subprocess.TimeoutExpired):
            proc.wait(timeout=3.0)  # still running: the key was read
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            _out, err = proc.communicate(timeout=30.0)
        finally:
            proc.kill()
    assert proc.returncode == 0, err
    assert "signing key" not in err, err


def test_a_bad_sim_section_is_bad_input(tmp_path: Path) -> None:
    cfg = tmp_path / "scn.toml"
    cfg.write_text(PAPER.read_text() + '\n[sim]\nmax_entry_speed = "fast"\n')
    proc = run(str(cfg), "--connect", "udpin:127.0.0.1:14997")
    assert proc.returncode == 2, proc.stderr
    err = one_line(proc)
    assert str(cfg) in err and "[sim].max_entry_speed" in err, err


def _planning_worker_spawned(pid: int) -> bool:
    """Whether ``pid`` has spawned its planning worker (not just the resource tracker)."""
    for children in Path(f"/proc/{pid}/task").glob("*/children"):
        for child in children.read_text().split():
            try:
                if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                    return True
            except OSError:  # gone meanwhile
                pass
    return False


@pytest.mark.parametrize("when", ["worker starting", "waiting for the vehicle"])
def test_ctrl_c_to_the_process_group_exits_0_without_a_traceback(tmp_path: Path,
                                                                   when: str) -> None:
    # a terminal's Ctrl-C is SIGINT to the whole foreground process group, the planning
    # worker included. It starts before any telemetry, so no vehicle is needed: caught
    # while its imports run (before it could install anything), or idle once the daemon
    # waits for the vehicle. It used to die printing "Process SpawnProcess-1:" and a
    # partial traceback, or (starting) break the pool and the daemon with it
    logs = tmp_path / "logs"
    proc = subprocess.Popen(
        [sys.executable, "-m", "companion", "run", str(PAPER), "--connect",
         f"udpin:127.0.0.1:{free_udp_port()}", "--log-dir", str(logs)], cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 60.0
        if when == "worker starting":
            while not _planning_worker_spawned(proc.pid):
                assert proc.poll() is None and time.monotonic() < deadline, "no worker"
                time.sleep(0.002)
        else:
            while not list(logs.glob("*.mcap")):  # the preflight plan made, the link up
                assert proc.poll() is None and time.monotonic() < deadline, "not ready"
                time.sleep(0.02)
            time.sleep(0.5)
        os.killpg(proc.pid, signal.SIGINT)
        _out, err = proc.communicate(timeout=30.0)
    finally:
        with suppress(ProcessLookupError):  # the daemon and all it started, even on failure
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10.0)
    assert proc.returncode == 0, err
    for said in ("Traceback", "KeyboardInterrupt", "SpawnProcess"):
        assert said not in err, err
    assert err.startswith("companion run: waiting_link: started; 0 setpoints sent"), err
    assert err.count("\n") == 1, err
    (log,) = logs.glob("*.mcap")
    assert open_recording(log).clean


def test_the_last_line_says_nothing_streamed_only_when_nothing_was() -> None:
    from companion.daemon import DaemonResult  # noqa: PLC0415
    from companion.guidance import GuidanceState  # noqa: PLC0415
    from companion.run_cli import final_line  # noqa: PLC0415

    counts = {"/mavlink/in": 10, "/mavlink/out": 5, "setpoints": 0}

    def line(code: int, sent: int) -> str:
        result = DaemonResult(code, GuidanceState.FAILED, "why", None, 10, 5, sent, 0)
        return final_line(result, {**counts, "setpoints": sent})

    assert line(3, 0).startswith("companion run: no feasible plan, nothing streamed: why;")
    # the first plan infeasible, after its coast line and the hold: it said "nothing
    # streamed" with 342 setpoints sent
    assert line(3, 342).startswith("companion run: no feasible plan: why; 342 setpoints sent")
    assert line(4, 342).startswith("companion run: failed: why; 342 setpoints sent")
    # a full disk: the log's error is said, the run's own exit code kept
    full = DaemonResult(4, GuidanceState.FAILED, "why", Path("/nonexistent/s.mcap"), 10, 5,
                        3, 0, "[Errno 28] No space left on device")
    assert ("(log /nonexistent/s.mcap not written whole: [Errno 28] No space left on device, "
            "nothing of it kept)") in final_line(full, counts)
