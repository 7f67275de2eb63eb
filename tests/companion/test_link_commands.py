"""COMMAND_LONG retries, ACK matching and heartbeat confirmation."""

from __future__ import annotations

from companion.commands import (
    CommandRetryPolicy,
    CommandSender,
    CommandStatus,
)
from companion.telemetry import AutopilotHeartbeat, CommandAck, MavResult
from tests.companion.conftest import GUIDED, of_type, pump
from tests.companion.test_link import _identify

S = 1_000_000_000


def _ack(command: int, result: int) -> CommandAck:
    return CommandAck(None, command, result, 0, 0, 1, 191)


def _hb(custom_mode: int = 19, armed: bool = False) -> AutopilotHeartbeat:
    return AutopilotHeartbeat(None, 1, 1, 12, 3, 1 | (128 if armed else 0), custom_mode, 3,
                              "X", armed, False)


def test_mode_request_over_udp_retries_after_a_dropped_command_and_confirms_by_heartbeat(
    make_link, make_autopilot, clock
):
    link = make_link(monotonic_ns=clock)
    fake = make_autopilot(link)
    _identify(link, fake)
    rid = link.request_mode(GUIDED)
    link.poll()

    def commands():
        return [m for m in fake.drain(timeout_s=0.5)
                if m.get_type() == "COMMAND_LONG" and m.command == 176]

    first = commands()  # the fake drops this one
    assert [(m.confirmation, m.param1, m.param2, m.target_system, m.target_component)
            for m in first] == [(0, 1.0, 4.0, 1, 1)]
    clock.advance(0.5)
    link.poll()
    assert commands() == []  # not yet: retry interval is 1 s of wall time
    clock.advance(0.6)
    link.poll()
    assert [m.confirmation for m in commands()] == [1]

    fake.ack(176, MavResult.ACCEPTED)
    events = pump(link, lambda ev: bool(of_type(ev, CommandAck)), what="COMMAND_ACK")
    assert not [e for e in events if hasattr(e, "status")]  # ACK alone confirms nothing
    fake.custom_mode = GUIDED
    fake.heartbeat()
    events = pump(link, lambda ev: any(hasattr(e, "status") for e in ev), what="outcome")
    outcome = next(e for e in events if hasattr(e, "status"))
    assert (outcome.request_id, outcome.status, outcome.result, outcome.attempts) == (
        rid, CommandStatus.CONFIRMED, MavResult.ACCEPTED, 2)


def test_ack_is_matched_by_command_id():
    sender = CommandSender()
    sender.request_mode(GUIDED)
    sender.request_arm(True)
    assert [c.command for c in sender.due(0)] == [176, 400]
    assert sender.on_ack(_ack(511, MavResult.DENIED), 0) == []  # no such command pending
    [outcome] = sender.on_ack(_ack(400, MavResult.DENIED), 0)
    assert (outcome.label, outcome.status, outcome.result) == (
        "arm", CommandStatus.REJECTED, MavResult.DENIED)
    assert sender.pending_count == 1


def test_no_ack_after_bounded_retries():
    sender = CommandSender(CommandRetryPolicy(retry_interval_s=1.0, max_attempts=3))
    sender.request_arm(True)
    sent = []
    for k in range(10):
        sent += [c.confirmation for c in sender.due(k * S)]
        outcomes = sender.tick(k * S)
        if outcomes:
            break
    assert sent == [0, 1, 2]
    assert [(o.status, o.attempts) for o in outcomes] == [(CommandStatus.NO_ACK, 3)]
    assert k == 3


def test_in_progress_waits_without_resending_then_times_out():
    sender = CommandSender(CommandRetryPolicy(in_progress_timeout_s=5.0))
    sender.request(31010, (1.0,), label="custom")
    assert len(sender.due(0)) == 1
    assert sender.on_ack(_ack(31010, MavResult.IN_PROGRESS), 0) == []
    assert sender.due(3 * S) == []
    assert sender.tick(4 * S) == []
    [outcome] = sender.tick(5 * S)
    assert outcome.status is CommandStatus.IN_PROGRESS_TIMEOUT


def test_accepted_but_heartbeat_never_shows_it_is_not_confirmed():
    sender = CommandSender(CommandRetryPolicy(confirm_timeout_s=3.0))
    sender.request_mode(GUIDED)
    sender.due(0)
    assert sender.on_ack(_ack(176, MavResult.ACCEPTED), 0) == []
    assert sender.on_heartbeat(_hb(custom_mode=19)) == []
    assert sender.tick(2 * S) == []
    [outcome] = sender.tick(3 * S)
    assert (outcome.status, outcome.result) == (CommandStatus.NOT_CONFIRMED, MavResult.ACCEPTED)


def test_generic_command_is_done_on_accepted_and_arm_confirmed_by_heartbeat():
    sender = CommandSender()
    sender.request(511, (30.0, 50000.0), label="interval")
    sender.request_arm(True, force=True)
    [_, arm] = sender.due(0)
    assert arm.params[:2] == (1.0, 2989.0)
    [outcome] = sender.on_ack(_ack(511, MavResult.ACCEPTED), 0)
    assert outcome.status is CommandStatus.ACCEPTED
    assert sender.on_heartbeat(_hb(armed=False)) == []
    [armed] = sender.on_heartbeat(_hb(armed=True))
    assert armed.status is CommandStatus.CONFIRMED and armed.result is None


def test_new_request_supersedes_the_pending_one():
    sender = CommandSender()
    first, _ = sender.request_mode(GUIDED)
    _, superseded = sender.request_mode(19)
    assert [(o.request_id, o.status) for o in superseded] == [(first, CommandStatus.SUPERSEDED)]


def test_ack_meant_for_another_component_is_ignored(make_link, make_autopilot, clock):
    link = make_link(monotonic_ns=clock)
    fake = make_autopilot(link)
    _identify(link, fake)
    link.request_arm(True)
    link.poll()
    fake.ack(400, MavResult.DENIED, target_component=190)  # for a ground station's request
    pump(link, lambda _ev: link.stats().ignored_frames >= 1, what="the foreign ACK ignored")
    fake.ack(400, MavResult.DENIED)
    events = pump(link, lambda ev: any(hasattr(e, "status") for e in ev), what="outcome")
    [outcome] = [e for e in events if hasattr(e, "status")]
    assert (outcome.label, outcome.status, outcome.result) == (
        "arm", CommandStatus.REJECTED, MavResult.DENIED)
