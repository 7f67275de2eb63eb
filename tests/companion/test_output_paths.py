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


@pytest.mark.parametrize(("option", "want"), [
    ("--tlog", "a file name"), ("--repair", "a file name"), ("--csv", "a folder name"),
    ("--plots", "a folder name"), ("--truth", "a file name")])
def test_review_refuses_an_empty_option_value(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str],
                                              monkeypatch: pytest.MonkeyPatch, option: str,
                                              want: str) -> None:
    # each was ignored, exit 0 (an empty name is the current folder to Path)
    monkeypatch.chdir(tmp_path)
    err = one_line_error(capsys, ["review", str(SESSION), option, ""])
    assert f"{option} : is empty, want {want}" in err, err
    assert list(tmp_path.iterdir()) == []


def test_review_refuses_an_empty_log_name(capsys: pytest.CaptureFixture[str]) -> None:
    # it said ".: cannot open the log (Is a directory)"
    err = one_line_error(capsys, ["review", ""])
    assert "LOG.mcap: is empty, want a file name" in err, err


def test_montecarlo_refuses_an_empty_out(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    # the campaign wrote its files into the current folder
    from companion.montecarlo import cli as montecarlo_cli  # noqa: PLC0415

    def no_run(*_args: object, **_kwargs: object) -> list[dict[str, object]]:
        raise AssertionError("the campaign ran")

    monkeypatch.setattr(montecarlo_cli, "run_campaign", no_run)
    monkeypatch.chdir(tmp_path)
    err = one_line_error(capsys, ["montecarlo", str(PAPER), "--runs", "1", "--out", ""])
    assert "--out : is empty, want a folder name" in err, err
    assert list(tmp_path.iterdir()) == []


def test_demo_refuses_an_empty_out(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                   monkeypatch: pytest.MonkeyPatch) -> None:
    # the demo ran in the current folder and overwrote ./truth.mcap
    from companion import demo  # noqa: PLC0415

    def no_daemon(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("the demo started")

    monkeypatch.setattr(demo, "Daemon", no_daemon)
    monkeypatch.chdir(tmp_path)
    err = one_line_error(capsys, ["demo", "--out", ""])
    assert "--out : is empty, want a folder name" in err, err
    assert list(tmp_path.iterdir()) == []
