"""The [sim] table's numbers within what an emulated vehicle and dock can be."""

from __future__ import annotations

import pytest

from companion.errors import ConfigError
from sitl_sim.sim_config import parse_sim_config


def refused(table: dict, key: str, fragment: str) -> str:
    with pytest.raises(ConfigError) as info:
        parse_sim_config("s.toml", table)
    msg = str(info.value)
    assert msg.startswith(f"s.toml: {key}: ") and fragment in msg and "\n" not in msg, msg
    return msg


# finite values the validator took, which crashed the emulator's msg.pack (MAVLink's
# float32 and int32 fields) with a traceback
@pytest.mark.parametrize(("table", "key", "fragment"), [
    ({"dock_truth": {"offset_m": [1e308, 0, 0]}}, "[sim.dock_truth].offset_m",
     "must be within +-100000 m on each axis (the bound on positions), got [1e+308, 0, 0]"),
    ({"dock_truth": {"drift_mps": [1e300, 0, 0]}}, "[sim.dock_truth].drift_mps",
     "must be within +-5 m/s on each axis (the bound on speeds)"),
    ({"beacon": {"bias_m": [0, 1e300, 0]}}, "[sim.beacon].bias_m", "bound on positions"),
    ({"beacon": {"noise_m": 1e300}}, "[sim.beacon].noise_m", "must be <= 100000 m"),
    ({"faults": {"position_noise_m": 1e6}}, "[sim.faults].position_noise_m",
     "must be <= 100000 m (the bound on positions), got 1000000.0"),
    ({"faults": {"latency_s": 1e300}}, "[sim.faults].latency_s", "must be <= 60.0"),
    ({"faults": {"blackout_start_s": 1e300}}, "[sim.faults].blackout_start_s",
     "must be <= 1e+06 (the bound on any number)"),
    ({"current": {"speed_max": 1e300}}, "[sim.current].speed_max", "must be <= 5 m/s"),
    ({"current": {"change_speed": 6.0}}, "[sim.current].change_speed", "must be <= 5 m/s"),
    ({"current": {"change_direction_deg": 1e300}}, "[sim.current].change_direction_deg",
     "must be <= 360 deg"),
    ({"origin_alt_m": 1e300}, "[sim].origin_alt_m", "must be <= 100000 m"),
    ({"origin_lat_deg": 90.0}, "[sim].origin_lat_deg", "must be <= 89"),
    ({"origin_lat_deg": -90.0}, "[sim].origin_lat_deg", "must be >= -89"),
])
def test_a_number_beyond_its_bound_is_refused(table: dict, key: str, fragment: str) -> None:
    refused(table, key, fragment)


def test_a_zero_entry_speed_limit_is_refused() -> None:
    # every entry would have been judged a collision
    refused({"max_entry_speed": 0}, "[sim].max_entry_speed", "must be > 0, got 0.0")
    assert parse_sim_config("s.toml", {}).max_entry_speed_mps == 0.0  # unset: [dock]'s
    assert parse_sim_config("s.toml", {"max_entry_speed": 1.2}).max_entry_speed_mps == 1.2


def test_a_negative_change_time_is_refused() -> None:
    refused({"current": {"change_time_s": -5}}, "[sim.current].change_time_s",
            "must be >= 0, got -5.0")
    assert parse_sim_config("s.toml", {}).current.change_time_s < 0.0  # unset: no change
    t = parse_sim_config("s.toml", {"current": {"change_time_s": 0.0}}).current.change_time_s
    assert t == 0.0


# the current model's own checks named its internal fields ("OceanParams.change_speed_mps
# 2.0 is outside [0.0, 0.5]"): the keys as written, checked where they are read
@pytest.mark.parametrize(("table", "key", "fragment"), [
    ({"current": {"change_time_s": 10.0, "change_speed": 2.0, "speed_max": 0.5}},
     "[sim.current].change_speed", "must be within speed_min..speed_max [0, 0.5], got 2.0"),
    ({"current": {"speed_mu": 10.0}}, "[sim.current].speed_mu", "must be below 10 (1/s)"),
    ({"current": {"direction_mu": 12.0}}, "[sim.current].direction_mu", "must be below 10"),
])
def test_the_current_variation_is_checked_by_its_keys(table: dict, key: str,
                                                      fragment: str) -> None:
    refused(table, key, fragment)


def test_the_scenario_current_is_checked_against_the_sim_speed_limits(tmp_path) -> None:
    from pathlib import Path  # noqa: PLC0415

    from sitl_sim.sim_config import load_whole_scenario  # noqa: PLC0415

    paper = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"
    cfg = tmp_path / "c.toml"
    cfg.write_text(paper.read_text() + "\n[sim.current]\nspeed_max = 0.2\n")
    with pytest.raises(ConfigError) as info:
        load_whole_scenario(cfg)
    assert str(info.value) == (f"{cfg}: [current].speed: must be within [sim.current] "
                               "speed_min..speed_max [0, 0.2], got 0.35")


def test_the_position_loss_window_reaches_the_autopilot() -> None:
    from sitl_sim.autopilot import AutopilotConfig  # noqa: PLC0415

    sim = parse_sim_config("s.toml", {"faults": {"position_loss_start_s": 15.0,
                                                 "position_loss_duration_s": 3.0}})
    assert AutopilotConfig.from_sim(sim).position_lost_s == (15.0, 18.0)
    assert AutopilotConfig.from_sim(parse_sim_config("s.toml", {})).position_lost_s == (0, 0)
    refused({"faults": {"position_loss_duration_s": -1.0}},
            "[sim.faults].position_loss_duration_s", "must be >= 0, got -1.0")
