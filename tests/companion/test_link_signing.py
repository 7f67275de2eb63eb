"""MAVLink 2 signing: key files, signed output, unsigned input ignored when required."""

from __future__ import annotations

import hashlib
import pickle
from pathlib import Path

import pytest

from companion.connection import connect
from companion.errors import LinkError
from companion.link import VehicleIdentified
from companion.signing import SigningKeyError, load_signing_key
from companion.telemetry import Attitude
from tests.companion.conftest import of_type, pump

KEY = bytes(range(32))


def test_key_file_raw_bytes_or_passphrase(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    assert load_signing_key(raw) == KEY
    text = tmp_path / "pass.txt"
    text.write_text("correct horse battery staple\n")
    assert load_signing_key(text) == hashlib.sha256(b"correct horse battery staple").digest()
    empty = tmp_path / "empty.txt"
    empty.write_text(" \n")
    with pytest.raises(SigningKeyError, match="empty passphrase"):
        load_signing_key(empty)
    with pytest.raises(SigningKeyError, match="cannot read"):
        load_signing_key(tmp_path / "missing.key")
    with pytest.raises(LinkError, match="no signing key"):
        connect("udpin:127.0.0.1:0", signing_required=True)


def test_signing_required_ignores_unsigned_telemetry_and_accepts_signed(
    make_link, make_autopilot, tmp_path
):
    key_file = tmp_path / "link.key"
    key_file.write_bytes(KEY)
    link = make_link(signing_key_path=key_file, signing_required=True)
    unsigned = make_autopilot(link)
    unsigned.heartbeat()
    unsigned.attitude(1000)
    pump(link, lambda _ev: link.stats().rejected_signatures >= 2, what="2 rejected frames")
    assert not link.identified

    signed = make_autopilot(link, signing_key=KEY)
    signed.heartbeat()
    signed.attitude(2000)
    events = pump(link, lambda ev: bool(of_type(ev, Attitude)), what="signed attitude")
    assert of_type(events, VehicleIdentified)
    assert of_type(events, Attitude)[0].t_boot_s == pytest.approx(2.0)
    assert link.stats().rejected_signatures == 2

    # What the companion sends is signed with the same key (the fake verifies it).
    link.poll()
    heartbeats = [m for m in signed.drain(timeout_s=0.5) if m.get_type() == "HEARTBEAT"]
    assert heartbeats
    assert all(m.get_signed() for m in heartbeats)


def test_signing_not_required_accepts_and_counts_unsigned(make_link, make_autopilot, tmp_path):
    key_file = tmp_path / "link.txt"
    key_file.write_text("a passphrase\n")
    link = make_link(signing_key_path=key_file)
    fake = make_autopilot(link)
    fake.heartbeat()
    fake.attitude(1000)
    pump(link, lambda ev: bool(of_type(ev, Attitude)), what="unsigned attitude")
    stats = link.stats()
    assert (stats.unsigned_accepted, stats.rejected_signatures) == (2, 0)


def test_a_bad_signature_is_rejected_even_when_signing_is_not_required(
        make_link, make_autopilot, tmp_path):
    # pymavlink asks the unsigned-frame policy about badly signed frames too, and the
    # policy said yes: frames signed with a wrong key were taken (as "unsigned accepted")
    key_file = tmp_path / "link.key"
    key_file.write_bytes(KEY)
    link = make_link(signing_key_path=key_file)
    forger = make_autopilot(link, signing_key=bytes(32))
    forger.heartbeat()
    forger.attitude(1000)
    pump(link, lambda _ev: link.stats().rejected_signatures >= 2, what="2 rejected frames")
    assert not link.identified
    unsigned = make_autopilot(link)
    unsigned.heartbeat()
    unsigned.attitude(2000)
    events = pump(link, lambda ev: bool(of_type(ev, Attitude)), what="unsigned attitude")
    assert of_type(events, Attitude)[0].t_boot_s == pytest.approx(2.0)
    stats = link.stats()
    assert (stats.unsigned_accepted, stats.rejected_signatures) == (2, 2)


def test_a_key_error_crosses_a_process_boundary_unchanged(tmp_path: Path) -> None:
    # a campaign's worker sends its errors back pickled: the message came back prefixed twice
    with pytest.raises(SigningKeyError) as info:
        load_signing_key(tmp_path / "missing")
    back = pickle.loads(pickle.dumps(info.value))
    assert str(back) == str(info.value) and back.path == info.value.path
    assert back.problem == "cannot read: No such file or directory"
