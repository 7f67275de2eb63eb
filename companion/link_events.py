"""What the link reports: its events (besides telemetry samples) and its counters."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from companion.commands import CommandOutcome
from companion.decoder import DecoderStats
from companion.telemetry import TelemetrySample, VehicleState


@dataclass(frozen=True, slots=True)
class VehicleIdentified:
    """The autopilot was found: its heartbeat's source and kind."""

    system_id: int
    component_id: int
    vehicle_type: int
    autopilot: int


@dataclass(frozen=True, slots=True)
class VehicleRebooted:
    """The autopilot's boot time started again; ``t_boot_s`` is the new vehicle time."""

    t_boot_s: float
    reboots: int


LinkEvent = TelemetrySample | VehicleState | CommandOutcome | VehicleIdentified | VehicleRebooted


@dataclass(frozen=True, slots=True)
class LinkStats:
    """A snapshot of the link's counters. Rates are per second of vehicle time."""

    frames_in: int
    frames_out: int
    bytes_in: int
    bytes_out: int
    bad_data: int
    rejected_signatures: int
    unsigned_accepted: int
    unknown_messages: int
    ignored_frames: int
    read_errors: int
    heartbeats_sent: int
    setpoints_sent: int
    commands_sent: int
    interval_requests_sent: int
    dropped_telemetry: int
    decoder: DecoderStats
    messages_in_by_type: tuple[tuple[str, int], ...]
    stream_rates_hz: tuple[tuple[str, float], ...]
    vehicle_system_id: int | None
    vehicle_time_s: float | None

    @classmethod
    def from_counts(cls, c: Mapping[str, int], by_type: Mapping[str, int], *, bytes_in: int,
                    decoder: DecoderStats, stream_rates_hz: tuple[tuple[str, float], ...],
                    system_id: int | None, vehicle_time_s: float | None) -> LinkStats:
        """The snapshot from the link's named counters (a missing name counts 0)."""
        return cls(
            frames_in=c.get("frames_in", 0), frames_out=c.get("frames_out", 0),
            bytes_in=bytes_in, bytes_out=c.get("bytes_out", 0),
            bad_data=c.get("bad_data", 0), rejected_signatures=c.get("rejected_signatures", 0),
            unsigned_accepted=c.get("unsigned_accepted", 0),
            unknown_messages=c.get("unknown_messages", 0),
            ignored_frames=c.get("ignored_frames", 0), read_errors=c.get("read_errors", 0),
            heartbeats_sent=c.get("heartbeats_sent", 0),
            setpoints_sent=c.get("setpoints_sent", 0), commands_sent=c.get("commands_sent", 0),
            interval_requests_sent=c.get("interval_requests_sent", 0),
            dropped_telemetry=decoder.dropped, decoder=decoder,
            messages_in_by_type=tuple(sorted(by_type.items())),
            stream_rates_hz=stream_rates_hz, vehicle_system_id=system_id,
            vehicle_time_s=vehicle_time_s,
        )
