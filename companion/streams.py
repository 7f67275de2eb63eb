"""Telemetry rates the guidance needs: request them and re-request them when they fall.

A ground station or router that sends REQUEST_DATA_STREAM resets the autopilot's message
intervals; so does a reboot. :class:`StreamKeeper` measures each stream's rate
over the last ``window_s`` of vehicle time and asks for SET_MESSAGE_INTERVAL again when it
falls below ``min_fraction`` of the request (at most once every ``rerequest_interval_s`` of
vehicle time per stream). When no vehicle time flows at all it re-requests every stream
each ``stale_rerequest_interval_s`` of wall time. No I/O and no clock of its own.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class StreamRequest:
    """A message the link asks the autopilot for, at ``rate_hz`` of vehicle time."""

    message_id: int
    message_name: str
    rate_hz: float

    @property
    def interval_us(self) -> int:
        return round(1e6 / self.rate_hz)


DEFAULT_STREAMS: tuple[StreamRequest, ...] = (
    StreamRequest(30, "ATTITUDE", 20.0),
    StreamRequest(32, "LOCAL_POSITION_NED", 20.0),
    StreamRequest(2, "SYSTEM_TIME", 2.0),
    # not LANDING_TARGET: a sensor component sends it when it sees the dock, and ArduPilot,
    # asked for it, answers FAILED with "No ap_message for mavlink id (149)" each time
)


@dataclass(frozen=True, slots=True)
class StreamPolicy:
    """Re-request thresholds (vehicle seconds unless named wall)."""

    window_s: float = 3.0
    min_fraction: float = 0.5
    rerequest_interval_s: float = 5.0
    stale_rerequest_interval_s: float = 5.0


class _Stream:
    __slots__ = ("last_request_t", "request", "times")

    def __init__(self, request: StreamRequest) -> None:
        self.request = request
        self.times: deque[float] = deque()
        self.last_request_t: float | None = None


class StreamKeeper:
    """Decides when to (re)send SET_MESSAGE_INTERVAL for each stream."""

    def __init__(
        self, streams: tuple[StreamRequest, ...] = DEFAULT_STREAMS,
        policy: StreamPolicy | None = None,
    ) -> None:
        self.policy = policy or StreamPolicy()
        self._streams = {s.message_name: _Stream(s) for s in streams}
        self._initial_done = False
        self._last_all_wall_ns: int | None = None
        self.rerequests = 0

    def reset(self) -> None:
        """Start over (new vehicle identity or a reboot): everything is requested again."""
        for s in self._streams.values():
            s.times.clear()
            s.last_request_t = None
        self._initial_done = False
        self._last_all_wall_ns = None

    def observe(self, message_name: str, t_boot_s: float) -> None:
        """Count one accepted sample of a stream at its vehicle time."""
        s = self._streams.get(message_name)
        if s is None:
            return
        if s.times and t_boot_s < s.times[-1]:
            s.times.clear()
        s.times.append(t_boot_s)
        self._trim(s, t_boot_s)

    def _trim(self, s: _Stream, now_t: float) -> None:
        start = now_t - self.policy.window_s
        while s.times and s.times[0] <= start:
            s.times.popleft()

    def rate_hz(self, message_name: str, vehicle_t_s: float) -> float:
        """Observed rate over the last window of vehicle time."""
        s = self._streams[message_name]
        self._trim(s, vehicle_t_s)
        return len(s.times) / self.policy.window_s

    def rates_hz(self, vehicle_t_s: float | None) -> tuple[tuple[str, float], ...]:
        if vehicle_t_s is None:
            return tuple((name, 0.0) for name in self._streams)
        return tuple((name, self.rate_hz(name, vehicle_t_s)) for name in self._streams)

    def due(self, vehicle_t_s: float | None, wall_ns: int) -> list[StreamRequest]:
        """Streams to request now. ``vehicle_t_s`` is None while vehicle time is stale."""
        pol = self.policy
        if not self._initial_done or vehicle_t_s is None:
            stale_ns = int(pol.stale_rerequest_interval_s * 1e9)
            if self._initial_done and self._last_all_wall_ns is not None and (
                wall_ns - self._last_all_wall_ns < stale_ns
            ):
                return []
            if self._initial_done:
                self.rerequests += 1
            self._initial_done = True
            self._last_all_wall_ns = wall_ns
            for s in self._streams.values():
                s.last_request_t = vehicle_t_s
            return [s.request for s in self._streams.values()]
        out = []
        for s in self._streams.values():
            if s.last_request_t is None or vehicle_t_s < s.last_request_t:
                s.last_request_t = vehicle_t_s  # warm-up starts with vehicle time
                continue
            since = vehicle_t_s - s.last_request_t
            if since < max(pol.window_s, pol.rerequest_interval_s):
                continue
            if self.rate_hz(s.request.message_name, vehicle_t_s) < (
                pol.min_fraction * s.request.rate_hz
            ):
                s.last_request_t = vehicle_t_s
                self.rerequests += 1
                out.append(s.request)
        return out
