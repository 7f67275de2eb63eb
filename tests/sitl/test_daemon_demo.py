"""``companion demo`` with no arguments: docks in the paper's scenario and writes the review."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.sitl.emulator_harness import ROOT

pytestmark = pytest.mark.sitl


def test_demo_without_arguments_docks_and_reviews(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "companion", "demo", "--out",
                           str(tmp_path / "demo")], cwd=ROOT, capture_output=True, text=True,
                          check=False, timeout=150)
    out = proc.stdout
    assert proc.returncode == 0, out + proc.stderr
    assert "scenario 'paper'" in out
    assert "tracking" in out and "m to the dock mouth" in out, out
    assert "outcome: docked" in out, out
    assert "tracking error RMS" in out, "want the review summary"
    plots = sorted(p.name for p in (tmp_path / "demo" / "review").glob("*.png"))
    assert "paths.png" in plots and "tracking.png" in plots, plots
    assert list((tmp_path / "demo" / "logs").glob("*.mcap"))
