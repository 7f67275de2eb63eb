"""Loop-test helpers: start the emulator as a subprocess on 127.0.0.1, talk to it with plain
pymavlink, and wait on the vehicle's own time (time_boot_ms), printing want and got."""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pymavlink import mavutil

ROOT = Path(__file__).resolve().parents[2]
CLIENT_SYSTEM = 250  # not the GCS id 255, so the GCS failsafe stays out of the way
CLIENT_COMPONENT = 190
VEHICLE_SECTIONS = """
name = "loop"
[vehicle]
length = 1.6
diameter = 0.19
surge_min = 0.5
surge_max = 2.0
sway_max = 0.3
heave_max = 0.5
pitch_max_deg = 20.0
yaw_rate_max_deg = 10.0
accel_max = 0.25
depth_min = 1.0
depth_max = 100.0
"""


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def scenario_text(*, start: tuple[float, float, float] = (0.0, 0.0, 10.0), yaw_deg: float = 0.0,
                  speed: float = 0.0, dock: tuple[float, float, float] = (200.0, 0.0, 10.0),
                  dock_yaw_deg: float = 0.0, sim: str = "") -> str:
    return VEHICLE_SECTIONS + f"""
[start]
position = {list(start)}
yaw_deg = {yaw_deg}
speed = {speed}
[dock]
position = {list(dock)}
yaw_deg = {dock_yaw_deg}
length = 1.2
mouth_radius = 0.6
throat_radius = 0.15
entrance_angle_deg = 40.0
approach_speed = 1.0
approach_length = 15.0
[current]
speed = 0.0
[sim]
{sim}
"""


@contextmanager
def emulator(tmp: Path, text: str, *extra: str, links: int = 1, speedup: float = 20.0
             ) -> Iterator[tuple[subprocess.Popen[bytes], list[int]]]:
    """Run ``sitl_sim`` bound to ``links`` free UDP ports; always stopped on exit."""
    cfg = tmp / "scenario.toml"
    cfg.write_text(text)
    ports = [free_udp_port() for _ in range(links)]
    argv = [sys.executable, "-m", "sitl_sim", str(cfg), "--speedup", str(speedup), *extra]
    for p in ports:
        argv += ["--mavlink", f"udpin:127.0.0.1:{p}"]
    log = (tmp / "emulator.log").open("wb")
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    try:
        yield proc, ports
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
        log.close()


class Client:
    """A plain pymavlink peer that keeps the vehicle's time from time_boot_ms."""

    def __init__(self, url: str, signing_key: bytes | None = None) -> None:
        self.conn: Any = mavutil.mavlink_connection(
            url, source_system=CLIENT_SYSTEM, source_component=CLIENT_COMPONENT)
        # a sped-up emulator sends hundreds of frames per wall second: a deep socket buffer
        # keeps a briefly descheduled test process from losing an ACK
        self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True)
        self.vehicle_s = 0.0
        self._last_hb_s = -1.0
        self._last_hb_wall = 0.0

    @property
    def mav(self) -> Any:
        return self.conn.mav

    def close(self) -> None:
        self.conn.close()

    def heartbeat(self) -> None:
        self.mav.heartbeat_send(18, 8, 0, 0, 0)

    def recv(self, wall_timeout_s: float = 0.05) -> Any | None:
        msg = self.conn.recv_match(blocking=True, timeout=wall_timeout_s)
        if msg is None or msg.get_type() == "BAD_DATA":
            if time.monotonic() - self._last_hb_wall > 0.5:  # say hello until answered
                self._last_hb_wall = time.monotonic()
                self.heartbeat()
            return None
        t = getattr(msg, "time_boot_ms", None)
        if t is not None and msg.get_srcComponent() == 1:
            self.vehicle_s = max(self.vehicle_s, t / 1000.0)
        if self.vehicle_s - self._last_hb_s >= 1.0:
            self._last_hb_s = self.vehicle_s
            self.heartbeat()
        return msg

    def drain(self, wall_s: float = 2.0) -> None:
        """Read whatever piled up while the test was not listening (keeps vehicle time)."""
        deadline = time.monotonic() + wall_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_msg()
            if msg is None:
                return
            t = getattr(msg, "time_boot_ms", None)
            if t is not None and msg.get_srcComponent() == 1:
                self.vehicle_s = max(self.vehicle_s, t / 1000.0)

    def wait(self, want: str, predicate: Callable[[Any], bool], *, vehicle_s: float = 30.0,
             wall_s: float = 20.0, each: Callable[[], None] | None = None) -> Any:
        """The first message satisfying ``predicate`` within ``vehicle_s`` of vehicle time
        (and ``wall_s`` of wall time); fails printing what was wanted and last got."""
        start_v, deadline = self.vehicle_s, time.monotonic() + wall_s
        last: Any = None
        self.heartbeat()
        while time.monotonic() < deadline and self.vehicle_s - start_v <= vehicle_s:
            msg = self.recv()
            if each is not None:
                each()
            if msg is None:
                continue
            last = msg
            if predicate(msg):
                return msg
        raise AssertionError(f"want: {want} within {vehicle_s} s vehicle time; "
                             f"got (last): {last}; vehicle time {self.vehicle_s:.2f} s")

    def autopilot_heartbeat(self, predicate: Callable[[Any], bool] = lambda _m: True,
                            want: str = "an autopilot heartbeat", **kw: Any) -> Any:
        return self.wait(want, lambda m: m.get_type() == "HEARTBEAT"
                         and m.get_srcComponent() == 1 and m.autopilot != 8
                         and predicate(m), **kw)

    def command(self, command: int, *params: float, retries: int = 3, **kw: Any) -> Any:
        """COMMAND_LONG until its ACK, resent (confirmation + 1) after 1.5 s of vehicle time
        without one, as a ground station does."""
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        self.drain()
        for confirmation in range(retries + 1):
            self.mav.command_long_send(1, 1, command, confirmation, *p)
            try:
                return self.wait(f"COMMAND_ACK for {command}",
                                 lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                                 vehicle_s=1.5, **kw)
            except AssertionError:
                if confirmation == retries:
                    raise
        raise AssertionError("unreachable")

    def run_for(self, vehicle_s: float, each: Callable[[], None] | None = None,
                wall_s: float = 20.0) -> list[Any]:
        """Every message received during ``vehicle_s`` of vehicle time."""
        out: list[Any] = []
        end, deadline = self.vehicle_s + vehicle_s, time.monotonic() + wall_s
        while self.vehicle_s < end:
            assert time.monotonic() < deadline, (
                f"want: {vehicle_s} s of vehicle time; got {self.vehicle_s:.2f} s by wall "
                f"timeout")
            msg = self.recv()
            if each is not None:
                each()
            if msg is not None:
                out.append(msg)
        return out


@contextmanager
def client(port: int, signing_key: bytes | None = None) -> Iterator[Client]:
    c = Client(f"udpout:127.0.0.1:{port}", signing_key)
    try:
        c.autopilot_heartbeat(wall_s=15.0)
        yield c
    finally:
        c.close()
