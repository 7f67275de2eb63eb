"""Read one MAVLink message at a time from a pymavlink connection, never blocking.

pymavlink's parser is a byte stream parser. Over UDP a garbage datagram that starts like a
frame (0xFD and a length) would make it swallow the next, valid datagrams as the rest of
that frame. A datagram is a frame boundary: whatever is left unparsed at the end of one
is discarded (reported as BAD_DATA), so each datagram starts clean. Byte streams (TCP,
serial) go through pymavlink's own reader.
"""

from __future__ import annotations

import os
from typing import Any

os.environ["MAVLINK20"] = "1"

from pymavlink import mavutil

TRUNCATED_REASON = "truncated frame at end of datagram"


class FrameReader:
    """``read()`` returns the next message (possibly BAD_DATA) or None when nothing is queued.

    Socket errors propagate as OSError (the caller counts them).
    """

    __slots__ = ("_conn", "_datagram")

    def __init__(self, connection: Any) -> None:
        self._conn = connection
        self._datagram = isinstance(connection, mavutil.mavudp)

    def read(self) -> Any | None:
        conn = self._conn
        if not self._datagram:
            return conn.recv_msg()
        mav = conn.mav
        while True:
            if mav.buf_len() > 0:
                msg = mav.parse_char(b"")
                if msg is not None:
                    return msg
                return self._discard_partial_frame()
            data = conn.recv()
            if not data:
                return None
            msg = mav.parse_char(data)
            if msg is not None:
                return msg

    def _discard_partial_frame(self) -> Any:
        mav = self._conn.mav
        rest = bytes(mav.buf[mav.buf_index:])
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavutil.mavlink.HEADER_LEN_V1 + 2
        return mavutil.mavlink.MAVLink_bad_data(rest, TRUNCATED_REASON)
