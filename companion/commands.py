"""COMMAND_LONG with retries, ACK matching and heartbeat confirmation; no I/O, no clock.

The link asks :meth:`CommandSender.due` for the commands to (re)send now and feeds back
COMMAND_ACKs and autopilot heartbeats; finished commands come out as
:class:`CommandOutcome`. Timers run on the wall clock (integer nanoseconds from a
monotonic clock, passed in), since a command is about the link, not the vehicle.

Rules (mavlink.md): an ACK is matched by its ``command`` field, so there is at most one
pending command per command id (a new one supersedes the old). No ACK within
``retry_interval_s``: resend with ``confirmation`` + 1, up to ``max_attempts`` sends.
IN_PROGRESS: keep waiting (no resend) up to ``in_progress_timeout_s``. ACCEPTED of a mode
or arming request is "will try": it is CONFIRMED only by an autopilot heartbeat that shows
the requested state, within ``confirm_timeout_s`` of the ACK (a heartbeat showing it before
any ACK also confirms).
"""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from companion.telemetry import AutopilotHeartbeat, CommandAck, MavResult, ardusub_mode_name

MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_SET_MESSAGE_INTERVAL = 511
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
ARDUPILOT_FORCE_ARM = 2989.0
ARDUPILOT_FORCE_DISARM = 21196.0


class CommandStatus(Enum):
    """How a command ended."""

    CONFIRMED = "confirmed"  # ACCEPTED and, for mode/arm, seen in a heartbeat
    ACCEPTED = "accepted"  # ACCEPTED, for commands with nothing to confirm
    REJECTED = "rejected"  # ACK with another result (see CommandOutcome.result)
    NO_ACK = "no_ack"  # max_attempts sends, no ACK
    NOT_CONFIRMED = "not_confirmed"  # ACCEPTED but no heartbeat showed it in time
    IN_PROGRESS_TIMEOUT = "in_progress_timeout"
    SUPERSEDED = "superseded"  # a newer command with the same id replaced it


@dataclass(frozen=True, slots=True)
class CommandRetryPolicy:
    """Wall-clock timers of the command sender (seconds)."""

    retry_interval_s: float = 1.0
    max_attempts: int = 5
    confirm_timeout_s: float = 3.0
    in_progress_timeout_s: float = 10.0


@dataclass(frozen=True, slots=True)
class CommandOutcome:
    """The end of one request. ``result`` is the ACK's MAV_RESULT (None without an ACK)."""

    request_id: int
    label: str
    command: int
    status: CommandStatus
    result: MavResult | int | None
    attempts: int

    @property
    def succeeded(self) -> bool:
        return self.status in (CommandStatus.CONFIRMED, CommandStatus.ACCEPTED)


@dataclass(frozen=True, slots=True)
class CommandLong:
    """One COMMAND_LONG to put on the wire (the link adds the target)."""

    command: int
    confirmation: int
    params: tuple[float, float, float, float, float, float, float]


@dataclass(slots=True)
class _Pending:
    request_id: int
    label: str
    command: int
    params: tuple[float, float, float, float, float, float, float]
    confirm: Callable[[AutopilotHeartbeat], bool] | None
    attempts: int = 0
    last_send_ns: int | None = None
    ack_result: int | None = None
    ack_ns: int | None = None
    in_progress_since_ns: int | None = None


