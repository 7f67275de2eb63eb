"""``companion demo`` with no arguments: docks in the paper's scenario and writes the review."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.sitl.emulator_harness import ROOT

pytestmark = pytest.mark.sitl


def test_demo_without_arguments_docks_and_reviews(tmp_path: Path) -> None:
    # its own session, so that a demo that overruns is stopped with the emulator it started
    with subprocess.Popen([sys.executable, "-m", "companion", "demo", "--out",
                           str(tmp_path / "demo")], cwd=ROOT, stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, start_new_session=True) as proc:
        try:
            out, err = proc.communicate(timeout=150)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, err = proc.communicate()
            pytest.fail(f"the demo did not end in 150 s:\n{out}{err}")
    assert proc.returncode == 0, out + err
    assert "scenario 'paper'" in out
    assert "tracking" in out and "m to the dock mouth" in out, out
    assert "outcome: docked" in out, out
    assert "tracking error RMS" in out, "want the review summary"
    plots = sorted(p.name for p in (tmp_path / "demo" / "review").glob("*.png"))
    assert "paths.png" in plots and "tracking.png" in plots, plots
    assert list((tmp_path / "demo" / "logs").glob("*.mcap"))
