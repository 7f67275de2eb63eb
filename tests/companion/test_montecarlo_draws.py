"""Monte Carlo draws: reproducible per (seed, experiment, run), the decided perturbations,
redraws counted."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from companion.config import NoFlyZone, load_scenario
from companion.montecarlo.draws import EXPERIMENTS, DrawError, draw, run_rng
from companion.scenario_geometry import check_geometry

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"


@pytest.fixture(scope="module")
def base():
    return load_scenario(PAPER)


def test_same_key_same_draw_in_any_order(base) -> None:
    forward = [draw(base, "2", i, 7).scenario for i in range(5)]
    backward = [draw(base, "2", i, 7).scenario for i in reversed(range(5))][::-1]
    assert forward == backward
    assert draw(base, "2", 0, 7).scenario != draw(base, "2", 1, 7).scenario
    assert draw(base, "2", 0, 7).scenario != draw(base, "2", 0, 8).scenario
    assert draw(base, "1", 0, 7).scenario != draw(base, "2", 0, 7).scenario


def test_run_streams_are_independent_of_each_other() -> None:
    a = run_rng(3, "1", 0).normal(size=4)
    b = run_rng(3, "1", 1).normal(size=4)
    assert not np.allclose(a, b)
    np.testing.assert_array_equal(a, run_rng(3, "1", 0).normal(size=4))


def test_standard_is_the_nominal_scenario(base) -> None:
    d = draw(base, "standard", 5, 1)
    assert replace(d.scenario, sim=base.sim) == base and d.redraws == 0


def test_each_run_flies_its_own_emulator_noise(base) -> None:
    # the emulator's seed (beacon noise, a noisy current) follows the run and the campaign's
    # seed: every run took [sim].seed itself, one noise sequence whatever --seed was
    seeds = {draw(base, e, i, s).scenario.sim["seed"]
             for e in ("standard", "1") for i in range(5) for s in (0, 7)}
    assert len(seeds) == 20
    assert draw(base, "2", 3, 7).scenario.sim["seed"] == draw(base, "2", 3, 7).scenario.sim[
        "seed"]  # and each is reproducible
    other = replace(base, sim={**base.sim, "seed": 5})
    assert draw(other, "1", 0, 0).scenario.sim["seed"] != draw(base, "1", 0, 0).scenario.sim[
        "seed"]  # the scenario's own [sim].seed still counts
    assert all(0 <= x < 2**31 for x in seeds)


def test_experiment_1_spreads_and_keeps_the_current(base) -> None:
    draws = [draw(base, "1", i, 0) for i in range(400)]
    sx = np.array([d.scenario.start.position_ned_m[0] for d in draws]) - 50.0
    dz = np.array([d.scenario.dock.position_ned_m[2] for d in draws]) - 10.0
    yaw = np.array([math.remainder(d.scenario.dock.yaw_rad - base.dock.yaw_rad, 2 * math.pi)
                    for d in draws])
    assert 8.5 < sx.std() < 11.5 and abs(sx.mean()) < 1.5
    assert 1.6 < dz.std() < 2.4
    assert math.radians(38) < yaw.std() < math.radians(52)
    assert all(d.scenario.current == base.current for d in draws)
    for d in draws:  # every accepted draw has a geometry the loader accepts
        check_geometry("<test>", d.scenario)


def test_experiment_2_current_speed_non_negative_and_varied(base) -> None:
    speeds = np.array([draw(base, "2", i, 0).scenario.current.speed_mps for i in range(300)])
    assert speeds.min() >= 0.0 and speeds.std() > 0.15


def test_experiment_3_headings_cover_the_circle(base) -> None:
    d = [draw(base, "3", i, 0).scenario for i in range(300)]
    for angles in ([s.start.yaw_rad for s in d], [s.dock.yaw_rad for s in d],
                   [s.current.direction_rad for s in d]):
        hist, _ = np.histogram(np.mod(angles, 2 * math.pi), bins=4, range=(0, 2 * math.pi))
        assert hist.min() > 40  # uniform: ~75 per quadrant


def test_rejected_draws_are_counted_with_their_cause(base) -> None:
    # a wide zone just north of the start: many start positions fall inside it
    zone = NoFlyZone(center_ned_m=(60.0, 50.0, 5.0), radius_m=9.0)
    sc = replace(base, no_fly=(*base.no_fly, zone))
    draws = [draw(sc, "1", i, 0) for i in range(60)]
    total = sum(d.redraws for d in draws)
    assert total > 0
    assert all(len(d.redraw_causes) == d.redraws for d in draws)
    assert "start_in_no_fly" in {c for d in draws for c in d.redraw_causes}
    for d in draws:
        check_geometry("<test>", d.scenario)


def test_impossible_geometry_raises(base) -> None:
    zone = NoFlyZone(center_ned_m=(100.0, 60.0, 5.0), radius_m=500.0)
    with pytest.raises(DrawError, match="no acceptable draw"):
        draw(replace(base, no_fly=(zone,)), "1", 0, 0)


def test_unknown_experiment_and_negative_seed_rejected() -> None:
    with pytest.raises(ValueError, match="unknown experiment"):
        run_rng(0, "4", 0)
    with pytest.raises(ValueError, match=">= 0"):
        run_rng(-1, "1", 0)
    assert EXPERIMENTS == ("standard", "1", "2", "3")
