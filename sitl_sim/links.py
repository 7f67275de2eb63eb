"""The emulator's MAVLink links: one pymavlink connection per ``--mavlink URL``.

Each link has its own stream schedule (SET_MESSAGE_INTERVAL is per link, as on ArduPilot),
non-blocking reads, the configured faults (loss, latency, blackout) and optional MAVLink 2
signing. With a key, everything sent is signed and every unsigned or badly signed frame is
rejected (except RADIO_STATUS, as ArduPilot does) and counted; the counts of rejected
commands and setpoints are kept apart.

URLs follow pymavlink: ``udpin:HOST:PORT`` binds and answers whoever sent to it last,
``udpout:HOST:PORT`` sends to that address; ``tcp:`` and ``tcpin:`` work too.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported: MAVLink 2 from the first frame

import contextlib
import logging
import socket
import time
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil

from companion import signing as companion_signing
from companion.errors import ConfigError, LinkError
from sitl_sim.faults import DelayLine, Faults
from sitl_sim.telemetry_out import StreamSchedule

log = logging.getLogger(__name__)

URL_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
MSG_ID_RADIO_STATUS = 109
GUARDED_MSG_IDS = frozenset({11, 75, 76, 84})  # SET_MODE, COMMAND_INT/LONG, setpoint
MAX_READS_PER_POLL = 500
SIGNING_REFRESH_S = 5.0  # wall seconds between outgoing timestamp refreshes
_EPOCH_2015 = 1420070400.0


def check_url(url: str) -> str:
    """A URL the emulator can open, or ``ValueError`` naming what is wrong."""
    scheme, sep, rest = url.partition(":")
    if not sep or scheme not in URL_SCHEMES:
        raise ValueError(f"--mavlink {url!r}: use one of {', '.join(URL_SCHEMES)} "
                         f"followed by :HOST:PORT")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--mavlink {url!r}: expected {scheme}:HOST:PORT")
    return url


def load_signing_key(path: str) -> bytes:
    """The 32-byte key, read by the companion's own rule (``companion.signing``: a file of
    exactly 32 bytes is the raw key, any other is a passphrase whose SHA-256 is the key),
    so that both ends derive the same key from the same file."""
    try:
        return companion_signing.load_signing_key(path)
    except companion_signing.SigningKeyError as exc:
        raise ConfigError(path, "signing_key_file", exc.problem) from exc


def _probe_bind(url: str) -> None:
    """Fail cleanly (``LinkError``) on an address a listening URL cannot bind."""
    scheme, _, rest = url.partition(":")
    if scheme not in ("udpin", "udp", "tcpin"):
        return
    host, _, port = rest.rpartition(":")
    kind = socket.SOCK_STREAM if scheme == "tcpin" else socket.SOCK_DGRAM
    with socket.socket(socket.AF_INET, kind) as probe:
        try:
            probe.bind((host, int(port)))
        except OSError as exc:
            raise LinkError(f"cannot open {url}: {exc.strerror or exc}") from exc


@dataclass(slots=True)
class LinkCounters:
    received: int = 0
    sent: int = 0
    bad_data: int = 0
    rejected_unsigned: int = 0
    rejected_guarded: int = 0  # of those: commands, mode changes and setpoints

    def as_dict(self) -> dict[str, int]:
        return {k: getattr(self, k) for k in self.__slots__}


class Link:
    """One MAVLink endpoint of the emulated autopilot."""

    def __init__(self, url: str, *, system_id: int, component_id: int, faults: Faults,
                 signing_key: bytes | None = None) -> None:
        self.url = check_url(url)
        _probe_bind(url)
        try:
            self.conn: Any = mavutil.mavlink_connection(
                url, source_system=system_id, source_component=component_id,
                robust_parsing=True, autoreconnect=True,
                retries=0)  # a refused tcp: one try and our one-line error, no "sleeping" noise
        except OSError as exc:
            raise LinkError(f"cannot open {url}: {exc}") from exc
        self.mav: Any = self.conn.mav
        self.schedule = StreamSchedule()
        self.faults = faults
        self.counters = LinkCounters()
        self._in = DelayLine[Any](faults.config.latency_s)
        self._out = DelayLine[bytes](faults.config.latency_s)
        self._signed = signing_key is not None
        self._last_refresh_wall = time.monotonic()
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True,
                                    allow_unsigned_callback=self._allow_unsigned)

    # ------------------------------------------------------------------ signing
    def _allow_unsigned(self, _mav: Any, msg_id: int) -> bool:
        if msg_id == MSG_ID_RADIO_STATUS:
            return True
        self.counters.rejected_unsigned += 1
        if msg_id in GUARDED_MSG_IDS:
            self.counters.rejected_guarded += 1
        return False

    def _refresh_signing(self) -> None:
        wall = time.monotonic()
        if not self._signed or wall - self._last_refresh_wall < SIGNING_REFRESH_S:
            return
        self._last_refresh_wall = wall
        now_10us = int((time.time() - _EPOCH_2015) * 1e5)
        self.mav.signing.timestamp = max(self.mav.signing.timestamp, now_10us)

    # ------------------------------------------------------------------ traffic
    def poll(self, now_s: float) -> list[Any]:
        """Messages whose (delayed) arrival is due at simulated time ``now_s``."""
        for _ in range(MAX_READS_PER_POLL):
            try:
                msg = self.conn.recv_msg()
            except OSError as exc:
                log.debug("%s: receive failed: %s", self.url, exc)
                break
            if msg is None:
                break
            if msg.get_type() == "BAD_DATA":
                self.counters.bad_data += 1
                continue
            if self.faults.drop_in():
                continue
            self.counters.received += 1
            self._in.push(now_s, msg)
        return self._in.pop_due(now_s)

    def send(self, msg: Any, now_s: float) -> None:
        """Pack now (sequence numbers and signatures as the autopilot made them); faults
        decide whether and when the bytes leave."""
        self._refresh_signing()
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        if self.faults.drop_out(now_s):
            return
        if self._out.delay_s > 0.0:
            self._out.push(now_s, bytes(buf))
        else:
            self._write(bytes(buf))

    def flush(self, now_s: float) -> None:
        for buf in self._out.pop_due(now_s):
            self._write(buf)

    def _write(self, buf: bytes) -> None:
        try:
            self.conn.write(buf)
            self.counters.sent += 1
        except OSError as exc:
            log.debug("%s: send failed: %s", self.url, exc)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.conn.close()

    def stats(self) -> dict[str, Any]:
        return {"url": self.url, "signed": self._signed, **self.counters.as_dict()}
