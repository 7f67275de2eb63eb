"""Output files: whether a path can take one (checked before any work), and writing it
whole or not at all, through a temporary file beside it renamed over it.

A symlink is written through: the temporary file goes beside the file it points to and
is renamed over that one, so the link stays. An existing path that is neither a regular
file nor a folder (a FIFO, a device) is refused, never replaced: the rename would put a
regular file where ``/dev/full`` was.

The temporary file is synced to disk before the rename (a power loss leaves the old file
or the new one). It is created with mode 0o666 less the umask, as ``open`` would create the
file itself (``tempfile.mkstemp`` makes it owner-only, and the rename kept that).
"""

from __future__ import annotations

import errno
import os
import secrets
import stat
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

NOT_REGULAR = "is not a regular file"


def _is_special(path: Path) -> bool:
    """Whether ``path`` (through links) exists and is neither a regular file nor a folder."""
    try:
        mode = path.stat().st_mode
    except (FileNotFoundError, NotADirectoryError):  # nothing there (a dangling link
        return False  # too: the file it names is made), or a folder that is a file
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def _replaced(path: str | Path) -> Path:
    """The file that an output to ``path`` replaces: ``path``, or the file a link points
    to. OSError when that is a FIFO, a device or a socket."""
    target = Path(os.path.realpath(path))
    if _is_special(target):
        raise OSError(errno.EINVAL, NOT_REGULAR, str(path))
    return target


def _temp_beside(target: Path) -> Path:
    """A fresh hidden temporary name in ``target``'s folder (the rename stays in it)."""
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def _to_disk(f: BinaryIO) -> None:
    """Flush and fsync a temporary file before its rename: after a power loss the rename
    may be on disk while the data is not, and the output would come back empty."""
    f.flush()
    os.fsync(f.fileno())


@contextmanager
def atomic_output(path: str | Path) -> Iterator[BinaryIO]:
    """A binary file that becomes ``path`` when the ``with`` block ends without an error:
    a reader sees the old file or the new one, never a part; nothing is left behind when
    the block fails. A link is written through (see the module docstring)."""
    target = _replaced(path)
    tmp = _temp_beside(target)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            _to_disk(f)
        tmp.replace(target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_all_atomic(files: dict[str, tuple[str | Path, bytes]]) -> None:
    """Write several files: each to a temporary file beside it, and only when every one is
    written, each renamed over its target. A write that fails (a full disk, a place that
    takes no files) leaves every target as it was; a rename that fails (rare: an existing
    file this user may not replace) leaves the ones renamed before it. ``files`` maps a
    name for errors (an option, say) to (path, content); an OSError is re-raised naming
    that name and the target, not a temporary file, and no temporary file is left
    behind."""
    _write_then_rename([(f"{name} {Path(path)}", Path(path), data)
                        for name, (path, data) in files.items()])


Content = bytes | Callable[[BinaryIO], None]  # the bytes, or what writes them to a file


def write_set_atomic(files: Mapping[Path, Content]) -> None:
    """:func:`write_all_atomic` for a set of files with no name of their own (an export's
    files in its folder): a write that fails leaves every target as it was, a rename that
    fails (rare) the ones renamed before it; an error names the target. A content may be a
    function that writes the file (given it open, binary): one file's content is made while
    it is written, not all of them before the first."""
    _write_then_rename([(str(path), path, data) for path, data in files.items()])


def _write_then_rename(files: list[tuple[str, Path, Content]]) -> None:
    """(name for errors, target, content): every content to a temporary file, then every
    temporary renamed over its target (see :func:`write_all_atomic`). A target that is
    a folder is refused before anything is written: found at its rename, it left the
    files renamed before it (a folder ``timeline.png`` in a review's plots folder left
    four of its five figures)."""
    for name, path, _data in files:
        if Path(os.path.realpath(path)).is_dir():
            raise OSError(errno.EISDIR, f"{name}: cannot replace (Is a directory)")
    temps: list[tuple[Path, Path]] = []
    try:
        for name, path, data in files:
            try:
                target = _replaced(path)
                tmp = _temp_beside(target)
                fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
                temps.append((tmp, target))
                with os.fdopen(fd, "wb") as f:
                    if isinstance(data, bytes):
                        f.write(data)
                    else:
                        data(f)
                    _to_disk(f)
            except OSError as exc:
                raise OSError(exc.errno, f"{name}: cannot write "
                                         f"({exc.strerror or exc})") from exc
        for (tmp, target), (name, _path, _data) in zip(temps, files, strict=True):
            try:
                tmp.replace(target)
            except OSError as exc:
                raise OSError(exc.errno, f"{name}: cannot replace "
                                         f"({exc.strerror or exc})") from exc
    except BaseException:
        for tmp, _target in temps:
            tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_output`."""
    with atomic_output(path) as f:
        f.write(text.encode("utf-8"))


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether two paths name one file (through links and relative forms)."""
    return Path(a).resolve() == Path(b).resolve()


def unusable_output_file(path: str | Path, config: str | Path | None = None) -> str:
    """Why ``path`` cannot take an output file, or '': a folder, a FIFO or a device, a
    missing or read-only folder, or the config file the run reads (``config``). A link is
    checked as the file it points to."""
    if not str(path):
        return "is empty, want a file name"
    p = Path(path)
    try:
        if p.is_dir():
            return "is a folder, want a file"
        if _is_special(p):
            return NOT_REGULAR
        folder = p.resolve().parent
        if folder.exists() and not folder.is_dir():
            return f"its folder {folder} is a file"
        if not folder.is_dir():
            return "its folder does not exist"
        if not os.access(folder, os.W_OK | os.X_OK):
            return "its folder is not writable"
        if config is not None and same_file(p, config):
            return "is the config file itself"
    except OSError as exc:  # a name too long, a loop of links
        return f"cannot be used ({exc.strerror or exc})"
    return ""


def unusable_output_folder(path: str | Path) -> str:
    """Why ``path`` cannot be (or be created as) a folder of output files, or ''."""
    if not str(path):  # not the current folder, which is what Path makes of it
        return "is empty, want a folder name"
    p = Path(path).absolute()
    try:
        if p.exists():
            if not p.is_dir():
                return "is a file, want a folder"
            return "" if os.access(p, os.W_OK | os.X_OK) else "is not writable"
        above = p.parent
        while not above.exists():
            above = above.parent
        if not above.is_dir():
            return f"cannot be created: {above} is a file"
        if not os.access(above, os.W_OK | os.X_OK):
            return f"cannot be created: {above} is not writable"
        longest = max(len(part.encode()) for part in p.relative_to(above).parts)
        if longest > os.pathconf(above, "PC_NAME_MAX"):
            return f"cannot be created: a name in it is {longest} bytes long, over the limit"
    except OSError as exc:  # a name too long, a loop of links
        return f"cannot be used ({exc.strerror or exc})"
    return ""
