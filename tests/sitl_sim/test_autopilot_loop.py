"""The emulator's main loop in-process (no links): hooks, timeout, result file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from companion.config import load_scenario
from sitl_sim.app import Emulator, RunOptions
from sitl_sim.autopilot import AutopilotStatus
from sitl_sim.autopilot_messages import CommandLong
from sitl_sim.clock import SimClock
from sitl_sim.physics import TruthState
from sitl_sim.sim_config import sim_config_of
from tests.sitl.emulator_harness import scenario_text


def _emulator(tmp_path: Path, sim: str = "", **options: object) -> Emulator:
    """An emulator without links on the harness' scenario (``sim``: its [sim] keys)."""
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text(sim=sim))
    sc = load_scenario(cfg)
    return Emulator(sc, sim_config_of(sc), [], RunOptions(**options))  # type: ignore[arg-type]


def test_hooks_see_every_step_and_max_time_gives_a_timeout(tmp_path: Path) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    sc = load_scenario(cfg)
    result = tmp_path / "r.json"
    emu = Emulator(sc, sim_config_of(sc), [], RunOptions(speedup=None, max_time_s=5.0,
                                                         result_path=result))
    seen: list[tuple[float, bool]] = []

    def hook(truth: TruthState, status: AutopilotStatus) -> None:
        seen.append((truth.time_s, status.armed))

    emu.on_step.append(hook)
    emu.autopilot.handle_command(CommandLong(400, (1.0, 0, 0, 0, 0, 0, 0)), 0.0,
                                 emu.vehicle.state)
    out = emu.run()
    assert out is not None and out.outcome == "timeout"
    assert len(seen) == round(5.0 / emu.vehicle.dt_s)
    assert seen[-1][0] == pytest.approx(5.0) and all(armed for _t, armed in seen)
    data = json.loads(result.read_text())
    assert data["outcome"] == "timeout" and data["armed"] is True


def test_pacing_starts_with_the_run_not_with_the_set_up(tmp_path: Path) -> None:
    # the set-up before run() (links, logs) is no backlog: caught up in a burst, it would
    # show a companion's first rate window a speed-up far above the real one
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    sc = load_scenario(cfg)
    emu = Emulator(sc, sim_config_of(sc), [], RunOptions(speedup=20.0, max_time_s=2.0))
    wall = [0.0]

    def tick() -> float:  # a wall clock that moves 1 ms each time it is read
        wall[0] += 1e-3
        return wall[0]

    emu.clock = SimClock(emu.vehicle.dt_s, 20.0, wall=tick)
    wall[0] += 0.3  # the set-up: 6 s of vehicle time at 20x, below the clock's max lag
    started = wall[0]
    ahead: list[float] = []

    def hook(truth: TruthState, status: AutopilotStatus) -> None:
        ahead.append(truth.time_s - 20.0 * (wall[0] - started))

    emu.on_step.append(hook)
    assert emu.run() is not None
    assert max(ahead) < 0.25 and emu.clock.lag_events == 0, max(ahead)


def test_a_timeouts_text_says_how_near_it_came_not_nan(tmp_path: Path) -> None:
    # it was "Dock: timeout off nanm ang nandeg v nan", sent three times
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    sc = load_scenario(cfg)
    emu = Emulator(sc, sim_config_of(sc), [], RunOptions(speedup=None, max_time_s=1.0))
    out = emu.run()
    assert out is not None and out.outcome == "timeout"
    text = out.status_text()
    assert text == f"Dock: timeout closest {out.closest_approach_m:.2f}m", text
    assert "nan" not in text and len(text) <= 50


def test_a_result_that_cannot_be_written_is_named_and_the_run_ends(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # a full disk raised out of the run: a traceback, no verdict printed, exit 1 unexplained
    import errno  # noqa: PLC0415

    from sitl_sim import app  # noqa: PLC0415

    def full(path: Path, data: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(app, "write_json_atomic", full)
    result = tmp_path / "r.json"
    emu = _emulator(tmp_path, speedup=None, max_time_s=1.0, result_path=result)
    out = emu.run()
    assert out is not None and out.outcome == "timeout"
    assert emu.write_errors == [f"--result {result}: cannot be written (No space left on "
                                "device)"]


def test_a_vehicle_whose_state_diverges_ends_the_run_with_the_reason(tmp_path: Path) -> None:
    # a hull weight of 1e6 N (within the vehicle file's bounds) crashed the emulator in
    # msg.pack (struct.error) or on a NaN, with a traceback
    from sitl_sim.divergence import DivergedError  # noqa: PLC0415

    packaged = Path(__file__).resolve().parents[2] / "sitl_sim" / "data" / "remus100.toml"
    text = packaged.read_text(encoding="utf-8")
    heavy = tmp_path / "heavy.toml"
    heavy.write_text("\n".join("weight = 1e6" if line.startswith("weight =") else line
                               for line in text.splitlines()) + "\n", encoding="utf-8")
    emu = _emulator(tmp_path, f'vehicle_file = "{heavy}"', speedup=None, max_time_s=5.0)
    with pytest.raises(DivergedError, match=r"the vehicle.s speed is .* m/s \(at most 100\)"):
        emu.run()
