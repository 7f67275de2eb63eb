"""Input files a user names are read whole, and only when they are regular files of a
usable size: a FIFO hung the commands (``companion run`` then ignored Ctrl-C and SIGTERM)
and ``/dev/zero`` was read until the memory ran out."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from companion.config import load_scenario
from companion.errors import ConfigError
from companion.input_files import MAX_TEXT_BYTES, UnusableInputError, read_input_bytes
from companion.signing import SigningKeyError, load_signing_key
from sitl_sim.vehicle_params import load_vehicle_params


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "fifo"
    os.mkfifo(path)
    return path


def test_a_regular_file_is_read_whole(tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_bytes(b"x" * 10)
    assert read_input_bytes(f, 10) == b"x" * 10
    with pytest.raises(UnusableInputError, match="is 10 bytes, more than the 9"):
        read_input_bytes(f, 9)
    with pytest.raises(FileNotFoundError):
        read_input_bytes(tmp_path / "missing", 10)


def test_a_fifo_a_device_or_a_folder_is_refused_without_reading(fifo: Path,
                                                                tmp_path: Path) -> None:
    # the FIFO has no writer: opened blocking, this would hang
    with pytest.raises(UnusableInputError, match="is a FIFO, not a regular file"):
        read_input_bytes(fifo, 100)
    with pytest.raises(UnusableInputError, match="is a device, not a regular file"):
        read_input_bytes("/dev/zero", 100)
    with pytest.raises(UnusableInputError, match="is a folder, not a regular file"):
        read_input_bytes(tmp_path, 100)


def test_every_input_file_reader_refuses_a_fifo_with_one_line(fifo: Path,
                                                              tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=f"{fifo}: file: is a FIFO, not a regular file"):
        load_scenario(fifo)
    with pytest.raises(ConfigError, match="file: is a FIFO, not a regular file"):
        load_vehicle_params(fifo)
    with pytest.raises(SigningKeyError, match="is a FIFO, not a regular file"):
        load_signing_key(fifo)
    big = tmp_path / "big.toml"
    big.write_bytes(b"#" * (MAX_TEXT_BYTES + 1))
    with pytest.raises(ConfigError, match="more than the 1048576"):
        load_scenario(big)
    with pytest.raises(ConfigError, match="is an empty name"):
        load_scenario("")
