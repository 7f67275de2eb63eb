"""Writing an output file whole or not at all: a temporary file beside it, renamed over it.

The temporary file is created with mode 0o666 less the umask, as ``open`` would create the
file itself (``tempfile.mkstemp`` makes it owner-only, and the rename kept that).
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path``: a reader sees the old file or the new one, never
    a part; nothing is left behind when the write fails."""
    target = Path(path)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        tmp.replace(target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
