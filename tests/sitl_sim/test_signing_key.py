"""The emulator reads a signing key file by the companion's rule, so both ends agree."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

from companion.errors import ConfigError
from companion.signing import load_signing_key as companion_key
from sitl_sim.links import load_signing_key as emulator_key


def test_a_32_byte_file_is_the_raw_key_at_both_ends(tmp_path: Path) -> None:
    raw = bytes(range(32))
    f = tmp_path / "key.bin"
    f.write_bytes(raw)
    assert emulator_key(str(f)) == companion_key(f) == raw


def test_a_passphrase_file_is_hashed_at_both_ends(tmp_path: Path) -> None:
    f = tmp_path / "key.txt"
    f.write_text("  dock at dawn\n")
    want = hashlib.sha256(b"dock at dawn").digest()
    assert emulator_key(str(f)) == companion_key(f) == want


@pytest.mark.parametrize("content", [b"", b"\n  \n", b"\xff\xfe\x00bad"])
def test_an_unusable_key_file_is_a_config_error_naming_the_key(tmp_path: Path,
                                                               content: bytes) -> None:
    f = tmp_path / "key"
    f.write_bytes(content)
    with pytest.raises(ConfigError, match="signing_key_file"):
        emulator_key(str(f))
