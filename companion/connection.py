"""Open a pymavlink connection from a URL, with one-line :class:`LinkError` messages, and
the companion's :class:`~companion.link.Link` on it (:func:`connect`)."""

from __future__ import annotations

import logging
import os
import socket
from typing import Any

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil

from companion.errors import LinkError, LinkSettingError
from companion.identity import COMPANION_COMPONENT_ID
from companion.link import Link
from companion.signing import SigningConfig, load_signing_key

logger = logging.getLogger(__name__)

_LIVE_LINK_TYPES = (mavutil.mavudp, mavutil.mavtcp, mavutil.mavtcpin, mavutil.mavserial,
                    mavutil.mavmcast)


def serial_device(url: str) -> tuple[str, int]:
    """``DEVICE`` or ``DEVICE,BAUD`` (MAVProxy's form) -> (device, baud; 115200 when not
    given); raises :class:`LinkSettingError` for a baud rate that is not a positive integer."""
    device, sep, baud = url.partition(",")
    if not sep:
        return url, DEFAULT_BAUD
    if not (baud.isdigit() and int(baud) > 0) or not device:
        raise LinkSettingError(f"MAVLink connection {url!r}: want DEVICE or DEVICE,BAUD with "
                               f"a positive whole baud rate, got {baud!r}")
    return device, int(baud)


def open_connection(url: str, *, source_system: int, source_component: int) -> Any:
    """A live pymavlink connection (UDP, TCP, serial) speaking MAVLink 2, or LinkError."""
    _check_network_url(url)
    device, baud = (url, DEFAULT_BAUD) if ":" in url else serial_device(url)
    try:
        conn = mavutil.mavlink_connection(device, baud=baud, source_system=source_system,
                                          source_component=source_component, retries=0)
    except Exception as exc:  # pymavlink raises anything from ValueError to SerialException
        raise LinkError(f"cannot open MAVLink connection {url!r}: {exc}") from None
    if not isinstance(conn, _LIVE_LINK_TYPES):
        close_quietly(conn)
        raise LinkError(f"MAVLink connection {url!r} is not a live link (a log file?)")
    if conn.WIRE_PROTOCOL_VERSION != "2.0":
        close_quietly(conn)
        raise LinkError("pymavlink was imported before MAVLINK20=1 was set: no MAVLink 2")
    return conn


DEFAULT_BAUD = 115200  # pymavlink's, for a serial device given without one
_NETWORK_PREFIXES = ("udpin:", "udpout:", "udpbcast:", "udp:", "tcpin:", "tcp:")


def _network_address(url: str) -> tuple[str, int] | None:
    """(host, port) of ``PREFIX:HOST:PORT``, None for a serial device; raises
    :class:`LinkSettingError` for a malformed one (checked before pymavlink sees it: it
    leaks the socket on a bad one)."""
    prefix = next((p for p in _NETWORK_PREFIXES if url.startswith(p)), None)
    if prefix is None:
        if ":" not in url:  # a serial device: checked by serial_device
            serial_device(url)
            return None
        prefix = ""  # pymavlink's legacy HOST:PORT, UDP in
    host, sep, port_text = url[len(prefix):].rpartition(":")
    if not sep or not host:
        raise LinkSettingError(f"MAVLink connection {url!r}: want {prefix}HOST:PORT")
    if ":" in host:  # pymavlink's UDP and TCP links open IPv4 sockets only
        raise LinkSettingError(f"MAVLink connection {url!r}: host {host!r} has a ':': want "
                               f"{prefix}HOST:PORT with an IPv4 address or a name")
    try:
        port = int(port_text)
    except ValueError:
        raise LinkSettingError(
            f"MAVLink connection {url!r}: port {port_text!r} is not a number") from None
    if not 0 <= port <= 65535:
        raise LinkSettingError(f"MAVLink connection {url!r}: port {port} is out of range")
    return host, port


def _check_network_url(url: str) -> None:
    """The address well formed, and its host name known."""
    address = _network_address(url)
    if address is None:
        return
    host, port = address
    try:
        socket.getaddrinfo(host, port)
    except (OSError, UnicodeError) as exc:
        # a name that does not resolve may be the network's fault: a link that failed
        raise LinkError(f"MAVLink connection {url!r}: unknown host {host!r} ({exc})") from None


def check_link_settings(url: str, *, system_id: int = 0,
                        signing_key_path: str | os.PathLike[str] | None = None,
                        signing_required: bool = False) -> SigningConfig | None:
    """What :func:`connect` checks before it opens anything: the URL's form, the system id,
    the signing key (read). Raises :class:`LinkSettingError` (bad input); returns the
    signing configuration, if any."""
    if not isinstance(url, str) or not url.strip():
        raise LinkSettingError("MAVLink connection URL is empty")
    _network_address(url)
    if not 0 <= system_id <= 254:
        raise LinkSettingError(f"system id must be 1..254 (or 0 to learn it), got {system_id}")
    if signing_required and signing_key_path is None:
        raise LinkSettingError("signing is required but no signing key file was given")
    if signing_key_path is None:
        return None
    return SigningConfig(load_signing_key(signing_key_path), required=signing_required)


def close_quietly(conn: Any) -> None:
    try:
        conn.close()
    except Exception as exc:  # a half-open connection may fail to close in any way
        logger.debug("close after failed open: %s", exc)


def connect(url: str, *, system_id: int = 0, signing_key_path: str | os.PathLike[str] | None = None,
            signing_required: bool = False, **link_options: Any) -> Link:
    """Open ``url`` (a pymavlink connection string) and wrap it in a :class:`Link`.

    Raises :class:`LinkError` with a one-line message for a bad URL, a device or port that
    cannot be opened, a log file given as a link, a bad system id or a bad key file.
    """
    signing = check_link_settings(url, system_id=system_id, signing_key_path=signing_key_path,
                                  signing_required=signing_required)
    source = system_id or link_options.get("provisional_system_id", 1)
    conn = open_connection(url, source_system=source, source_component=COMPANION_COMPONENT_ID)
    try:
        return Link(conn, system_id=system_id, signing=signing, **link_options)
    except BaseException:
        close_quietly(conn)
        raise
