"""Output files written whole or not at all, with the mode a plain ``open`` would give."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from companion.atomic_write import (
    atomic_output,
    unusable_output_file,
    unusable_output_folder,
    write_all_atomic,
    write_set_atomic,
    write_text_atomic,
)


def test_the_file_gets_the_umask_mode_and_no_temporary_is_left(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        target = tmp_path / "rows.csv"
        write_text_atomic(target, "a,b\n1,2\n")
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
    finally:
        os.umask(old)
    assert target.read_text() == "a,b\n1,2\n"
    assert stat.S_IMODE(target.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode) == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plain.txt", "rows.csv"]


def test_a_failed_write_keeps_the_old_file_and_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "summary.json"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_output(target) as f:
        f.write(b"new, half")
        assert len(list(tmp_path.iterdir())) == 2  # the temporary file beside it
        raise RuntimeError("the export failed half-way")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_binary_output_replaces_the_file_whole(tmp_path: Path) -> None:
    target = tmp_path / "frames.tlog"
    target.write_bytes(b"old")
    with atomic_output(target) as f:
        f.write(b"\x00\x01")
        assert target.read_bytes() == b"old"  # not yet: a reader sees the old file
    assert target.read_bytes() == b"\x00\x01"


def test_output_file_checks_name_what_is_wrong(tmp_path: Path) -> None:
    config = tmp_path / "a.toml"
    config.write_text("")
    assert unusable_output_file(tmp_path) == "is a folder, want a file"
    assert unusable_output_file(tmp_path / "no" / "x.csv") == "its folder does not exist"
    assert unusable_output_file(tmp_path / "." / "a.toml", config) == "is the config file itself"
    assert unusable_output_file(tmp_path / "x.csv", config) == ""


def test_output_folder_checks_name_what_is_wrong(tmp_path: Path) -> None:
    a_file = tmp_path / "afile"
    a_file.write_text("")
    assert unusable_output_folder(a_file) == "is a file, want a folder"
    assert unusable_output_folder(a_file / "sub" / "deeper") == (
        f"cannot be created: {a_file} is a file")
    assert unusable_output_folder(tmp_path / "new" / "deeper") == ""
    assert unusable_output_folder(tmp_path) == ""


def _special_files(folder: Path) -> list[Path]:
    """A FIFO, and as root a character device (the numbers of /dev/null, made in
    ``folder``: nothing under /dev is touched)."""
    fifo = folder / "fifo"
    os.mkfifo(fifo)
    found = [fifo]
    if os.geteuid() == 0:
        device = folder / "chardev"
        try:
            os.mknod(device, stat.S_IFCHR | 0o600, os.makedev(1, 3))
            found.append(device)
        except OSError:  # a container without the capability: the FIFO case only
            pass
    return found


def test_a_symlink_is_written_through_and_kept(tmp_path: Path) -> None:
    # the rename replaced the link itself with a regular file
    target = tmp_path / "real" / "rows.csv"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(target)
    write_text_atomic(link, "new")
    write_all_atomic({"--csv": (link, b"newer")})
    assert link.is_symlink() and link.readlink() == target
    assert target.read_text() == "newer"
    assert sorted(p.name for p in target.parent.iterdir()) == ["rows.csv"]
    assert unusable_output_file(link) == ""


def test_a_dangling_symlink_makes_its_target(tmp_path: Path) -> None:
    link = tmp_path / "link.json"
    link.symlink_to(tmp_path / "result.json")
    write_text_atomic(link, "{}")
    assert link.is_symlink() and (tmp_path / "result.json").read_text() == "{}"


def test_a_fifo_or_device_is_refused_and_left_as_it_is(tmp_path: Path) -> None:
    # /dev/full became a regular file: every writer renamed its temporary file over it
    for special in _special_files(tmp_path):
        kind = stat.S_IFMT(special.lstat().st_mode)
        assert unusable_output_file(special) == "is not a regular file"
        with pytest.raises(OSError, match="is not a regular file"):
            write_text_atomic(special, "x")
        with pytest.raises(OSError, match=f"--csv {special}: cannot write "
                                          r"\(is not a regular file\)"):
            write_all_atomic({"--csv": (special, b"x")})
        with pytest.raises(OSError, match="is not a regular file"):
            write_set_atomic({special: b"x"})
        link = tmp_path / f"link-to-{special.name}"
        link.symlink_to(special)
        assert unusable_output_file(link) == "is not a regular file"
        with pytest.raises(OSError, match="is not a regular file"):
            write_text_atomic(link, "x")
        assert stat.S_IFMT(special.lstat().st_mode) == kind and link.is_symlink()
    assert not list(tmp_path.glob(".*")), "no temporary file left"


@pytest.mark.parametrize("writer", ["text", "set"])
def test_the_data_is_synced_to_disk_before_the_rename(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, writer: str) -> None:
    # renamed unsynced, a power loss could keep the rename and lose the data: an empty file
    target = tmp_path / "out.csv"
    target.write_text("old")
    seen: list[tuple[int, str]] = []
    real_fsync = os.fsync

    def fsync(fd: int) -> None:
        seen.append((os.fstat(fd).st_size, target.read_text()))
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    if writer == "text":
        write_text_atomic(target, "new data")
    else:
        write_set_atomic({target: b"new data"})
    assert seen == [(8, "old")], "synced whole, before it replaced the old file"
    assert target.read_text() == "new data"


def test_a_set_with_a_folder_where_a_file_goes_writes_none_of_it(tmp_path: Path) -> None:
    # found at its rename, the folder left the files renamed before it: a folder
    # timeline.png in a review's plots folder left four of its five figures
    from companion.atomic_write import write_set_atomic  # noqa: PLC0415

    (tmp_path / "b.png").mkdir()
    files = {tmp_path / "a.png": b"a", tmp_path / "b.png": b"b", tmp_path / "c.png": b"c"}
    with pytest.raises(OSError, match=r"b\.png: cannot replace \(Is a directory\)"):
        write_set_atomic(files)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.png"]
