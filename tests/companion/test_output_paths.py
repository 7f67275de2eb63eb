"""Output paths as every command takes them (``companion.atomic_write``): a symlink is
written through and kept; a FIFO or a device is refused before any work; one line, exit 2,
and the special file left as it was."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from companion.cli import main

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "configs" / "paper.toml"
SESSION = ROOT / "tests" / "golden" / "session.mcap"


def one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 2, captured.err
    assert captured.out == "" and captured.err.count("\n") == 1, captured
    return captured.err


def test_plan_writes_through_a_symlink_and_keeps_it(tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    # the link was replaced by a regular file and its target left as it was
    target = tmp_path / "real" / "plan.csv"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "plan.csv"
    link.symlink_to(target)
    assert main(["plan", str(PAPER), "--csv", str(link)]) == 0, capsys.readouterr().err
    assert link.is_symlink() and link.readlink() == target
    assert target.read_text().startswith("t,x,y,z")


@pytest.mark.parametrize("option", ["--csv", "--plot"])
def test_plan_refuses_a_fifo_before_planning(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                             option: str) -> None:
    # `--csv /dev/full` turned /dev/full into a regular file (a FIFO stands in for it here)
    fifo = tmp_path / "out.png"
    os.mkfifo(fifo)
    err = one_line_error(capsys, ["plan", str(PAPER), option, str(fifo)])
    assert f"{option} {fifo}: is not a regular file" in err, err
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["out.png"]


@pytest.mark.parametrize("option", ["--tlog", "--repair"])
def test_review_refuses_a_fifo_before_any_export(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str],
                                                 option: str) -> None:
    fifo = tmp_path / "out"
    os.mkfifo(fifo)
    err = one_line_error(capsys, ["review", str(SESSION), "--csv", str(tmp_path / "csv"),
                                  option, str(fifo)])
    assert f"{option} {fifo}: is not a regular file" in err, err
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["out"], "no export before the refusal"


@pytest.mark.parametrize("option", ["--tlog", "--repair"])
def test_review_writes_through_a_symlink_and_keeps_it(tmp_path: Path, option: str) -> None:
    target = tmp_path / "real" / "out"
    target.parent.mkdir()
    target.write_bytes(b"old")
    link = tmp_path / "out"
    link.symlink_to(target)
    assert main(["review", str(SESSION), option, str(link)]) == 0
    assert link.is_symlink() and target.stat().st_size > 1000
    assert sorted(p.name for p in target.parent.iterdir()) == ["out"]
