"""Closed-loop Monte Carlo runs: the emulator core and the guidance in lockstep, in one
process: the vehicle follows the plan, the judge decides, the run is deterministic."""

from __future__ import annotations

import csv
import math
import tomllib
from dataclasses import replace
from pathlib import Path

import pytest

from companion.cli import main
from companion.config import load_scenario, parse_scenario
from companion.daemon import check_companion_files
from companion.errors import ConfigError
from companion.montecarlo import CampaignSpec, draw, run_campaign
from companion.montecarlo.campaign import (
    CLOSED_LOOP_COLUMNS,
    WALL_CLOCK_COLUMNS,
    flight_failure,
)
from companion.montecarlo.closed_loop import LockstepRun
from companion.montecarlo.plots import CLOSED_LOOP_PANELS, fig6
from companion.montecarlo.scenario_toml import scenario_toml
from companion.montecarlo.udp_loop import fly_udp
from companion.scenario_files import with_absolute_files
from sitl_sim.parts import check_emulator_files
from sitl_sim.sim_config import sim_config_of
from tests.toml_text import with_keys

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"
OUTCOMES = {"docked", "missed", "collision", "timeout", "no_plan", "gave_up"}


@pytest.fixture(scope="module")
def fast():
    sc = load_scenario(PAPER)
    return replace(sc, planner=replace(sc.planner, max_evaluations=400))


@pytest.fixture(scope="module")
def rows(fast):
    spec = CampaignSpec(experiments=("standard",), runs=2, seed=0, closed_loop=True)
    return run_campaign(fast, spec, workers=2)


def test_flight_reaches_the_mouth_along_the_plan(rows) -> None:
    # the standard case, deterministic: measured 0.09 m RMS off the plan, 0.015 m off the
    # mouth centre, flown in 49.3 s against the plan's 48.1 s
    for r in rows:
        assert r["feasible"]
        assert r["outcome"] == "docked", r
        assert r["flown_rmsd_m"] < 0.5  # the vehicle followed the plan
        assert r["mouth_offset_m"] < 0.6 - 0.095  # inside the mouth, hull and all
        assert 0.95 * r["flight_time_s"] < r["flown_time_s"] < 1.1 * r["flight_time_s"]
        assert r["success"] and r["docked"] and r["failure"] == ""
        assert r["flight_reason"]


def test_closed_loop_is_deterministic(rows) -> None:
    a, b = rows  # the standard case twice, on two different workers
    for c in CLOSED_LOOP_COLUMNS:
        if c not in WALL_CLOCK_COLUMNS:
            assert a[c] == b[c], c


def test_a_short_time_limit_gives_a_timeout(fast) -> None:
    row = LockstepRun(fast, max_time_s=5.0).run()
    assert row["outcome"] == "timeout" and not row["docked"]
    assert flight_failure(row["outcome"], row["flight_reason"]) == "flight:timeout:no_crossing"
    assert row["flown_time_s"] == pytest.approx(5.0)
    assert math.isfinite(row["flown_rmsd_m"])


def test_closed_loop_figure_has_the_extra_panels(rows) -> None:
    axes = [ax for ax in fig6(rows).axes if ax.get_visible()]
    titles = [ax.get_title() for ax in axes]
    assert all(label in titles for _, label in CLOSED_LOOP_PANELS)
    bars = {p.get_gid(): p.get_height() for p in axes[-1].patches}
    assert bars == {"feasible/standard": 100.0,
                    "success/standard": 50.0 * sum(r["docked"] for r in rows)}


def test_cli_closed_loop_columns(fast, tmp_path: Path, capsys) -> None:
    cfg = tmp_path / "fast.toml"
    cfg.write_text(PAPER.read_text(encoding="utf-8").replace(
        "[planner]\n", "[planner]\nmax_evaluations = 400\n"), encoding="utf-8")
    out = tmp_path / "o"
    code = main(["montecarlo", str(cfg), "--experiment", "standard", "--runs", "1",
                 "--closed-loop", "--workers", "1", "--out", str(out), "--no-progress"])
    assert code == 0
    with (out / "rows.csv").open(encoding="utf-8") as f:
        (row,) = list(csv.DictReader(f))
    assert row["outcome"] in OUTCOMES and float(row["flown_time_s"]) > 0.0
    assert capsys.readouterr().err == ""


