"""``companion plan``: the contract of architecture.md, checked on what the command writes.

The expected values come from the scenario file itself (read with ``tomllib``) and the
kinematics are recomputed here from the CSV's columns, so the planner is not checked
against its own arithmetic."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from companion.cli import main

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "configs" / "paper.toml"
COLUMNS = ["t", "x", "y", "z", "vn", "ve", "vd", "yaw", "pitch", "yaw_rate", "u", "v", "w"]
JSON_KEYS = {"status", "flight_time_s", "path_length_m", "plan_time_s", "solver",
             "evaluations", "violations", "violation_units", "form", "profile"}
CSV_TOL = 1e-6  # the CSV's nine significant digits, on values of order 100


def rotate_body_to_ned(yaw: np.ndarray, pitch: np.ndarray, body: np.ndarray) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) body`` row by row (planner.md, eq. 2)."""
    out = np.empty_like(body)
    for i, (psi, theta, b) in enumerate(zip(yaw, pitch, body, strict=True)):
        cy, sy, cp, sp = math.cos(psi), math.sin(psi), math.cos(theta), math.sin(theta)
        r = np.array([[cy * cp, -sy, cy * sp], [sy * cp, cy, sy * sp], [-sp, 0.0, cp]])
        out[i] = r @ b
    return out


def companion(*args: str) -> subprocess.CompletedProcess[str]:
    """``python -m companion ARGS``, as a user's shell runs it."""
    return subprocess.run([sys.executable, "-m", "companion", *args], check=False,
                          capture_output=True, text=True, timeout=120)


def read_csv(path: Path) -> dict[str, np.ndarray]:
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == COLUMNS
    data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    return {name: data[:, i] for i, name in enumerate(COLUMNS)}


def current_ned(cfg: dict) -> np.ndarray:
    speed, towards = cfg["current"]["speed"], math.radians(cfg["current"]["direction_deg"])
    return np.array([speed * math.cos(towards), speed * math.sin(towards), 0.0])


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict, Path]:
    out = tmp_path_factory.mktemp("plan") / "plan.csv"
    proc = companion("plan", str(PAPER), "--json", "--csv", str(out))
    lines = proc.stdout.splitlines()
    assert len(lines) == 1, proc.stdout + proc.stderr
    return proc.returncode, json.loads(lines[0]), out


def test_paper_plan_exits_0_with_the_json_contract(paper_run: tuple[int, dict, Path]) -> None:
    code, summary, out = paper_run
    assert code == 0, summary
    assert summary.keys() >= JSON_KEYS
    assert summary["status"] == "feasible"
    assert summary["solver"] == "route-refine"
    assert summary["evaluations"] > 0 and summary["plan_time_s"] > 0.0
    assert set(summary["violations"]) >= {"depth", "surge", "sway", "heave", "pitch",
                                          "yaw_rate", "surge_accel", "no_fly"}
    assert all(v == 0.0 for v in summary["violations"].values()), summary["violations"]
    # the form it was found in: the config's own, its entry along the axis at 1 m/s
    assert summary["form"] == {"heading": "zero-sway", "route": "graph",
                               "cone_entry": "axis", "nodes": 64, "harmonics": 4,
                               "approach_speed_mps": 1.0, "crab_deg": 0.0}
    assert set(summary["profile"]) == {"speed", "rate", "accel"}
    col = read_csv(out)
    assert summary["flight_time_s"] == pytest.approx(col["t"][-1], abs=1e-5)
    steps = np.diff(np.column_stack([col["x"], col["y"], col["z"]]), axis=0)
    assert summary["path_length_m"] == pytest.approx(
        float(np.linalg.norm(steps, axis=1).sum()), rel=1e-3)


