"""Reading an input file a user names (a scenario, a vehicle file, a signing key) whole,
without hanging on a FIFO or reading a device without end.

A FIFO named as a config blocked ``open`` until a writer came (``companion run`` then
ignored Ctrl-C and SIGTERM, its handlers retried the open), and ``/dev/zero`` was read until
the memory ran out. Here the file is opened without blocking, refused unless it is a regular
file, and refused above ``max_bytes`` (before a byte is read).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["MAX_TEXT_BYTES", "UnusableInputError", "read_input_bytes", "read_input_text"]

# assumed: a scenario or vehicle file larger than this is not one (100 zones take 10 KB)
MAX_TEXT_BYTES = 1 << 20


class UnusableInputError(ValueError):
    """The path names something that is not a regular file of a usable size; the message
    says what (``is a FIFO, not a regular file``)."""


_KINDS = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a device"),
          (stat.S_ISBLK, "a device"), (stat.S_ISSOCK, "a socket"))


def read_input_bytes(path: str | os.PathLike[str], max_bytes: int) -> bytes:
    """The bytes of the regular file ``path``: OSError when it cannot be opened or read,
    :class:`UnusableInputError` when it is not a regular file or is larger than
    ``max_bytes``."""
    fd = os.open(Path(path), os.O_RDONLY | os.O_NONBLOCK)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = next((name for test, name in _KINDS if test(st.st_mode)), "not a file")
            raise UnusableInputError(f"is {kind}, not a regular file")
        if st.st_size > max_bytes:
            raise UnusableInputError(f"is {st.st_size} bytes, more than the {max_bytes} "
                                     "such a file may have")
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=True) as f:
            fd = -1
            data = f.read(max_bytes + 1)
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > max_bytes:  # grew while it was read
        raise UnusableInputError(f"is more than the {max_bytes} bytes such a file may have")
    return data


def read_input_text(path: str | os.PathLike[str], max_bytes: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (a scenario, a vehicle file);
    :class:`UnusableInputError` says why not: an empty name, a file that cannot be read,
    is not regular, is too large or is not UTF-8."""
    if not os.fspath(path):
        raise UnusableInputError("is an empty name, want a file name")
    try:
        return read_input_bytes(path, max_bytes).decode("utf-8")
    except OSError as exc:
        raise UnusableInputError(f"cannot be read ({exc.strerror or exc})") from exc
    except UnicodeDecodeError as exc:
        raise UnusableInputError("is not UTF-8 text") from exc
