"""``companion demo``'s answers to bad input, before it starts anything: one line, exit 2."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from companion.cli import main
from tests.toml_text import with_keys

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"


@pytest.mark.parametrize(("args", "named"), [
    (["{tmp}/missing.toml"], "missing.toml"),
    (["--speedup", "0"], "--speedup"),
    (["--speedup", "1000"], "--speedup"),
    (["--out", "{tmp}/taken"], "--out"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          args: list[str], named: str) -> None:
    (tmp_path / "taken").write_text("mine")
    argv = ["demo", *(a.format(tmp=tmp_path) for a in args)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err, err
    assert (tmp_path / "taken").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"], "nothing started"


def test_a_sim_section_the_emulator_refuses_is_refused_before_anything_starts(
        tmp_path: Path) -> None:
    cfg = tmp_path / "c.toml"
    cfg.write_text(PAPER.read_text(encoding="utf-8") + "\n[sim.faults]\nloss_in = 2.0\n",
                   encoding="utf-8")
    # a subprocess in its own session: a demo that waits (the defect) is stopped, emulator too
    with subprocess.Popen([sys.executable, "-m", "companion", "demo", str(cfg), "--out",
                           str(tmp_path / "demo")], cwd=PAPER.parents[1],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          start_new_session=True) as proc:
        try:
            _out, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            _out, err = proc.communicate()
            pytest.fail(f"the demo did not end in 60 s:\n{err}")
    assert proc.returncode == 2, err
    assert err.count("\n") == 1 and str(cfg) in err and "[sim.faults].loss_in" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"], "nothing started"


@pytest.mark.parametrize(("section", "key", "value"), [
    ("sim", "vehicle_file", "nope.toml"),
    ("sim", "signing_key_file", "nokey.bin"),
    ("companion", "signing_key_file", "nokey.bin"),
])
def test_a_file_the_config_names_that_cannot_be_read_is_refused_before_anything_starts(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], section: str, key: str,
        value: str) -> None:
    # the emulator used to be started, its log made, then it exited 2 and the demo 1; a
    # bad companion key left an empty output folder and was exit 1
    cfg = tmp_path / "c.toml"
    cfg.write_text(with_keys(PAPER.read_text(encoding="utf-8"), section, f'{key} = "{value}"'),
                   encoding="utf-8")
    assert main(["demo", str(cfg), "--out", str(tmp_path / "demo")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    # the config, the key, the path and why (the companion's key named only the path)
    assert err.startswith(f"companion demo: {cfg}: [{section}].{key}: {tmp_path / value}: "), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.toml"], "nothing started"


@pytest.mark.parametrize(("out", "named"), [
    ("taken", "--out {tmp}/taken: is a file, want a folder"),  # it said "File exists"
    ("taken/sub", "--out {tmp}/taken/sub: cannot be created: {tmp}/taken is a file"),
])
def test_an_out_folder_that_cannot_be_used_names_why(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str],
                                                     out: str, named: str) -> None:
    (tmp_path / "taken").write_text("mine")
    assert main(["demo", "--out", str(tmp_path / out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1, captured
    assert named.format(tmp=tmp_path) in captured.err, captured.err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"], "nothing started"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_a_read_only_out_folder_is_refused_before_anything_starts(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the banner was printed and the daemon failed to make its log: exit 1
    out = tmp_path / "ro"
    out.mkdir(mode=0o555)
    assert main(["demo", "--out", str(out)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1, captured
    assert f"--out {out}: is not writable" in captured.err, captured.err
