"""Monte Carlo metrics and summary statistics on hand-checkable inputs."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from companion.config import load_scenario
from companion.montecarlo.metrics import (
    failure_cause,
    plan_metrics,
    rmsd,
    violation_masks,
    violation_percentages,
)
from companion.montecarlo.progress import ProgressBar
from companion.montecarlo.summary import render_markdown, render_table, stats, summarise
from companion.planner import (
    CONSTRAINTS,
    PlanResult,
    PlanStatus,
    dense_check,
    plan,
    problem_from_scenario,
)
from companion.planner.constraints import EXACT, hinges

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"


@pytest.fixture(scope="module")
def planned():
    sc = load_scenario(PAPER)
    sc = replace(sc, planner=replace(sc.planner, max_evaluations=500))
    problem = problem_from_scenario(sc)
    return problem, plan(problem)


def test_violation_percentages_by_hand() -> None:
    masks = {k: np.zeros(4, dtype=bool) for k in CONSTRAINTS}
    masks["sway"][:2] = True          # samples 0, 1
    masks["no_fly"][1] = True         # sample 1 again
    masks["approach_course"][3] = True
    any_pct, per = violation_percentages(masks)
    assert any_pct == pytest.approx(75.0)  # samples 0, 1, 3 of 4
    assert per["sway"] == 50.0 and per["no_fly"] == 25.0 and per["approach_course"] == 25.0
    assert per["depth"] == 0.0


def test_rmsd_by_hand() -> None:
    a = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    assert rmsd(a, np.zeros((2, 3))) == pytest.approx(math.sqrt((0 + 25) / 2))
    assert rmsd(a, a) == 0.0


def test_feasible_plan_has_no_violation_and_sane_metrics(planned) -> None:
    problem, result = planned
    assert result.feasible
    row = plan_metrics(problem, result)
    assert row["violation_pct"] == 0.0
    assert all(row[f"viol_{k}_pct"] == 0.0 for k in CONSTRAINTS)
    assert row["avg_speed_mps"] == pytest.approx(row["path_length_m"] / row["flight_time_s"])
    assert row["rmsd_m"] < 1e-6 and row["terminal_yaw_error_deg"] < 1e-6
    assert row["failure"] == "" and row["plan_time_s"] == result.wall_time_s


def test_violations_recomputed_at_tighter_limits(planned) -> None:
    problem, result = planned
    tight = replace(problem, limits=replace(problem.limits,
                                            yaw_rate_max_rad_s=math.radians(3.0)))
    masks = violation_masks(tight, result.params, profile=result.profile)
    any_pct, per = violation_percentages(masks)
    assert 0.0 < per["yaw_rate"] < 100.0
    assert any_pct >= per["yaw_rate"]
    # the same share straight from the planner's hinges
    _, kin = dense_check(tight, result.params, profile=result.profile)
    h = hinges(tight, kin, EXACT)["yaw_rate"][0]
    assert per["yaw_rate"] == pytest.approx(100.0 * np.mean(h > 1e-7))


def test_failure_causes() -> None:
    base = {"solver": "route-refine", "trajectory": None, "cost": math.inf,
            "evaluations": 0, "iterations": 0, "wall_time_s": 0.0}
    v = dict.fromkeys(CONSTRAINTS, 0.0)
    assert failure_cause(PlanResult(PlanStatus.BAD_PROBLEM, violations=v, **base)) == \
        "bad_problem"
    assert failure_cause(PlanResult(PlanStatus.INFEASIBLE, violations=v, **base)) == \
        "current_across_dock"


def test_stats_by_hand() -> None:
    s = stats([1.0, 2.0, 6.0, float("nan")])
    assert s == {"n": 3, "mean": 3.0, "std": pytest.approx(2.6457513), "median": 2.0,
                 "min": 1.0, "max": 6.0}
    assert stats([5.0])["std"] == 0.0
    assert stats([float("nan")])["mean"] is None


def _row(exp: str, run: int, t: float, ok: bool, failure: str = "") -> dict:
    row = {"experiment": exp, "run": run, "success": ok, "feasible": ok, "status": "x",
           "failure": failure, "redraws": 1, "flight_time_s": t, "path_length_m": 2 * t,
           "avg_speed_mps": 2.0, "violation_pct": 0.0 if ok else 10.0, "rmsd_m": 0.0,
           "terminal_yaw_error_deg": 0.0, "plan_time_s": 0.1}
    row.update({f"viol_{k}_pct": (0.0 if ok else 10.0) if k == "sway" else 0.0
                for k in CONSTRAINTS})
    return row


def test_summary_by_hand() -> None:
    rows = [_row("1", 0, 10.0, True), _row("1", 1, 20.0, True),
            _row("1", 2, 60.0, False, "infeasible:sway"),
            {**_row("1", 3, float("nan"), False, "current_across_dock"),
             **{f"viol_{k}_pct": float("nan") for k in CONSTRAINTS}},
            _row("standard", 0, 5.0, True)]
    s = summarise(rows)
    assert list(s) == ["standard", "1"]
    one = s["1"]
    assert one["runs"] == 4 and one["successes"] == 2 and one["success_rate"] == 0.5
    assert one["redraws"] == 4
    assert one["failures"] == {"current_across_dock": 1, "infeasible:sway": 1}
    # the plan's shape over the feasible plans only
    assert one["metrics"]["flight_time_s"] == {"n": 2, "mean": 15.0,
                                               "std": pytest.approx(7.0710678), "median": 15.0,
                                               "min": 10.0, "max": 20.0}
    # every finite value
    assert one["metrics_all"]["flight_time_s"] == {"n": 3, "mean": 30.0,
                                                   "std": pytest.approx(26.457513),
                                                   "median": 20.0, "min": 10.0, "max": 60.0}
    # violations and plan time over every planned run (a trajectory, feasible or not)
    assert one["metrics"]["violation_pct"]["n"] == 3
    assert one["metrics"]["violation_pct"]["mean"] == pytest.approx(10.0 / 3)
    assert one["metrics"]["plan_time_s"]["n"] == 3
    assert one["violation_pct_per_constraint"]["sway"] == pytest.approx(10.0 / 3)
    assert s["standard"]["metrics"]["flight_time_s"]["std"] == 0.0
    table = render_table(s)
    assert "standard" in table and "50.0%" in table
    # rounding is no spread: equal flight times whose std is 1e-14 print +-0
    rounded = {e: {**x, "metrics": {**x["metrics"], "flight_time_s": {
        **x["metrics"]["flight_time_s"], "std": 7.1e-15}}} for e, x in s.items()}
    line = render_table(rounded).splitlines()[1]
    assert "+-0 " in line and "e-15" not in line, line
    md = render_markdown(s).splitlines()
    assert md[3].startswith("| 1 | 4 | 4 | 2 | 50 % | 15.0 ± 7.1, median 15.0 [10.0, 20.0] |")
    # the failures by cause and the violation per constraint, as summary.json has them
    causes = md.index("Failures by cause:")
    assert md[causes + 4:causes + 7] == ["| standard | none | 0 |",
                                         "| 1 | current_across_dock | 1 |",
                                         "| 1 | infeasible:sway | 1 |"]
    viol = md.index("Mean violation per constraint, over the planned runs (%):")
    head = md[viol + 2].strip("| ").split(" | ")
    assert head[0] == "experiment" and head[1:] == list(CONSTRAINTS)
    row = dict(zip(head, md[viol + 5].strip("| ").split(" | "), strict=True))
    assert row["experiment"] == "1" and row["sway"] == "3.33"
    assert {row[k] for k in CONSTRAINTS if k != "sway"} == {"0.00"}


def test_progress_line() -> None:
    bar = ProgressBar(stream=None)  # type: ignore[arg-type]
    line = bar.line(5, 20, 10.0)
    assert "5/20" in line and "25.0%" in line and "ETA 0:30" in line
    assert bar.line(0, 20, 1.0).endswith("ETA ?")


def test_crossing_figures_count_only_flights_that_crossed_the_mouth() -> None:
    from companion.montecarlo.summary import in_population  # noqa: PLC0415

    timeout = {"feasible": True, "outcome": "timeout", "mouth_offset_m": 422.3,
               "flown_rmsd_m": 2.3}
    docked = {"feasible": True, "outcome": "docked", "mouth_offset_m": 0.04,
              "flown_rmsd_m": 0.1}
    collided = {"feasible": True, "outcome": "collision", "mouth_offset_m": 0.55,
                "flown_rmsd_m": 0.8}
    for metric in ("mouth_offset_m", "approach_angle_deg", "entry_speed_mps"):
        assert not in_population(timeout, metric)
        assert in_population(docked, metric) and in_population(collided, metric)
    # the flight's other figures still count every flown run
    assert in_population(timeout, "flown_rmsd_m")
