"""What the link reports: its events (besides telemetry samples) and its counters."""

from __future__ import annotations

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
