"""Smoke tests: every benchmark runs on a tiny input and returns its figures. No timing is
asserted (speed belongs to the benchmark scripts); the collocation reference, when CasADi
is installed, must satisfy its own constraints."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import pytest

from benchmarks import bench_optimality, bench_planner, late_dock, replans, run_all
from benchmarks.stats import summary, timed
from companion.config import load_scenario
from companion.planner import plan, problem_from_scenario
from companion.planner.problem import DockingProblem

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "configs" / "paper.toml"


@pytest.fixture(scope="module")
def paper_problem() -> DockingProblem:
    return problem_from_scenario(load_scenario(PAPER))


@pytest.fixture(scope="module")
def paper_plan(paper_problem):
    return plan(paper_problem)


def test_stats_summary_and_timed() -> None:
    s = summary([1.0, 2.0, 3.0, 4.0])
    assert s["median"] == 2.5
    assert s["max"] == 4.0
    assert math.isclose(s["spread"], 3.0 / 2.5)
    assert len(timed(lambda: None, 5)) == 5
    assert summary([])["n"] == 0


def test_replan_start_is_on_the_plan(paper_problem, paper_plan) -> None:
    start = bench_planner.replan_start(paper_plan, 1.5)
    sample = paper_plan.trajectory.sample(1.5)
    assert start.position_ned_m == sample.position_ned_m
    p2 = bench_planner.warm_problem(paper_problem, paper_plan, 1.5)
    assert p2.start == start and p2.dock == paper_problem.dock


def test_planner_benchmark_tiny(paper_problem) -> None:
    out = bench_planner.measure_problem(paper_problem, reps=1, baseline_reps=0)
    assert len(out["cold_s"]) == 1 and out["cold_s"][0] > 0.0
    assert out["cold_feasible"]
    assert "warm_s" in out and "nm_s" not in out


def test_nelder_mead_to_match_finds_the_least_budget() -> None:
    sc = dataclasses.replace(load_scenario(PAPER), no_fly=())
    opts = dataclasses.replace(sc.planner, max_evaluations=400)
    problem = problem_from_scenario(sc, options=opts)
    full = plan(problem, solver="nelder-mead")
    assert full.feasible
    found = bench_planner.nelder_mead_to_match(problem, full.flight_time_s, tolerance=0.1)
    assert found is not None and found["flight_s"] <= full.flight_time_s
    assert 0 < found["evaluations"] <= 400 and found["time_s"] > 0.0
    # a budget well below the one found does not reach that flight time
    less = problem.with_options(dataclasses.replace(opts,
                                                    max_evaluations=found["evaluations"] // 2))
    short = plan(less, solver="nelder-mead")
    assert not (short.feasible and short.flight_time_s <= full.flight_time_s)
    assert bench_planner.nelder_mead_to_match(problem, 1.0) is None


def test_run_all_figures_and_table() -> None:
    figs = run_all.run_benchmark("daemon", quick=True) + run_all.run_benchmark(
        "physics", quick=True)
    names = {f.benchmark for f in figs}
    assert names == {"daemon", "physics"}
    # a benchmark that raised is a "failed: ..." row: none here
    assert not [f.text for f in figs if f.text.startswith("failed")]
    daemon = {f.name: f for f in figs if f.benchmark == "daemon"}
    assert daemon["outcome at 20x"].text == "docked 1 of 1"  # a quick run: one session
    p99 = daemon["latency p99 at 20x (ms, target <= 2)"]
    assert p99.median == pytest.approx(float(p99.text), rel=1e-3) and p99.median > 0.0
    assert p99.reps == "1"  # one session: the table says so, and a repeat check sees it
    physics = next(f for f in figs if f.benchmark == "physics" and f.name != "_note")
    assert physics.median > 0.0
    text = run_all.table(figs, run_all.machine(), quick=True)
    assert "| physics |" in text and "numpy" in text
    # the repeat check: a median within the noise agrees, one 50 % off does not. The
    # spreads are set: the measured one of a quick run on a busy machine can pass 50 %
    quiet = dataclasses.replace(physics, spread=0.04)
    near = dataclasses.replace(physics, median=physics.median * 1.05, spread=0.0)
    far = dataclasses.replace(physics, median=physics.median * 1.5, spread=0.0)
    assert run_all.compare_runs([quiet], [near])[1]
    cmp_text, ok = run_all.compare_runs([quiet], [far])
    assert not ok and "NO" in cmp_text
    # a run as noisy as the gap calls it agreement
    assert run_all.compare_runs([dataclasses.replace(physics, spread=0.6)], [far])[1]


def test_run_all_reports_a_failing_benchmark_as_a_row(monkeypatch) -> None:
    def boom(quick: bool) -> dict:
        raise RuntimeError("broken on purpose")

    import benchmarks.bench_physics as physics  # noqa: PLC0415

    monkeypatch.setattr(physics, "run", boom)
    figs = run_all.run_benchmark("physics", quick=True)
    assert figs[0].text.startswith("failed: RuntimeError")


def test_run_all_rejects_unknown_benchmark(capsys) -> None:
    with pytest.raises(SystemExit) as e:
        run_all.main(["--only", "nonsense"])
    assert e.value.code == 2
    assert "unknown benchmark 'nonsense'" in capsys.readouterr().err


def test_link_and_log_benchmarks_tiny() -> None:
    from benchmarks import bench_link, bench_log  # noqa: PLC0415

    link = bench_link.measure(frames=200, garbage_batches=1)
    assert link["frames_per_s"] > 0.0
    review = bench_log.measure_review(0.002)
    assert review["cli_exit"] == 0 and review["messages"] > 0
    assert review["csv_exit"] == 0 and review["csv_peak_mb"] > 0.0


def test_collocation_satisfies_its_own_constraints(paper_problem, paper_plan) -> None:
    pytest.importorskip("casadi")
    from benchmarks.collocation import check_solution, solve_min_time  # noqa: PLC0415

    res = solve_min_time(paper_problem, "matched", paper_plan.trajectory, intervals=30)
    assert res.success, res.return_status
    viol = check_solution(paper_problem, res)
    # the boundary conditions (the start's and the dock's state and ground velocity) and
    # the limits hold to the solver's tolerance; between the nodes the path may cut a
    # sphere's surface or the cone by a few centimetres (30 coarse intervals)
    assert {"start_state", "start_velocity", "dock_velocity", "cone"} <= viol.keys()
    for name, v in viol.items():
        limit = 0.1 if name in ("no_fly", "defect_m", "cone") else 1e-5
        assert v <= limit, (name, v)
    # a minimum-time solution is no slower than the feasible plan it started from
    assert res.flight_time_s <= paper_plan.flight_time_s + 1e-6
    assert res.states.shape == (31, 6) and res.controls.shape == (30, 5)


def test_collocation_keeps_the_path_in_the_cone_where_it_nears_the_mouth() -> None:
    # suite scenario 8 (seed 7): with the cone held on the guess' nodes near the mouth
    # alone, the optimum entered the approach_length ball 52 deg off the axis, three
    # nodes up to 8.4 m outside the cone, and its gap read 17.2 %
    pytest.importorskip("casadi")
    import numpy as np  # noqa: PLC0415

    from benchmarks.collocation import check_solution, solve_min_time  # noqa: PLC0415
    from companion.planner.constraints import cone_violation  # noqa: PLC0415
    from companion.scenarios import suite  # noqa: PLC0415

    problem = problem_from_scenario(suite(load_scenario(PAPER), 9, 7)[8])
    res = solve_min_time(problem, "matched", plan(problem).trajectory)
    assert res.success, res.return_status
    assert float(np.max(cone_violation(problem, res.position_ned_m))) <= 1e-6  # nodes
    assert check_solution(problem, res)["cone"] < 1.0  # between them: one interval's cut


def test_collocation_loose_is_no_slower_than_matched(paper_problem, paper_plan) -> None:
    pytest.importorskip("casadi")
    from benchmarks.collocation import solve_min_time  # noqa: PLC0415

    matched = solve_min_time(paper_problem, "matched", paper_plan.trajectory, intervals=30)
    loose = solve_min_time(paper_problem, "loose", matched_traj(paper_problem, matched),
                           intervals=30)
    assert loose.success
    assert loose.flight_time_s <= matched.flight_time_s + 1e-3


def matched_traj(problem, res):
    """The matched solution as a Trajectory, to warm-start the loose variant."""
    import numpy as np  # noqa: PLC0415

    from benchmarks.collocation import dense_states  # noqa: PLC0415
    from companion.geometry import body_to_ned  # noqa: PLC0415
    from companion.planner.result import Trajectory  # noqa: PLC0415

    t, x, u = dense_states(problem, res, per_interval=2)
    order = np.argsort(t, kind="stable")
    t, x, u = t[order], x[order], u[order]
    keep = np.concatenate([[True], np.diff(t) > 1e-9])
    t, x, u = t[keep], x[keep], u[keep]
    body = np.column_stack([x[:, 5], u[:, 3], u[:, 4]])
    vel = body_to_ned(x[:, 3], x[:, 4], body) + problem.current_ned_mps
    return Trajectory(t, x[:, :3], vel, np.zeros_like(vel), x[:, 3], x[:, 4], u[:, 0], body)


def test_collocation_rejects_unknown_variant(paper_problem) -> None:
    pytest.importorskip("casadi")
    from benchmarks.collocation import solve_min_time  # noqa: PLC0415

    with pytest.raises(ValueError, match="unknown variant"):
        solve_min_time(paper_problem, "nonsense")


def test_collocation_body_axis_flies_without_sway_or_heave(paper_problem, paper_plan) -> None:
    pytest.importorskip("casadi")
    from benchmarks.collocation import check_solution, solve_min_time  # noqa: PLC0415

    matched = solve_min_time(paper_problem, "matched", paper_plan.trajectory, intervals=30)
    body = solve_min_time(paper_problem, "body-axis", paper_plan.trajectory, intervals=30)
    assert body.success, body.return_status
    assert abs(body.controls[:, 3:5]).max() <= 1e-6  # moving along its body axis
    assert check_solution(paper_problem, body)["sway"] <= 1e-6
    # more constrained than matched, so no faster. (Not asserted: no slower than the IDVD
    # plan, which is not a theorem, since that plan keeps a little heave in the current.)
    assert body.flight_time_s >= matched.flight_time_s - 1e-3


def test_collocation_idvd_kinematics_keeps_the_planners_pitch_rule(paper_problem,
                                                                   paper_plan) -> None:
    pytest.importorskip("casadi")
    import numpy as np  # noqa: PLC0415

    from benchmarks.collocation import _rhs_np, check_solution, solve_min_time  # noqa: PLC0415

    matched = solve_min_time(paper_problem, "matched", paper_plan.trajectory, intervals=30)
    same = solve_min_time(paper_problem, "idvd-kinematics", paper_plan.trajectory,
                          intervals=30)
    assert same.success, same.return_status
    viol = check_solution(paper_problem, same)
    assert viol["sway"] <= 1e-6 and viol["pitch_rule"] <= 1e-6
    # the pitch is the ground's flight-path angle at the first node of each interior
    # interval (every interval from the second to the last but one)
    x, u = same.states[1:-2], same.controls[1:-1]
    assert x.shape[0] == u.shape[0] == 28
    p_dot = _rhs_np(x, u, paper_problem.current_ned_mps)
    np.testing.assert_allclose(x[:, 4], np.arctan2(-p_dot[:, 2], np.hypot(p_dot[:, 0],
                                                                          p_dot[:, 1])),
                               atol=1e-6)
    # more constrained than matched, so no faster; and below the IDVD plan, which keeps
    # the same rule everywhere (not a theorem: see the variant's docstring)
    assert same.flight_time_s >= matched.flight_time_s - 1e-3
    assert same.flight_time_s <= paper_plan.flight_time_s + 1e-3


def test_replans_benchmark_tiny() -> None:
    out = replans.run(2, 7, (5.0,))
    assert out["replans"] >= 1 and out["feasible"] <= out["replans"]
    assert out["jump_deg_s_median"] >= 0.0
    assert replans.main(["--count", "1", "--at", "5"]) == 0


def test_late_dock_study_tiny(capsys: pytest.CaptureFixture[str]) -> None:
    # the dock 3 m east of where the config says, seen 6 m before the mouth: given up at
    # once, and the back-off turns away (it swept across the mouth, 1.1 m off the axis)
    out = late_dock.run((3.0,), (0.2,))
    row = out["rows"][0]
    assert row["abort_before_mouth_m"] > 4.0, row
    assert row["backoff_nearest_axis_m"] > 0.6 + 0.095, row
    assert out["outcomes"] == {"docked": 1}, row  # the retry (the lockstep loop is exact)
    assert late_dock.main(["--offsets", "3", "--currents", "0.2"]) == 0
    assert "| 3 | 0.2 |" in capsys.readouterr().out
    # the dock where the config says, a beacon with 0.1 m of noise: the plan is kept
    assert late_dock.run_noise((0.1,), 1) == {"seeds": 1, "docked": {0.1: 1}}


def test_the_optimality_benchmark_without_casadi_is_one_line_and_exit_2(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    # it stopped with a ModuleNotFoundError traceback (run_all says "not available")
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "casadi" else real(name, *a))
    assert bench_optimality.main([]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install '.[bench]'" in err, err


def test_emulator_benchmark_tiny(tmp_path: Path) -> None:
    from benchmarks import bench_emulator  # noqa: PLC0415

    pace = bench_emulator.paced(tmp_path, 20.0, 2.0)
    assert pace["sim_s"] > 0.0 and pace["frames_per_wall_s"] > 0.0
    assert 10.0 < pace["achieved_speedup"] < 30.0  # paced near 20x, a slow machine allowed
    free = bench_emulator.free_run(tmp_path, 5.0)
    assert free["sim_s"] >= 5.0 and free["real_time_factor"] > 0.0
    figs = run_all.emulator_figures({"paced": pace, "free_run": free, "free_reps": 1,
                                     "real_time_factor": free["real_time_factor"],
                                     "spread": 0.0})
    assert [f.name for f in figs] == ["paced at 20x", "free-running real-time factor"]


def test_montecarlo_benchmark_tiny() -> None:
    from benchmarks import bench_montecarlo  # noqa: PLC0415
    from companion.montecarlo import CampaignSpec  # noqa: PLC0415

    sc = load_scenario(PAPER)
    assert bench_montecarlo.campaign(sc, CampaignSpec(("standard",), 2, 0), 1, None, "t") > 0
    closed = CampaignSpec(("standard",), 1, 0, closed_loop=True)
    assert bench_montecarlo.campaign(sc, closed, 1, None, "c") > 0


def test_log_cpu_and_robustness_benchmarks_tiny() -> None:
    from benchmarks import bench_log, robustness  # noqa: PLC0415

    cpu = bench_log.measure_cpu(0.5)
    assert cpu["messages"] > 0 and cpu["size_mb"] > 0.0 and cpu["dropped"] == {}
    rob = robustness.run(2, 7)
    assert rob["count"] == 2 and 0 <= rob["feasible"] <= 2 and rob["plan_ms_median"] > 0.0
    assert robustness.main(["--count", "1"]) == 0


def test_planner_figures_from_a_tiny_run() -> None:
    figs = run_all.planner_figures(bench_planner.run(quick=True, reps=1, suite_count=1))
    assert figs and not [f.text for f in figs if f.text.startswith("failed")]
    by_name = {f.name: f for f in figs}
    assert "paper, cold" in by_name
    # the default solver with the off-axis cone entry, beside the baseline it is held to
    off = by_name["paper, off-axis cone entry, cold"]
    assert "vs nelder-mead" in off.text and off.median > 0.0
    assert "feasible 1/1" in by_name["suite, off-axis cone entry on the first 1"].text


def test_optimality_figures_from_a_tiny_run() -> None:
    pytest.importorskip("casadi")
    res = bench_optimality.run(quick=True, suite_count=1, reps=1)
    rows = run_all.optimality_figures(res)
    assert any(f.name == "paper, matched" for f in rows) and rows[-1].name == "_table"
    assert "| paper, matched |" in rows[-1].text
    # the repetitions column says how many calls each IDVD time is the median of
    by_name = {f.name: f for f in rows}
    assert by_name["paper, matched"].reps == "1 (reference), 1 (IDVD)"
    assert by_name["suite of 1, matched"].reps == (
        f"1 (reference), {bench_optimality.SUITE_REPS} per scenario (IDVD)")


def test_the_mesh_study_solves_each_mesh_and_names_the_finest(paper_problem) -> None:
    pytest.importorskip("casadi")
    rows = bench_optimality.mesh_study(paper_problem, (10, 20))
    assert [(r["variant"], r["intervals"]) for r in rows] == [
        ("matched", 10), ("matched", 20), ("idvd-kinematics", 10), ("idvd-kinematics", 20)]
    assert all(r["success"] and 40.0 < r["optimum_s"] < 60.0 for r in rows), rows
    table = bench_optimality.mesh_markdown(rows)
    # the finest mesh is the one each optimum is set against
    assert table.count("| 20 |") == 2 and table.count("| +0.00 % |") >= 2, table


@pytest.mark.parametrize("bad", ["40,x", "1,80", ""])
def test_the_mesh_study_refuses_bad_interval_counts(bad: str,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        bench_optimality.main(["--mesh", bad])
    assert stop.value.code == 2 and "--mesh" in capsys.readouterr().err
