"""A tiny fake ArduSub autopilot in plain pymavlink, a fake clock, and pumping helpers."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from typing import Any

os.environ["MAVLINK20"] = "1"

import pytest
from pymavlink import mavutil

from companion.connection import connect
from companion.link import Link, LinkEvent

MANUAL = 19
GUIDED = 4


class FakeClock:
    """An injectable monotonic clock in integer nanoseconds that moves only when told."""

    def __init__(self) -> None:
        self.ns = 1_000_000_000

    def __call__(self) -> int:
        return self.ns

    def advance(self, seconds: float) -> None:
        self.ns += int(seconds * 1e9)


class FakeAutopilot:
    """Sends ArduSub-like frames (type 12, autopilot 3) to the companion's UDP port."""

    def __init__(self, port: int, system_id: int = 1, component_id: int = 1,
                 signing_key: bytes | None = None) -> None:
        self.conn = mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{port}", source_system=system_id, source_component=component_id
        )
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True, link_id=2)
        self.mav = self.conn.mav
        self.custom_mode = MANUAL
        self.armed = False
        self.sent: list[bytes] = []

    def send(self, msg: Any) -> None:
        self.mav.send(msg)
        self.sent.append(bytes(msg.get_msgbuf()))

    def heartbeat(self, *, vehicle_type: int = 12, autopilot: int = 3) -> None:
        base = 1 | (8 if self.custom_mode == GUIDED else 0) | (128 if self.armed else 0)
        self.send(self.mav.heartbeat_encode(vehicle_type, autopilot, base, self.custom_mode,
                                            4 if self.armed else 3))

    def system_time(self, t_ms: int) -> None:
        self.send(self.mav.system_time_encode(0, t_ms))

    def attitude(self, t_ms: int, yaw: float = 0.5, roll: float = 0.0) -> None:
        self.send(self.mav.attitude_encode(t_ms, roll, 0.1, yaw, 0.0, 0.0, 0.02))

    def local_position(self, t_ms: int, x: float = 1.0) -> None:
        self.send(self.mav.local_position_ned_encode(t_ms, x, 2.0, 3.0, 0.5, 0.0, 0.1))

    def ack(self, command: int, result: int, target_system: int = 1,
            target_component: int = 191) -> None:
        self.send(self.mav.command_ack_encode(command, result, 0, 0, target_system,
                                              target_component))

    def drain(self, timeout_s: float = 0.0) -> list[Any]:
        """Everything the companion has sent us so far (waiting up to ``timeout_s`` once)."""
        out = []
        if timeout_s > 0:
            self.conn.select(timeout_s)
        while True:
            msg = self.conn.recv_msg()
            if msg is None:
                return out
            if msg.get_type() != "BAD_DATA":
                out.append(msg)

    def close(self) -> None:
        self.conn.close()


def pump(link: Link, until: Callable[[list[LinkEvent]], bool], *, what: str,
         max_polls: int = 200) -> list[LinkEvent]:
    """Poll (each poll waits at most 20 ms) until ``until(events)``; fail saying what."""
    events: list[LinkEvent] = []
    for _ in range(max_polls):
        events.extend(link.poll(timeout_s=0.02))
        if until(events):
            return events
    raise AssertionError(f"want {what}; got events {[type(e).__name__ for e in events]} "
                         f"and stats {link.stats()}")


def of_type(events: list[LinkEvent], cls: type) -> list[Any]:
    return [e for e in events if isinstance(e, cls)]


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def make_link() -> Iterator[Callable[..., Link]]:
    links: list[Link] = []

    def factory(**options: Any) -> Link:
        link = connect("udpin:127.0.0.1:0", **options)
        links.append(link)
        return link

    try:
        yield factory
    finally:
        for link in links:
            link.close()


@pytest.fixture
def make_autopilot() -> Iterator[Callable[..., FakeAutopilot]]:
    fakes: list[FakeAutopilot] = []

    def factory(link: Link, **options: Any) -> FakeAutopilot:
        address = link.local_address
        assert address is not None
        fake = FakeAutopilot(address[1], **options)
        fakes.append(fake)
        return fake

    try:
        yield factory
    finally:
        for fake in fakes:
            fake.close()
