"""``companion montecarlo``: writes CSV, JSON and the Fig. 6 plot; bad input exits 2 with
one line; the figure's data are the rows' values."""

from __future__ import annotations

import csv
import errno
import importlib.util
import json
import math
import os
import socket
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from companion.cli import main
from companion.montecarlo import cli as montecarlo_cli
from companion.montecarlo import output
from companion.montecarlo.plots import PANELS, fig6, panel_values
from companion.montecarlo.summary import in_population
from tests.toml_text import with_keys

PAPER = Path(__file__).resolve().parents[2] / "configs" / "paper.toml"


@pytest.fixture
def fast_config(tmp_path: Path) -> Path:
    text = PAPER.read_text(encoding="utf-8").replace("[planner]\n",
                                                     "[planner]\nmax_evaluations = 400\n")
    path = tmp_path / "fast.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_cli_writes_rows_summary_and_figure(fast_config: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    code = main(["montecarlo", str(fast_config), "--experiment", "all", "--runs", "2",
                 "--seed", "3", "--workers", "2", "--out", str(out)])
    assert code == 0
    captured = capsys.readouterr()
    assert "standard" in captured.out and "8 runs" in captured.out
    assert "8/8" in captured.err  # the progress bar ended at the total
    with (out / "rows.csv").open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [(r["experiment"], r["run"]) for r in rows] == [
        (e, str(i)) for e in ("standard", "1", "2", "3") for i in range(2)]
    js = json.loads((out / "rows.json").read_text(encoding="utf-8"))
    assert len(js) == 8 and js[0]["status"] == "feasible"
    for r_csv, r_js in zip(rows, js, strict=True):
        if r_js["flight_time_s"] is not None:
            assert float(r_csv["flight_time_s"]) == r_js["flight_time_s"]
        else:
            assert r_csv["flight_time_s"] == ""
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert set(summary["experiments"]) == {"standard", "1", "2", "3"}
    assert summary["meta"]["seed"] == 3 and summary["meta"]["runs"] == 2
    assert summary["experiments"]["standard"]["success_rate"] == 1.0
    assert (out / "summary.md").read_text(encoding="utf-8").startswith("| experiment |")
    assert (out / "fig6.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*tmp*"))  # atomic writes leave no temporary files


@pytest.mark.parametrize("args, needle", [
    (["--runs", "0"], "--runs"),
    (["--runs", "many"], "--runs"),
    (["--experiment", "4"], "--experiment"),
    (["--workers", "0"], "--workers"),
    (["--solver", "magic"], "--solver"),
])
def test_bad_arguments_exit_2_with_one_line(fast_config: Path, capsys, args, needle) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["montecarlo", str(fast_config), *args])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err


