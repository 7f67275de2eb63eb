"""Ocean current: constant, Gauss-Markov (clipped, seeded), scheduled change."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from companion.config import parse_scenario
from companion.table_reader import SPEED
from sitl_sim.ocean import Ocean, OceanParams
from sitl_sim.parts import ocean_params
from sitl_sim.sim_config import sim_config_of


def _series(params: OceanParams, seed: int, seconds: float, dt: float = 0.01) -> np.ndarray:
    ocean = Ocean(params, seed)
    return np.array([ocean.current_ned(k * dt).copy() for k in range(round(seconds / dt))])


def test_constant_current_points_towards_its_direction() -> None:
    c = Ocean(OceanParams.constant(0.35, math.radians(45.0))).current_ned(12.3)
    assert c == pytest.approx([0.35 / math.sqrt(2), 0.35 / math.sqrt(2), 0.0])
    with pytest.raises(ValueError, match="read-only"):
        c[0] = 1.0


GM = OceanParams(speed_mps=0.3, direction_rad=1.0, mu_speed=0.01, noise_speed=0.05,
                 speed_min_mps=0.2, speed_max_mps=0.4, mu_direction=0.01,
                 noise_direction=0.05, direction_dev_max_rad=0.3)


def test_gauss_markov_stays_within_its_clip_and_moves() -> None:
    s = _series(GM, seed=3, seconds=600.0, dt=0.1)
    speed = np.hypot(s[:, 0], s[:, 1])
    heading = np.arctan2(s[:, 1], s[:, 0])
    assert speed.min() >= 0.2 - 1e-12 and speed.max() <= 0.4 + 1e-12
    assert np.abs(heading - 1.0).max() <= 0.3 + 1e-12
    assert speed.std() > 0.01 and heading.std() > 0.01  # it does vary
    assert np.all(s[:, 2] == 0.0)


def test_gauss_markov_is_reproducible_and_independent_of_query_times() -> None:
    a = _series(GM, seed=7, seconds=100.0, dt=0.01)[::10]  # every 0.1 s from 100 Hz queries
    b = _series(GM, seed=7, seconds=100.0, dt=0.1)
    c = _series(GM, seed=8, seconds=100.0, dt=0.1)
    assert np.array_equal(a, b)
    assert not np.allclose(b, c)


def test_scheduled_change_happens_at_its_time() -> None:
    p = OceanParams(speed_mps=0.2, direction_rad=0.0, change_time_s=30.0,
                    change_speed_mps=0.5, change_direction_rad=math.pi / 2)
    ocean = Ocean(p)
    assert ocean.current_ned(29.99) == pytest.approx([0.2, 0.0, 0.0])
    assert ocean.current_ned(30.0) == pytest.approx([0.0, 0.5, 0.0], abs=1e-12)


def test_scheduled_change_ramps_the_short_way() -> None:
    p = OceanParams(speed_mps=0.2, direction_rad=math.radians(350.0), change_time_s=10.0,
                    change_speed_mps=0.4, change_direction_rad=math.radians(30.0),
                    change_ramp_s=20.0)
    ocean = Ocean(p)
    mid = ocean.current_ned(20.0)
    assert math.hypot(mid[0], mid[1]) == pytest.approx(0.3)
    assert math.degrees(math.atan2(mid[1], mid[0])) == pytest.approx(10.0)
    end = ocean.current_ned(40.0)
    assert math.degrees(math.atan2(end[1], end[0])) == pytest.approx(30.0)


@pytest.mark.parametrize("bad", [{"speed_mps": -0.1}, {"step_s": 0.0},
                                 {"speed_mps": 0.5, "speed_max_mps": 0.4},
                                 {"noise_speed": math.nan},
                                 {"change_time_s": 5.0, "change_speed_mps": 9.0,
                                  "speed_max_mps": 1.0}])
def test_bad_parameters_are_refused(bad: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="OceanParams"):
        OceanParams(**bad)


def test_going_back_in_time_is_refused() -> None:
    ocean = Ocean(OceanParams.constant(0.1, 0.0))
    ocean.current_ned(10.0)
    with pytest.raises(ValueError, match="before"):
        ocean.current_ned(1.0)


def test_a_noisy_current_without_speed_max_stays_within_the_bound_on_speeds() -> None:
    # speed_max = 0 ("no upper limit") let speed_noise = 1000 drive the current to
    # thousands of m/s, and the emulator crashed packing GLOBAL_POSITION_INT's int16 speeds
    data = tomllib.loads((Path(__file__).parents[2] / "configs" / "paper.toml").read_text())
    data["sim"] = {"current": {"speed_noise": 1000.0}}
    sc = parse_scenario(data, "s.toml")
    speeds = np.hypot(*_series(ocean_params(sc, sim_config_of(sc)), 0, 10.0)[:, :2].T)
    assert speeds.max() == pytest.approx(SPEED.limit)
