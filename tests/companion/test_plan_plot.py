"""The plan figure (`companion plan --plot`): every limit a plan can break has its panel,
drawn against the plan's own numbers."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from companion.config import load_scenario
from companion.plan_plot import dock_heading_deg, plan_figure
from companion.planner import PlanResult, PlanStatus, Trajectory, plan, problem_from_scenario

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"


@pytest.fixture(scope="module")
def paper():
    sc = load_scenario(PAPER)
    return sc, plan(problem_from_scenario(sc))


def panels(fig) -> dict[str, object]:
    return {ax.get_title().split(" (")[0].split(",")[0]: ax for ax in fig.axes}


def lines(ax) -> dict[str, object]:
    return {ln.get_label(): ln for ln in ax.get_lines()}


def straight(depth_m: np.ndarray, yaw_rad: np.ndarray) -> Trajectory:
    n = depth_m.size
    t = np.linspace(0.0, 10.0, n)
    pos = np.column_stack([np.linspace(50.0, 60.0, n), np.full(n, 50.0), depth_m])
    vel = np.tile([1.0, 0.0, 0.0], (n, 1))
    z = np.zeros(n)
    return Trajectory(t, pos, vel, np.zeros((n, 3)), yaw_rad, z, z, vel.copy())


def test_every_limit_has_its_panel_drawn_from_the_plan(paper) -> None:
    sc, result = paper
    fig = plan_figure(sc, result)
    try:
        got = panels(fig)
        assert set(got) == {"Top view", "3-D path", "Surge", "Sway", "Heading",
                            "Heading rate", "Depth", "Pitch"}
        tr = result.trajectory
        depth = lines(got["Depth"])
        assert np.array_equal(depth["depth"].get_ydata(), tr.position_ned_m[:, 2])
        pitch = lines(got["Pitch"])
        assert np.allclose(pitch["pitch"].get_ydata(), np.degrees(tr.pitch_rad))
        assert pitch["pitch bounds"].get_ydata()[0] == pytest.approx(
            math.degrees(sc.vehicle.pitch_max_rad))
        # the paper's limits are 1-100 m deep: the far one is left out of the range (it
        # flattened the 5 m dive), the near one (1 m, 4 m above the start) is drawn
        bottom, top = got["Depth"].get_ylim()
        assert bottom > top  # down is down
        assert top <= sc.vehicle.depth_min_m and bottom < 20.0
        # true scale in the top view, the panel kept its size (the data range widened)
        assert got["Top view"].get_adjustable() == "datalim"
    finally:
        plt.close(fig)


def test_the_dock_heading_is_drawn_in_the_plans_branch(paper) -> None:
    sc, _ = paper
    dock = dataclasses.replace(sc.dock, yaw_rad=math.radians(-175.0))
    sc2 = dataclasses.replace(sc, dock=dock)
    tr = straight(np.full(50, 10.0), np.radians(np.linspace(170.0, 185.0, 50)))
    assert dock_heading_deg(sc2, tr) == pytest.approx(185.0)  # was drawn at -175
    result = PlanResult(PlanStatus.FEASIBLE, "test", tr, {}, 10.0, 1, 1, 0.1)
    fig = plan_figure(sc2, result)
    try:
        heading = lines(panels(fig)["Heading"])
        assert heading["dock heading"].get_ydata()[0] == pytest.approx(185.0)
    finally:
        plt.close(fig)


def test_an_infeasible_plan_shows_where_it_broke_the_depth_limit(paper) -> None:
    sc, _ = paper
    depth = 10.0 + 2.5 * np.sin(np.linspace(0.0, np.pi, 50))  # 12.5 m deep at most
    sc2 = dataclasses.replace(sc, vehicle=dataclasses.replace(sc.vehicle, depth_max_m=12.0))
    result = PlanResult(PlanStatus.INFEASIBLE, "test", straight(depth, np.zeros(50)),
                        {"depth": 0.5}, 10.0, 1, 1, 0.1, message="violated: depth")
    fig = plan_figure(sc2, result)
    try:
        assert "violated: depth" in fig.get_suptitle()
        ax = panels(fig)["Depth"]
        limits = {float(ln.get_ydata()[0]) for ln in ax.get_lines()[1:]}  # the two axhlines
        assert limits == {sc2.vehicle.depth_min_m, 12.0}
        bottom, top = ax.get_ylim()
        assert bottom > 12.5 and top < 10.0  # the path and the limit it crosses are in view
    finally:
        plt.close(fig)