def test_udp_without_closed_loop_exits_2(fast_config: Path, tmp_path: Path, capsys) -> None:
    code = main(["montecarlo", str(fast_config), "--out", str(tmp_path / "o"), "--udp"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--udp needs --closed-loop" in err


@pytest.mark.skipif(importlib.util.find_spec("distributed") is None,
                    reason="the optional dask extra is not installed")
def test_unreachable_dask_scheduler_exits_2(fast_config: Path, tmp_path: Path,
                                           capsys) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    code = main(["montecarlo", str(fast_config), "--runs", "1", "--experiment", "standard",
                 "--dask", f"tcp://127.0.0.1:{port}", "--out", str(tmp_path / "o"),
                 "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Dask scheduler" in err


def test_bad_config_and_out_exit_2(tmp_path: Path, fast_config: Path, capsys) -> None:
    assert main(["montecarlo", str(tmp_path / "missing.toml")]) == 2
    assert "missing.toml" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    assert main(["montecarlo", str(fast_config), "--out", str(blocker)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"--out {blocker}: is a file, want a folder" in err


@pytest.mark.parametrize("closed_loop", [True, False])
def test_a_bad_sim_section_is_refused_before_the_campaign(
        fast_config: Path, tmp_path: Path, capsys, closed_loop: bool) -> None:
    # planner-only too: the config is checked whole, whatever the command reads of it
    fast_config.write_text(fast_config.read_text(encoding="utf-8") + "\n[sim]\nbogus = 1\n",
                           encoding="utf-8")
    out = tmp_path / "m"
    code = main(["montecarlo", str(fast_config), "--experiment", "standard", "--runs", "1",
                 *(["--closed-loop"] if closed_loop else []), "--out", str(out),
                 "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and str(fast_config) in err and "[sim].bogus" in err
    assert not out.exists(), "no output folder"


@pytest.mark.parametrize(("key", "value"), [("vehicle_file", "nope.toml"),
                                            ("signing_key_file", "nokey.bin")])
def test_a_closed_loop_campaign_reads_the_files_sim_names_before_the_first_run(
        fast_config: Path, tmp_path: Path, capsys, key: str, value: str) -> None:
    # a missing vehicle file was found by each run in turn: exit 0, every run an error row
    fast_config.write_text(fast_config.read_text(encoding="utf-8")
                           + f'\n[sim]\n{key} = "{value}"\n', encoding="utf-8")
    out = tmp_path / "m"
    code = main(["montecarlo", str(fast_config), "--experiment", "standard", "--runs", "1",
                 "--closed-loop", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and f"[sim].{key}" in err and value in err, err
    assert not out.exists(), "no output folder"


def test_a_two_process_campaign_reads_the_companions_key_before_the_first_run(
        fast_config: Path, tmp_path: Path, capsys) -> None:
    # each run's daemon failed on it instead (an error row each)
    fast_config.write_text(with_keys(fast_config.read_text(encoding="utf-8"), "companion",
                                     'signing_key_file = "nokey.bin"'), encoding="utf-8")
    out = tmp_path / "m"
    code = main(["montecarlo", str(fast_config), "--experiment", "standard", "--runs", "1",
                 "--closed-loop", "--udp", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"companion montecarlo: {fast_config}: [companion].signing_key_file: "
                          f"{fast_config.parent / 'nokey.bin'}: cannot read: "), err
    assert not out.exists(), "no output folder"


def test_a_full_disk_names_the_file_and_what_was_written_whole_before_it(
        fast_config: Path, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch) -> None:
    # it said "cannot write output: [Errno 28] ..." and left 4 of 5 files unnamed
    real, calls = output.write_text_atomic, []

    def full_on_the_third(path, text) -> None:
        calls.append(path)
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, text)

    monkeypatch.setattr(output, "write_text_atomic", full_on_the_third)
    out = tmp_path / "m"
    code = main(["montecarlo", str(fast_config), "--experiment", "standard", "--runs", "2",
                 "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert f"cannot write {out / 'summary.json'} (No space left on device)" in err, err
    assert err.endswith("written whole before it: rows.csv, rows.json"), err
    assert len((out / "rows.csv").read_text().splitlines()) == 3  # header and both runs
    assert sorted(p.name for p in out.iterdir()) == ["rows.csv", "rows.json"]


def _rows() -> list[dict]:
    rng = np.random.default_rng(1)
    rows = []
    for e in ("standard", "1", "3"):
        for i in range(5):
            t = float(rng.uniform(40, 60))
            rows.append({"experiment": e, "run": i, "feasible": True, "success": True,
                         "flight_time_s": t,
                         "path_length_m": 2 * t, "avg_speed_mps": 2.0,
                         "violation_pct": 0.0, "rmsd_m": 1e-12, "plan_time_s": 0.5})
    rows[-1]["flight_time_s"] = math.nan  # a run with no plan: not drawn
    rows[0]["feasible"] = False  # an infeasible plan: its flight time is not drawn either
    rows[1]["success"] = rows[0]["success"] = False
    return rows


def test_a_far_run_is_off_the_scale_and_rounding_is_said() -> None:
    # one flight 10 times the others': the panel's range ends above the whiskers, says so,
    # and the run's point is still in the data; the rows' terminal RMSD, 1e-12 m, is
    # rounding (its boxes looked like a growth)
    rows = _rows()
    far = next(r for r in rows if r["experiment"] == "3" and in_population(r, "flight_time_s"))
    far["flight_time_s"] = 10.0 * 60.0
    fig = fig6(rows)
    ax_t = next(ax for ax in fig.axes if ax.get_title() == "flight time (s)")
    assert ax_t.get_ylim()[1] < far["flight_time_s"]
    said = [t.get_text() for t in ax_t.texts]
    assert said == [f"1 run off the scale, up to {far['flight_time_s']:.3g}"], said
    (pts,) = [ln for ln in ax_t.lines if ln.get_gid() == "flight_time_s/3"]
    assert far["flight_time_s"] in pts.get_ydata()
    ax_r = next(ax for ax in fig.axes if ax.get_title() == "terminal RMSD (m)")
    assert [t.get_text() for t in ax_r.texts] == ["all below 1.0e-12 m: rounding"]
    # without a far run, no note and the range is matplotlib's own
    plain = fig6(_rows())
    ax_p = next(ax for ax in plain.axes if ax.get_title() == "flight time (s)")
    assert not ax_p.texts


def test_figure_panels_hold_the_rows_values() -> None:
    rows = _rows()
    fig = fig6(rows)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == [label for _, label in PANELS] + ["success (%)"]
    bars = {p.get_gid(): p.get_height() for p in axes[-1].patches}
    assert bars == {"success/standard": 60.0, "success/1": 100.0, "success/3": 100.0}
    ax_t = axes[0]
    assert [t.get_text() for t in ax_t.get_xticklabels()] == ["standard", "exp. 1", "exp. 3"]
    for e in ("standard", "1", "3"):
        (pts,) = [ln for ln in ax_t.lines if ln.get_gid() == f"flight_time_s/{e}"]
        np.testing.assert_array_equal(pts.get_ydata(), panel_values(rows, "flight_time_s", e))
    assert panel_values(rows, "flight_time_s", "3").size == 4
    assert panel_values(rows, "flight_time_s", "standard").size == 4
    assert panel_values(rows, "violation_pct", "standard").size == 5  # all planned runs
    # the box medians (red lines) are the medians of each experiment's values
    medians = [ln for ln in ax_t.lines if ln.get_color() == "tab:red"]
    got = sorted(float(np.mean(m.get_ydata())) for m in medians)
    want = sorted(float(np.median(panel_values(rows, "flight_time_s", e)))
                  for e in ("standard", "1", "3"))
    np.testing.assert_allclose(got, want)


def test_every_campaign_file_is_written_through_a_symlink(fast_config: Path,
                                                          tmp_path: Path) -> None:
    # the figure and the rows replaced the links with regular files
    out, real = tmp_path / "m", tmp_path / "real"
    out.mkdir()
    real.mkdir()
    names = ["rows.csv", "rows.json", "summary.json", "summary.md", "fig6.png"]
    for name in names:
        (out / name).symlink_to(real / name)
    assert main(["montecarlo", str(fast_config), "--experiment", "standard", "--runs", "1",
                 "--out", str(out), "--no-progress"]) == 0
    assert all((out / name).is_symlink() for name in names)
    assert sorted(p.name for p in real.iterdir()) == sorted(names)
    assert (real / "fig6.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(("make", "named"), [
    (lambda out: (out / "rows.csv").mkdir(parents=True), "rows.csv: is a folder, want a file"),
    (lambda out: (out / "summary.md").mkdir(parents=True), "summary.md: is a folder"),
    (lambda out: (out / "fig6.png").mkdir(parents=True), "fig6.png: is a folder, want a file"),
    (lambda out: (out.mkdir(), os.mkfifo(out / "rows.json")), "rows.json: is not a regular"),
    (lambda out: out.write_text("mine"), "is a file, want a folder"),
], ids=["rows.csv", "summary.md", "fig6.png", "rows.json", "out"])
def test_every_campaign_output_is_checked_before_the_first_run(
        fast_config: Path, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch,
        *, make: Callable[[Path], object], named: str) -> None:
    # the whole campaign ran (hours at 10,000 runs) before a file it could not write was
    # found, and a folder where fig6.png goes lost the figure after the rows were written
    def no_run(*_args: object, **_kwargs: object) -> list[dict]:
        raise AssertionError("the campaign ran before its outputs were checked")

    monkeypatch.setattr(montecarlo_cli, "run_campaign", no_run)
    out = tmp_path / "m"
    make(out)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    code = main(["montecarlo", str(fast_config), "--experiment", "standard", "--runs", "3",
                 "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and f"--out {out}: " in err and named in err, err
    assert sorted(p.name for p in tmp_path.rglob("*")) == before, "nothing written"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into a read-only folder")
def test_a_read_only_out_folder_is_refused_before_the_first_run(
        fast_config: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "m"
    out.mkdir(mode=0o555)
    code = main(["montecarlo", str(fast_config), "--experiment", "standard", "--runs", "3",
                 "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "is not writable" in err and str(out) in err, err


@pytest.mark.parametrize("existed", [False, True], ids=["made-by-the-campaign", "existed"])
def test_a_ctrl_c_during_the_runs_leaves_no_folder_the_campaign_made(
        fast_config: Path, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch,
        existed: bool) -> None:
    # a Ctrl-C'd campaign left the empty --out folder it had made before its first run
    seen: list[bool] = []

    def interrupted_run(*_args: object, **_kwargs: object) -> list[dict]:
        seen.append(out.is_dir())
        raise KeyboardInterrupt

    monkeypatch.setattr(montecarlo_cli, "run_campaign", interrupted_run)
    out = tmp_path / "a" / "m"
    if existed:
        out.mkdir(parents=True)
    code = main(["montecarlo", str(fast_config), "--experiment", "standard", "--runs", "3",
                 "--out", str(out), "--no-progress"])
    assert code == 130 and capsys.readouterr().err.strip() == "interrupted"
    assert seen == [True], "the folder is made before the first run"
    assert out.is_dir() == existed
    assert out.parent.is_dir() == existed, "and the folder made above it (the leaf alone was)"


def test_the_udp_loop_runs_one_flight_at_a_time_unless_told() -> None:
    # each --udp run is two processes paced in real time: two at once on 2 cores struck
    # the funnel once under load, so the default is one worker there, the cores elsewhere
    import argparse  # noqa: PLC0415

    p = argparse.ArgumentParser()
    montecarlo_cli.add_arguments(p)
    workers = montecarlo_cli._workers
    assert workers(p.parse_args([str(PAPER), "--closed-loop", "--udp"])) == 1
    assert workers(p.parse_args([str(PAPER), "--closed-loop", "--udp", "--workers", "2"])) == 2
    assert workers(p.parse_args([str(PAPER), "--closed-loop"])) is None  # the core count
    assert montecarlo_cli._runs(1) == "1 run" and montecarlo_cli._runs(3) == "3 runs"


@pytest.mark.parametrize("at", [1, 3], ids=["in-the-rows", "in-the-summary"])
def test_a_ctrl_c_while_the_files_are_written_keeps_those_written_and_says_which(
        fast_config: Path, tmp_path: Path, capsys, monkeypatch: pytest.MonkeyPatch,
        at: int) -> None:
    # the runs done, a Ctrl-C while the figure was drawn left 4 files and said only
    # "interrupted", where the README promised none; the runs are kept, and named
    real, calls = output.write_text_atomic, []

    def interrupted_at(path, text) -> None:
        calls.append(path)
        if len(calls) == at:
            raise KeyboardInterrupt
        real(path, text)

    monkeypatch.setattr(output, "write_text_atomic", interrupted_at)
    out = tmp_path / "a" / "m"
    code = main(["montecarlo", str(fast_config), "--experiment", "standard", "--runs", "2",
                 "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 130 and err[-1] == "interrupted", err
    if at == 1:  # nothing written: the folders the campaign made go too
        assert err[0].endswith("interrupted while writing the campaign's files: none written")
        assert not out.parent.exists()
    else:
        kept = [out / "rows.csv", out / "rows.json"]
        assert err[0].endswith(f"kept {kept[0]}, {kept[1]} (each whole)"), err
        assert sorted(p.name for p in out.iterdir()) == ["rows.csv", "rows.json"]
        assert len(kept[0].read_text().splitlines()) == 3  # header and both runs


def test_an_empty_dask_address_is_bad_input(fast_config: Path, tmp_path: Path,
                                            capsys) -> None:
    # it ran the campaign locally, exit 0, as if --dask had not been given
    code = main(["montecarlo", str(fast_config), "--runs", "1", "--dask", "",
                 "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err == "companion montecarlo: --dask '': is empty, want a scheduler " \
                                "address (HOST:PORT)", err
    assert not (tmp_path / "o").exists()