def _flat(x: object) -> list:
    if hasattr(x, "__dataclass_fields__"):
        return [v for f in x.__dataclass_fields__ for v in _flat(getattr(x, f))]
    if isinstance(x, tuple | list):
        return [v for item in x for v in _flat(item)]
    if isinstance(x, dict):
        return [v for k in sorted(x) for v in [k, *_flat(x[k])]]
    return [x]


def test_a_perturbed_scenario_round_trips_through_toml(fast) -> None:
    d = draw(fast, "3", 4, 0).scenario
    d = replace(d, sim={"seed": 3, "beacon": {"rate_hz": 2.0}})
    text = scenario_toml(d)
    back = parse_scenario(tomllib.loads(text), "<toml>", text)
    for a, b in zip(_flat(replace(back, source_path="", text="")),
                    _flat(replace(d, source_path="", text="")), strict=True):
        if isinstance(a, float):
            assert a == pytest.approx(b, rel=1e-12, abs=1e-12)
        else:
            assert a == b


def test_a_copy_written_elsewhere_finds_the_files_the_scenario_names(tmp_path) -> None:
    # the two-process loop writes each run's scenario into a temporary folder: relative
    # vehicle and key files were looked for beside that copy, and every run was an error
    here = tmp_path / "cfg"
    here.mkdir()
    (here / "veh.toml").write_text(
        (Path(__file__).resolve().parents[2] / "sitl_sim" / "data" / "remus100.toml")
        .read_text(encoding="utf-8"), encoding="utf-8")
    (here / "key.bin").write_bytes(bytes(range(32)))
    cfg = here / "s.toml"
    cfg.write_text(with_keys(PAPER.read_text(encoding="utf-8"), "companion",
                             'signing_key_file = "key.bin"')
                   + '\n[sim]\nvehicle_file = "veh.toml"\nsigning_key_file = "key.bin"\n',
                   encoding="utf-8")
    sc = load_scenario(cfg)
    elsewhere = tmp_path / "run" / "scenario.toml"
    elsewhere.parent.mkdir()
    elsewhere.write_text(scenario_toml(with_absolute_files(sc)), encoding="utf-8")
    copy = load_scenario(elsewhere)
    check_emulator_files(copy, sim_config_of(copy))
    check_companion_files(copy)
    assert copy.sim["vehicle_file"] == str(here / "veh.toml")
    assert copy.companion.signing_key_file == str(here / "key.bin")
    # and as written, relative, the copy would not find them
    bare = tmp_path / "run" / "bare.toml"
    bare.write_text(scenario_toml(sc), encoding="utf-8")
    with pytest.raises(ConfigError, match=r"\[sim\]\.vehicle_file"):
        check_emulator_files(load_scenario(bare), sim_config_of(load_scenario(bare)))


@pytest.mark.sitl
def test_two_process_loop_spot_check(fast, rows) -> None:
    # two processes over UDP: not lockstep, so the bounds of the daemon's loop tests
    # (measured here 0.08-0.10 m RMS, flown 49.5-51.3 s)
    row = fly_udp(fast)
    assert row["outcome"] == "docked", row
    assert row["flown_rmsd_m"] < 1.0
    planned = rows[0]["flight_time_s"]  # the same scenario's plan
    assert 0.95 * planned < row["flown_time_s"] < 1.25 * planned


def test_the_console_table_shows_what_was_flown(rows) -> None:
    from companion.montecarlo.summary import render_table, summarise  # noqa: PLC0415

    head, line = render_table(summarise(rows)).splitlines()
    assert "flown RMSD m" in head and "mouth off m" in head
    # the flown RMSD of the standard case, 0.09 m, is in its row
    assert f"{rows[0]['flown_rmsd_m']:.3g}" in line