def test_paper_csv_obeys_the_kinematics_and_the_boundary_poses(
        paper_run: tuple[int, dict, Path]) -> None:
    _, _, out = paper_run
    cfg = tomllib.loads(PAPER.read_text())
    col = read_csv(out)
    c = current_ned(cfg)
    ground = np.column_stack([col["vn"], col["ve"], col["vd"]])
    body = np.column_stack([col["u"], col["v"], col["w"]])
    # eq. 1: R(yaw, pitch) [u, v, w] + c = [vn, ve, vd] on every sample
    np.testing.assert_allclose(rotate_body_to_ned(col["yaw"], col["pitch"], body) + c, ground,
                               atol=CSV_TOL)
    # the positions' numerical derivative is the velocity: a chord's slope is the mean of
    # its two end velocities, to the second order in the step (steps of at most 0.1 s)
    t = col["t"]
    dt = np.diff(t)
    assert dt.min() > 0.0 and dt.max() <= 0.1 + 1e-6
    pos = np.column_stack([col["x"], col["y"], col["z"]])
    slope = np.diff(pos, axis=0) / dt[:, None]
    np.testing.assert_allclose(slope, 0.5 * (ground[1:] + ground[:-1]), atol=2e-3)
    # the start pose and speed of [start]: position, heading, and the ground velocity of
    # surge `speed` at (yaw, pitch) in the current; the plan's pitch is the flight-path
    # angle of that velocity (eq. 14), a little under the config's in a current
    start = cfg["start"]
    np.testing.assert_allclose(pos[0], start["position"], atol=CSV_TOL)
    assert col["yaw"][0] == pytest.approx(math.radians(start["yaw_deg"]), abs=CSV_TOL)
    v0 = rotate_body_to_ned(np.array([math.radians(start["yaw_deg"])]),
                            np.array([math.radians(start["pitch_deg"])]),
                            np.array([[start["speed"], 0.0, 0.0]]))[0] + c
    np.testing.assert_allclose(ground[0], v0, atol=CSV_TOL)
    assert col["pitch"][0] == pytest.approx(math.atan2(-v0[2], math.hypot(v0[0], v0[1])),
                                            abs=CSV_TOL)
    # the end pose of [dock]: the mouth, the dock's heading and pitch, the approach surge
    dock = cfg["dock"]
    np.testing.assert_allclose(pos[-1], dock["position"], atol=CSV_TOL)
    assert col["yaw"][-1] == pytest.approx(math.radians(dock["yaw_deg"]), abs=CSV_TOL)
    assert col["pitch"][-1] == pytest.approx(math.radians(dock["pitch_deg"]), abs=CSV_TOL)
    np.testing.assert_allclose(body[-1], [dock["approach_speed"], 0.0, 0.0], atol=CSV_TOL)
    # the final course and flight-path angle within half the entrance angle of the axis
    half = 0.5 * math.radians(dock["entrance_angle_deg"])
    course = math.atan2(ground[-1, 1], ground[-1, 0])
    assert abs(math.remainder(course - math.radians(dock["yaw_deg"]), math.tau)) < half
    gamma = math.atan2(-ground[-1, 2], math.hypot(ground[-1, 0], ground[-1, 1]))
    assert abs(gamma - math.radians(dock["pitch_deg"])) < half


def test_the_csv_holds_the_plans_values_exactly(tmp_path: Path) -> None:
    # with 9 significant digits the surge acceleration differenced from the CSV passed its
    # limit by up to 4e-5 on plans that keep to it
    from companion.config import load_scenario  # noqa: PLC0415
    from companion.plan_cli import plan_csv  # noqa: PLC0415
    from companion.planner import plan, problem_from_scenario  # noqa: PLC0415

    result = plan(problem_from_scenario(load_scenario(PAPER)))
    assert result.trajectory is not None
    out = tmp_path / "p.csv"
    out.write_text(plan_csv(result))
    col = read_csv(out)
    np.testing.assert_array_equal(np.column_stack([col[c] for c in COLUMNS]),
                                  result.trajectory.csv_rows())


def test_paper_csv_keeps_every_limit_and_clears_every_grown_sphere(
        paper_run: tuple[int, dict, Path]) -> None:
    _, _, out = paper_run
    cfg = tomllib.loads(PAPER.read_text())
    veh = cfg["vehicle"]
    col = read_csv(out)
    tol = CSV_TOL
    assert col["u"].min() >= veh["surge_min"] - tol
    assert col["u"].max() <= veh["surge_max"] + tol
    assert np.abs(col["v"]).max() <= veh["sway_max"] + tol
    assert np.abs(col["w"]).max() <= veh["heave_max"] + tol
    assert np.abs(col["pitch"]).max() <= math.radians(veh["pitch_max_deg"]) + tol
    assert np.abs(col["yaw_rate"]).max() <= math.radians(veh["yaw_rate_max_deg"]) + tol
    surge_accel = np.diff(col["u"]) / np.diff(col["t"])
    assert np.abs(surge_accel).max() <= veh["accel_max"] + 1e-4
    assert col["z"].min() >= veh["depth_min"] - tol
    assert col["z"].max() <= veh["depth_max"] + tol
    # the heading rate column is the heading's derivative
    mid_rate = np.diff(np.unwrap(col["yaw"])) / np.diff(col["t"])
    np.testing.assert_allclose(mid_rate, 0.5 * (col["yaw_rate"][1:] + col["yaw_rate"][:-1]),
                               atol=2e-3)
    pos = np.column_stack([col["x"], col["y"], col["z"]])
    grow = 0.5 * veh["diameter"] + cfg["planner"]["safety_margin"]
    assert cfg["no_fly"], "the paper scenario has spheres to clear"
    for zone in cfg["no_fly"]:
        gap = np.linalg.norm(pos - np.asarray(zone["center"]), axis=1) - zone["radius"]
        assert gap.min() >= grow - tol, (zone, gap.min())