def _params(*values: float) -> tuple[float, float, float, float, float, float, float]:
    padded = (*(float(v) for v in values), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return padded[:7]  # type: ignore[return-value]


class CommandSender:
    """Non-blocking state of the commands in flight."""

    def __init__(self, policy: CommandRetryPolicy | None = None) -> None:
        self.policy = policy or CommandRetryPolicy()
        self._pending: dict[int, _Pending] = {}
        self._ids = itertools.count(1)

    @property
    def pending_count(self) -> int:
        return len(self._pending)

    def request(
        self,
        command: int,
        params: tuple[float, ...] = (),
        *,
        label: str = "",
        confirm: Callable[[AutopilotHeartbeat], bool] | None = None,
    ) -> tuple[int, list[CommandOutcome]]:
        """Queue a command; returns its request id and the outcome of one it superseded."""
        outcomes: list[CommandOutcome] = []
        old = self._pending.pop(command, None)
        if old is not None:
            outcomes.append(self._outcome(old, CommandStatus.SUPERSEDED))
        rid = next(self._ids)
        self._pending[command] = _Pending(
            rid, label or f"command {command}", command, _params(*params), confirm
        )
        return rid, outcomes

    def request_mode(self, custom_mode: int) -> tuple[int, list[CommandOutcome]]:
        """MAV_CMD_DO_SET_MODE (custom mode), confirmed by a heartbeat in that mode."""
        mode = int(custom_mode)
        return self.request(
            MAV_CMD_DO_SET_MODE,
            (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode),
            label=f"set mode {ardusub_mode_name(mode)}",
            confirm=lambda hb: hb.custom_mode == mode,
        )

    def request_arm(self, arm: bool, *, force: bool = False) -> tuple[int, list[CommandOutcome]]:
        """MAV_CMD_COMPONENT_ARM_DISARM, confirmed by a heartbeat with that arming state."""
        magic = 0.0
        if force:
            magic = ARDUPILOT_FORCE_ARM if arm else ARDUPILOT_FORCE_DISARM
        return self.request(
            MAV_CMD_COMPONENT_ARM_DISARM,
            (1.0 if arm else 0.0, magic),
            label="arm" if arm else "disarm",
            confirm=lambda hb: hb.armed == arm,
        )

    def due(self, now_ns: int) -> list[CommandLong]:
        """Commands to send now; call often. Exhausted ones are finished by :meth:`tick`."""
        interval_ns = int(self.policy.retry_interval_s * 1e9)
        out = []
        for p in self._pending.values():
            waiting = p.ack_result is not None and p.ack_result != MavResult.IN_PROGRESS
            if waiting or p.in_progress_since_ns is not None:
                continue
            if p.last_send_ns is not None and now_ns - p.last_send_ns < interval_ns:
                continue
            if p.attempts >= self.policy.max_attempts:
                continue
            out.append(CommandLong(p.command, p.attempts, p.params))
            p.attempts += 1
            p.last_send_ns = now_ns
        return out

    def tick(self, now_ns: int) -> list[CommandOutcome]:
        """Finish commands whose time is up."""
        pol = self.policy
        done: list[CommandOutcome] = []
        for p in list(self._pending.values()):
            status = None
            if p.ack_ns is not None and p.ack_result == MavResult.ACCEPTED:
                if now_ns - p.ack_ns >= pol.confirm_timeout_s * 1e9:
                    status = CommandStatus.NOT_CONFIRMED
            elif p.in_progress_since_ns is not None:
                if now_ns - p.in_progress_since_ns >= pol.in_progress_timeout_s * 1e9:
                    status = CommandStatus.IN_PROGRESS_TIMEOUT
            elif (
                p.attempts >= pol.max_attempts
                and p.last_send_ns is not None
                and now_ns - p.last_send_ns >= pol.retry_interval_s * 1e9
            ):
                status = CommandStatus.NO_ACK
            if status is not None:
                del self._pending[p.command]
                done.append(self._outcome(p, status))
        return done

    def on_ack(self, ack: CommandAck, now_ns: int) -> list[CommandOutcome]:
        """Match an ACK (already filtered to the autopilot and to us) by command id."""
        p = self._pending.get(ack.command)
        if p is None or p.attempts == 0:
            return []
        if ack.result == MavResult.IN_PROGRESS:
            if p.in_progress_since_ns is None:
                p.in_progress_since_ns = now_ns
            return []
        p.ack_result = ack.result
        p.in_progress_since_ns = None
        if ack.result != MavResult.ACCEPTED:
            del self._pending[p.command]
            return [self._outcome(p, CommandStatus.REJECTED)]
        if p.confirm is None:
            del self._pending[p.command]
            return [self._outcome(p, CommandStatus.ACCEPTED)]
        p.ack_ns = now_ns
        return []

    def on_heartbeat(self, heartbeat: AutopilotHeartbeat) -> list[CommandOutcome]:
        """Confirm mode and arming requests that a heartbeat shows done."""
        done = []
        for p in list(self._pending.values()):
            if p.confirm is not None and p.attempts > 0 and p.confirm(heartbeat):
                del self._pending[p.command]
                done.append(self._outcome(p, CommandStatus.CONFIRMED))
        return done

    def cancel_all(self) -> None:
        """Forget every pending command (link closed)."""
        self._pending.clear()

    @staticmethod
    def _outcome(p: _Pending, status: CommandStatus) -> CommandOutcome:
        result: MavResult | int | None = p.ack_result
        if result is not None:
            with contextlib.suppress(ValueError):
                result = MavResult(result)
        return CommandOutcome(p.request_id, p.label, p.command, status, result, p.attempts)
