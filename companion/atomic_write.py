"""Output files: whether a path can take one (checked before any work), and writing it
whole or not at all, through a temporary file beside it renamed over it.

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


def unusable_output_file(path: str | Path, config: str | Path | None = None) -> str:
    """Why ``path`` cannot take an output file, or '': a folder, a missing folder, or the
    config file the run reads (``config``)."""
    p = Path(path)
    if p.is_dir():
        return "is a folder, want a file"
    if not p.resolve().parent.is_dir():
        return "its folder does not exist"
    if config is not None and p.resolve() == Path(config).resolve():
        return "is the config file itself"
    return ""
