"""Loop-test helpers for the daemon: ``companion run`` and ``sitl_sim`` as two processes on
127.0.0.1 (the daemon listens, the emulator sends to it), both always stopped."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from tests.sitl.emulator_harness import ROOT, VEHICLE_SECTIONS, free_udp_port

SPEEDUP = 20.0

def docking_scenario(dock_north_m: float) -> str:
    """A docking run to a dock ``dock_north_m`` ahead, one no-fly zone off to the side."""
    return VEHICLE_SECTIONS + f"""
[start]
position = [0.0, 0.0, 8.0]
yaw_deg = 10.0
speed = 1.0
[dock]
position = [{dock_north_m}, 8.0, 10.0]
yaw_deg = 0.0
length = 1.2
mouth_radius = 0.6
throat_radius = 0.15
entrance_angle_deg = 40.0
approach_speed = 1.0
approach_length = 15.0
[current]
speed = 0.2
direction_deg = 45.0
[[no_fly]]
center = [20.0, 12.0, 8.0]
radius = 3.0
"""


SHORT = docking_scenario(45.0)  # about 35 s of vehicle time from start to mouth


def stop(proc: subprocess.Popen[bytes], timeout_s: float = 5.0) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=timeout_s)


@dataclass
class Loop:
    tmp: Path
    config: Path
    daemon: subprocess.Popen[bytes]
    port: int
    log_dir: Path
    result_path: Path
    emulator: subprocess.Popen[bytes] | None = None
    extra: list[str] = field(default_factory=list)

    def session_log(self) -> Path:
        files = sorted(self.log_dir.glob("*.mcap"))
        assert files, f"want a session log in {self.log_dir}, got none"
        return files[-1]

    def start_emulator(self, *args: str, speedup: float = SPEEDUP, url: str | None = None
                       ) -> subprocess.Popen[bytes]:
        argv = [sys.executable, "-m", "sitl_sim", str(self.config), "--mavlink",
                url or f"udpout:127.0.0.1:{self.port}", "--speedup", str(speedup),
                "--result", str(self.result_path), "--exit-on-dock", "--max-time", "300",
                *args]
        out = (self.tmp / "emulator.log").open("wb")
        self.emulator = subprocess.Popen(argv, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
        out.close()
        return self.emulator

    def wait_daemon(self, wall_s: float = 60.0) -> int:
        try:
            return self.daemon.wait(timeout=wall_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"want: the daemon to exit within {wall_s} s; got: still "
                                 f"running. Its output:\n{self.output()}") from None

    def wait_result(self, wall_s: float = 60.0) -> dict[str, Any]:
        assert self.emulator is not None
        try:
            self.emulator.wait(timeout=wall_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"want: a dock outcome within {wall_s} s; got none. "
                                 f"Daemon:\n{self.output()}") from None
        assert self.result_path.exists(), f"no result file; daemon:\n{self.output()}"
        return json.loads(self.result_path.read_text())

    def output(self) -> str:
        return (self.tmp / "daemon.log").read_text(errors="replace")[-4000:]


@contextmanager
def loop(tmp: Path, text: str, *daemon_args: str, ready_wall_s: float = 60.0,
         auto_start: bool = True, own_group: bool = False) -> Iterator[Loop]:
    """Start the daemon (``--auto-start`` unless told not to, listening on a free port) and
    wait until its session log exists; the test starts the emulator. Both are stopped on
    exit. ``own_group``: the daemon leads a process group of its own, as a shell's job does
    (a terminal's Ctrl-C is SIGINT to the group: ``os.killpg(lp.daemon.pid, ...)``); what
    is left of the group is killed on exit."""
    cfg = tmp / "scenario.toml"
    cfg.write_text(text)
    port = free_udp_port()
    log_dir = tmp / "logs"
    argv = [sys.executable, "-m", "companion", "run", str(cfg), "--connect",
            f"udpin:127.0.0.1:{port}", "--log-dir", str(log_dir),
            *(["--auto-start"] if auto_start else []), "--max-time", "300", "-v", *daemon_args]
    out = (tmp / "daemon.log").open("wb")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    daemon = subprocess.Popen(argv, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT, env=env,
                              start_new_session=own_group)
    out.close()
    lp = Loop(tmp, cfg, daemon, port, log_dir, tmp / "result.json")
    try:
        deadline = time.monotonic() + ready_wall_s
        while not list(log_dir.glob("*.mcap")) and daemon.poll() is None:
            assert time.monotonic() < deadline, f"daemon not ready:\n{lp.output()}"
            time.sleep(0.05)
        time.sleep(0.3)  # the socket is bound just after the log is created
        yield lp
    finally:
        if lp.emulator is not None:
            stop(lp.emulator)
        stop(daemon)
        if own_group:  # the planning worker too, had the daemon left it behind
            with suppress(ProcessLookupError):
                os.killpg(daemon.pid, signal.SIGKILL)


def read_topics(path: Path, *topics: str) -> dict[str, list[tuple[int, Any]]]:
    """(log time, decoded message) per topic; raw topics stay bytes."""
    out: dict[str, list[tuple[int, Any]]] = {t: [] for t in topics}
    with path.open("rb") as f:
        for _sch, ch, msg in make_reader(f).iter_messages(topics=list(topics)):
            data = msg.data if ch.message_encoding == "mavlink" else json.loads(msg.data)
            out[ch.topic].append((msg.log_time, data))
    return out


def sigterm(proc: subprocess.Popen[bytes]) -> None:
    proc.send_signal(signal.SIGTERM)