def write_variant(tmp_path: Path, old: str, new: str, name: str = "scn.toml") -> Path:
    text = PAPER.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path


def test_a_start_below_surge_min_is_named_as_the_cause(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # the search reports what it could not mend (surge, and the rates a slow start
    # drives); the message now also says why: no plan can start below surge_min
    cfg = write_variant(tmp_path, "speed = 1.0                   # m/s surge, assumed",
                        "speed = 0.2")
    assert main(["plan", str(cfg)]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "surge" in err
    assert err.endswith("([start].speed 0.2 m/s is below [vehicle].surge_min 0.5: no plan "
                        "starts there)\n"), err


def test_a_cross_current_the_dock_cannot_take_exits_3_naming_the_course(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # 1.5 m/s across the axis: no entry in the surge limits brings the course within 20 deg
    cfg = write_variant(tmp_path, "speed = 0.35          # m/s, paper\n"
                                  "direction_deg = 45.0",
                        "speed = 1.5\ndirection_deg = 90.0")
    out = tmp_path / "plan.csv"
    assert main(["plan", str(cfg), "--json", "--csv", str(out)]) == 3
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert summary["status"] == "infeasible"
    assert summary["violations"]["approach_course"] > 0.0
    assert summary["violation_units"]["approach_course"] == "rad"  # not degrees
    assert set(summary["violation_units"]) == set(summary["violations"])
    assert "approach_course" in captured.err and captured.err.count("\n") == 1
    assert captured.err.endswith("(no trajectory: --csv not written)\n"), captured.err
    assert not out.exists(), "no trajectory, no CSV"
    # the text summary says n/a where there is no figure
    png = tmp_path / "plan.png"
    assert main(["plan", str(cfg), "--csv", str(out), "--plot", str(png)]) == 3
    captured = capsys.readouterr()
    assert "flight time   n/a\n" in captured.out and "path length   n/a\n" in captured.out
    course = summary["violations"]["approach_course"]
    assert f"violations    approach_course {course:g} rad" in captured.out  # with its unit
    assert captured.err.endswith("(no trajectory: --csv and --plot not written)\n")
    assert not png.exists()


def test_a_start_too_close_to_the_dock_is_bad_input(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = write_variant(tmp_path, "position = [50.0, 50.0, 5.0]", "position = [149.0, 75.0, 10.0]")
    assert main(["plan", str(cfg), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1
    assert str(cfg) in captured.err and "[start] and [dock]" in captured.err
    assert "too close" in captured.err


@pytest.mark.parametrize(("old", "new", "named"), [
    ("surge_max = 2.0 ", "surge_maxx = 2.0 ",
     "[vehicle].surge_max: is required ([vehicle].surge_maxx is given: misspelt?)"),
    ("radius = 8.0", "radius = -8.0", "radius"),
    ("surge_min = 0.5 ", "surge_min = nan ", "[vehicle].surge_min"),
])
def test_a_bad_config_exits_2_with_one_line_naming_file_and_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str,
        named: str) -> None:
    cfg = write_variant(tmp_path, old, new)
    assert main(["plan", str(cfg), "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1, captured.err
    assert str(cfg) in captured.err and named in captured.err, captured.err


def test_a_missing_config_and_a_missing_output_folder_exit_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.toml"
    assert main(["plan", str(missing)]) == 2
    assert str(missing) in capsys.readouterr().err
    csv = tmp_path / "no" / "such" / "plan.csv"
    assert main(["plan", str(PAPER), "--csv", str(csv)]) == 2
    err = capsys.readouterr().err
    assert "--csv" in err and str(csv) in err
    assert not csv.parent.exists()


@pytest.mark.parametrize(("option", "name", "why"), [
    ("--csv", "taken", "is a folder"),
    ("--plot", "taken", "is a folder"),
    ("--plot", "plan.txt", "want a .png file"),
    ("--csv", "scn.toml", "is the config file itself"),
    ("--plot", "a" * 300 + ".png", "cannot be used (File name too long)"),
    ("--plot", "scn.toml/x.png", "is a file"),
])
def test_an_unusable_output_exits_2_before_planning_and_writes_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, name: str,
        why: str) -> None:
    cfg = write_variant(tmp_path, "# The paper", "# A copy of the paper")
    (tmp_path / "taken").mkdir()
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    out = tmp_path / name
    assert main(["plan", str(cfg), "--csv", str(tmp_path / "plan.csv"), option, str(out)]
                if option == "--plot" else ["plan", str(cfg), option, str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option in err and why in err, err
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()} == before
    assert not any((tmp_path / "taken").iterdir())


def test_bad_input_from_the_shell_prints_no_traceback(tmp_path: Path) -> None:
    proc = companion("plan", str(tmp_path / "x.toml"))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and proc.stderr.count("\n") == 1, proc.stderr
    proc = companion("plan", str(PAPER), "--solver", "simplex")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "simplex" in proc.stderr, proc.stderr


def test_the_plot_is_a_png_and_the_text_summary_names_the_status(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "plan.png"
    assert main(["plan", str(PAPER), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20_000  # a figure, not an empty canvas
    out = capsys.readouterr().out
    assert out.splitlines()[0].split() == ["status", "feasible"]
    assert "violations    none" in out


def test_the_same_file_for_both_outputs_is_refused(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    same = tmp_path / "same.png"
    assert main(["plan", str(PAPER), "--csv", str(same), "--plot", str(tmp_path / "." /
                                                                     "same.png")]) == 2
    assert "--csv and --plot name the same file" in capsys.readouterr().err
    assert not same.exists()


def test_an_empty_output_name_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", str(PAPER), "--csv", ""]) == 2
    assert "--csv : is empty, want a file name" in capsys.readouterr().err


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux's /proc")
def test_when_one_output_cannot_be_written_neither_is(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    # /proc passes the checks made before planning (a folder, writable to root) but takes
    # no new file: the CSV, ready first, must not be left behind alone
    csv = tmp_path / "plan.csv"
    code = main(["plan", str(PAPER), "--csv", str(csv), "--plot", "/proc/plan.png"])
    err = capsys.readouterr().err
    if code == 2 and "its folder is not writable" in err:
        pytest.skip("not root: /proc is refused before planning")
    assert code == 2 and err.count("\n") == 1, err
    assert "--plot /proc/plan.png: cannot write" in err and ".tmp" not in err, err
    assert list(tmp_path.iterdir()) == []


def test_a_bad_sim_section_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    # the emulator's section, checked whole by every command that reads the config
    cfg = tmp_path / "scn.toml"
    cfg.write_text(PAPER.read_text(encoding="utf-8") + "\n[sim]\nspeedupp = 3\n",
                   encoding="utf-8")
    assert main(["plan", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(cfg) in err and "[sim].speedupp" in err, err


def test_nelder_meads_form_names_no_route() -> None:
    # Nelder-Mead starts from the naive guess (jerks and harmonics zero): it flies no route,
    # and its form said "graph"
    from companion.config import load_scenario  # noqa: PLC0415
    from companion.plan_cli import result_summary  # noqa: PLC0415
    from companion.planner import (  # noqa: PLC0415
        PlanResult,
        PlanStatus,
        problem_from_scenario,
    )

    sc = load_scenario(PAPER)
    options = problem_from_scenario(sc).options
    dock = problem_from_scenario(sc).dock
    for solver, route in (("nelder-mead", None), ("route-refine", "graph")):
        r = PlanResult(PlanStatus.FEASIBLE, solver, None, {}, 1.0, 1, 1, 0.1,
                       options=options, dock=dock)
        assert result_summary(r)["form"]["route"] == route
        # Nelder-Mead has no route, so no way into the cone chosen for it either
        assert result_summary(r)["form"]["cone_entry"] == (route and "axis")
