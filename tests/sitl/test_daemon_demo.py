"""``companion demo`` with no arguments: docks in the paper's scenario and writes the review."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from contextlib import suppress
from pathlib import Path

import pytest

from tests.sitl.daemon_harness import SHORT
from tests.sitl.emulator_harness import ROOT

pytestmark = pytest.mark.sitl


def demo(*args: str, wall_s: float) -> tuple[int, str, str]:
    """``companion demo ARGS`` as a subprocess: exit code, stdout, stderr."""
    # its own session, so that a demo that overruns is stopped with the emulator it started
    with subprocess.Popen([sys.executable, "-m", "companion", "demo", *args], cwd=ROOT,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          start_new_session=True) as proc:
        try:
            out, err = proc.communicate(timeout=wall_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
            pytest.fail(f"the demo did not end in {wall_s:g} s:\n{out}{err}")
    return proc.returncode, out, err


def test_demo_without_arguments_docks_and_reviews(tmp_path: Path) -> None:
    code, out, err = demo("--out", str(tmp_path / "demo"), wall_s=150)
    assert code == 0, out + err
    assert "scenario 'paper'" in out
    assert "tracking" in out and "m to the dock mouth" in out, out
    assert "outcome: docked" in out, out
    assert "tracking error RMS" in out, "want the review summary"
    plots = sorted(p.name for p in (tmp_path / "demo" / "review").glob("*.png"))
    assert "paths.png" in plots and "tracking.png" in plots, plots
    assert list((tmp_path / "demo" / "logs").glob("*.mcap"))


def test_demo_ends_soon_after_the_emulators_verdict_of_a_failed_docking(
        tmp_path: Path) -> None:
    # the dock's true axis is turned 40 deg from the configured one (the beacon reports
    # no heading): the vehicle enters the mouth at 40 deg, the emulator judges a collision
    # and exits. The companion, backing off to retry, lost the link and waited for its max
    # time (600 s of vehicle time on the clock it extrapolates, 27 s of wall time at 20x):
    # it is stopped after the verdict
    cfg = tmp_path / "c.toml"
    cfg.write_text(SHORT + "\n[sim.dock_truth]\nyaw_offset_deg = 40.0\n")
    code, out, err = demo(str(cfg), "--out", str(tmp_path / "demo"), wall_s=120)
    assert code == 1, out + err
    assert "the emulator judged the docking (Dock: collision" in out, out
    assert "outcome: docked" not in out and "demo finished:" in out, out
    assert "max time" not in out, out  # it was stopped, not timed out


def test_demo_stops_at_once_when_the_emulator_fails(tmp_path: Path) -> None:
    # what the demo cannot see coming: a folder left where the emulator writes its verdict
    # (the emulator refuses it, exit 2, as it starts). A file the config names that cannot
    # be read (this test's case before) is now refused by the demo before it starts
    cfg = tmp_path / "c.toml"
    cfg.write_text(SHORT)
    (tmp_path / "demo" / "result.json").mkdir(parents=True)
    code, out, err = demo(str(cfg), "--out", str(tmp_path / "demo"), wall_s=60)
    assert code == 1, out + err
    assert "Traceback" not in err, err
    last = err.strip().splitlines()[-1]
    assert "emulator exited with code 2" in last and "result.json" in last, err


def test_demo_of_an_infeasible_scenario_exits_3_like_the_daemon(tmp_path: Path) -> None:
    # a current across the dock axis stronger than the funnel allows (as in test_daemon_dock)
    cfg = tmp_path / "c.toml"
    cfg.write_text(SHORT.replace("speed = 0.2\ndirection_deg = 45.0",
                                 "speed = 1.5\ndirection_deg = 90.0"))
    code, out, err = demo(str(cfg), "--out", str(tmp_path / "demo"), wall_s=90)
    assert code == 3, out + err
    assert "guidance failed" in out and "approach_course" in out, out


def _interrupted_demo(argv: list[str], started: Path, wait_s: float, settle_s: float = 0.0,
                      *, to_group: bool = True, sig: int = signal.SIGINT,
                      ) -> tuple[subprocess.Popen[str], str, str]:
    """Run ``companion demo ARGV`` until ``started`` exists (within ``wait_s``), then
    ``settle_s`` more, then send it ``sig`` (its process group, or the demo alone); the
    process, its stdout and stderr. Whatever is left of its session is killed."""
    with subprocess.Popen([sys.executable, "-m", "companion", "demo", *argv], cwd=ROOT,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          start_new_session=True) as proc:
        try:
            deadline = time.monotonic() + wait_s
            while not started.exists():
                assert proc.poll() is None and time.monotonic() < deadline, \
                    f"want {started.name} within {wait_s:g} s"
                time.sleep(0.02)
            time.sleep(settle_s)
            if to_group:
                os.killpg(proc.pid, sig)
            else:
                proc.send_signal(sig)
            out, err = proc.communicate(timeout=30)
        finally:
            with suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
    return proc, out, err


@pytest.mark.parametrize(("sig", "to_group", "code", "said"), [
    (signal.SIGINT, True, 130, "interrupted"), (signal.SIGINT, False, 130, "interrupted"),
    (signal.SIGTERM, False, 143, "terminated"),
], ids=["ctrl-c-process-group", "ctrl-c-demo-only", "sigterm"])
def test_a_signal_ends_the_demo_at_once_with_its_code_and_no_review(
        tmp_path: Path, sig: int, to_group: bool, code: int, said: str) -> None:
    # a Ctrl-C was exit 1 with no "interrupted", then the review ran anyway: "demo
    # finished: no verdict"; a SIGTERM stopped the daemon and then ran that review, exit 1.
    # A terminal's Ctrl-C reaches the whole group; a kill -INT, or a process manager's
    # SIGTERM, only the demo, which must then stop the emulator itself
    cfg = tmp_path / "c.toml"
    cfg.write_text(SHORT)
    out_dir = tmp_path / "demo"
    # the emulator's log is made as it starts; 1 s later the loop runs (2 s of the 35 s
    # flight at 2x)
    proc, out, err = _interrupted_demo([str(cfg), "--out", str(out_dir), "--speedup", "2"],
                                       out_dir / "emulator.log", 60.0, 1.0, to_group=to_group,
                                       sig=sig)
    assert proc.returncode == code, out + err
    assert err.strip().splitlines()[-1] == said, err
    assert "Traceback" not in err, err
    assert "review of" not in out and "demo finished" not in out, out
    assert not (out_dir / "review").exists()
    emulator_pid = int(re.search(r"emulator started \(pid (\d+)\)", out).group(1))
    with pytest.raises(ProcessLookupError):  # the demo stopped it (and waited for it)
        os.kill(emulator_pid, 0)


def test_ctrl_c_during_the_review_ends_the_demo_with_interrupted_and_130(
        tmp_path: Path) -> None:
    # the daemon's handler, left in place after the daemon, swallowed it: the review ran on
    # and the demo exited 0
    cfg = tmp_path / "c.toml"
    cfg.write_text(SHORT)
    out_dir = tmp_path / "demo"
    # the review's folder is made before its first figure
    proc, out, err = _interrupted_demo([str(cfg), "--out", str(out_dir)], out_dir / "review",
                                       120.0)
    assert proc.returncode == 130, out + err
    assert err.strip().splitlines()[-1] == "interrupted", err
    assert "Traceback" not in err and "demo finished" not in out, out + err
