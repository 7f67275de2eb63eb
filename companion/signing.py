"""MAVLink 2 signing: the key file and the policy for unsigned frames.

Key file format: a file of exactly 32 bytes is the raw secret key. Any other file is a
passphrase: UTF-8 text with surrounding whitespace (a trailing newline) stripped, which
must not be empty; the key is SHA-256 of the passphrase's UTF-8 bytes (what MAVProxy's
``signing setup`` and most ground stations do). A passphrase of exactly 32 bytes with no
newline would read as a raw key: end passphrase files with a newline.

Policy: everything sent is signed. With ``required`` the link accepts only frames whose
signature checks; unsigned or badly signed frames arrive as BAD_DATA and are counted as
rejected. Without ``required`` unsigned frames are accepted and counted; a frame whose
signature fails is rejected either way.
"""

from __future__ import annotations

import hashlib
import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from companion.errors import LinkSettingError
from companion.input_files import UnusableInputError, read_input_bytes

logger = logging.getLogger(__name__)

KEY_LENGTH = 32
MAX_KEY_FILE_BYTES = 1 << 16  # assumed: a passphrase file is far smaller
SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01T00:00:00Z


class SigningKeyError(LinkSettingError):
    """A signing key file that cannot be used (one-line message naming the file).

    ``path`` is the file (``None`` for a key given in memory) and ``problem`` what is wrong
    with it, for a caller that names the file otherwise (a config's key)."""

    def __init__(self, problem: str, path: Path | None = None) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"signing key {path}: {problem}" if path is not None
                         else f"signing key {problem}")

    def __reduce__(self) -> tuple[type[SigningKeyError], tuple[str, Path | None]]:
        return type(self), (self.problem, self.path)  # pickled whole, across processes


def key_from_passphrase(passphrase: str) -> bytes:
    """SHA-256 of the passphrase's UTF-8 bytes."""
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def load_signing_key(path: str | os.PathLike[str]) -> bytes:
    """Read a key file (see the module docstring); raises :class:`SigningKeyError`."""
    p = Path(path)
    try:
        data = read_input_bytes(p, MAX_KEY_FILE_BYTES)
    except OSError as exc:
        raise SigningKeyError(f"cannot read: {exc.strerror or exc}", p) from None
    except UnusableInputError as exc:
        raise SigningKeyError(str(exc), p) from None
    if len(data) == KEY_LENGTH:
        logger.info("signing key %s: 32 raw bytes", p)
        return data
    try:
        passphrase = data.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise SigningKeyError(
            f"neither 32 raw bytes nor UTF-8 passphrase text ({len(data)} bytes)", p
        ) from None
    if not passphrase:
        raise SigningKeyError("empty passphrase", p)
    logger.info("signing key %s: SHA-256 of a passphrase", p)
    return key_from_passphrase(passphrase)


def signing_timestamp_now(unix_time_s: float | None = None) -> int:
    """The MAVLink signing timestamp: 10 microsecond units since 2015-01-01."""
    now = time.time() if unix_time_s is None else unix_time_s
    return max(0, int((now - SIGNING_EPOCH_UNIX_S) * 100_000))


@dataclass(frozen=True, slots=True)
class SigningConfig:
    """Signing set-up of a link: the 32-byte key and whether incoming frames must be signed.

    ``unsigned_allowed_ids``: message ids accepted unsigned even when signing is required
    (empty by default).
    """

    key: bytes
    required: bool = False
    link_id: int = 1
    unsigned_allowed_ids: frozenset[int] = frozenset()

    def __post_init__(self) -> None:
        if len(self.key) != KEY_LENGTH:
            raise SigningKeyError(f"must be {KEY_LENGTH} bytes, got {len(self.key)}")
        if not 0 <= self.link_id <= 255:
            raise LinkSettingError(f"signing link_id must be 0..255, got {self.link_id}")


def apply_signing(connection: Any, config: SigningConfig) -> None:
    """Sign everything ``connection`` sends; accept unsigned frames only as the policy says.

    pymavlink asks ``allow_unsigned_callback`` about unsigned frames and about frames whose
    signature fails (a wrong key, a replayed timestamp), with nothing to tell the two apart
    but its count of bad signatures, raised just before it asks: a frame that raised it is
    refused whatever the policy (the policy is for frames without a signature). Refused
    frames come back from the parser as BAD_DATA.
    """
    allowed, required = config.unsigned_allowed_ids, config.required
    bad_seen = [0]  # the parser's count of bad signatures at the last question

    def allow_unsigned(mav: Any, msg_id: int) -> bool:
        bad = int(mav.signing.badsig_count)
        if bad != bad_seen[0]:
            bad_seen[0] = bad
            return False
        return not required or msg_id in allowed

    connection.setup_signing(config.key, sign_outgoing=True,
                             allow_unsigned_callback=allow_unsigned, link_id=config.link_id)
