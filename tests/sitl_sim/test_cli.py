"""Bad input to sitl-sim: one line naming what was wrong, exit code 2, no traceback."""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pytest

from companion.review.reader import open_recording
from sitl_sim.cli import main
from sitl_sim.parts import signing_key_of
from sitl_sim.sim_config import load_whole_scenario, sim_config_of
from tests.sitl.emulator_harness import ROOT, free_udp_port, scenario_text


def one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    with pytest.raises(SystemExit) as info:
        code = main(argv)
        raise SystemExit(code)
    err = capsys.readouterr().err
    assert info.value.code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_unknown_sim_key_names_file_and_key(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text(sim="warp_drive = true"))
    err = one_line_error(capsys, [str(cfg), "--mavlink", "udpin:127.0.0.1:14550"])
    assert str(cfg) in err and "[sim].warp_drive" in err


def test_missing_config_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    err = one_line_error(capsys, [str(tmp_path / "nope.toml"), "--mavlink",
                                  "udpin:127.0.0.1:14550"])
    assert "nope.toml" in err


@pytest.mark.parametrize(("args", "fragment"), [
    (["--mavlink", "127.0.0.1:14550"], "--mavlink"),
    (["--mavlink", "udpin:127.0.0.1:1", "--speedup", "0"], "--speedup"),
    (["--mavlink", "udpin:127.0.0.1:1", "--max-time", "nan"], "--max-time"),
    (["--mavlink", "udpin:127.0.0.1:1", "--speedup", "5", "--free-run"], "not allowed with"),
    ([], "--mavlink"),
])
def test_bad_options(tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
                     fragment: str) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    assert fragment in one_line_error(capsys, [str(cfg), *args])


def test_signing_key_file_missing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text(sim=f'signing_key_file = "{tmp_path / "k"}"'))
    err = one_line_error(capsys, [str(cfg), "--mavlink", "udpin:127.0.0.1:14550"])
    assert "signing_key_file" in err


@pytest.mark.parametrize(("text", "key"), [
    (scenario_text(sim="[sim.dock_truth]\noffset_m = [1e308, 0.0, 0.0]"),
     "[sim.dock_truth].offset_m"),
    (scenario_text(start=(1e39, 50.0, 5.0)), "[start].position"),
    (scenario_text().replace("[current]\nspeed = 0.0", "[current]\nspeed = 1e300"),
     "[current].speed"),
])
def test_a_finite_value_beyond_its_bound_is_one_line_not_a_traceback(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, key: str) -> None:
    # the validator took them and msg.pack crashed on MAVLink's float32 fields
    cfg = tmp_path / "s.toml"
    cfg.write_text(text)
    err = one_line_error(capsys, [str(cfg), "--mavlink", f"udpout:127.0.0.1:{free_udp_port()}",
                                  "--free-run", "--max-time", "1"])
    assert f"{cfg}: {key}: must be" in err and "bound on" in err, err


def test_a_vehicle_file_that_is_not_one_is_named_by_the_config_and_key(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # "p.toml: step_s: is required" named neither the config nor [sim].vehicle_file
    (tmp_path / "p.toml").write_text(scenario_text())
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text(sim="vehicle_file = 'p.toml'"))
    err = one_line_error(capsys, [str(cfg), "--mavlink", "udpin:127.0.0.1:14550"])
    assert f"{cfg}: [sim].vehicle_file: {tmp_path / 'p.toml'}: step_s: is required" in err, err


def test_signing_key_file_is_read_beside_the_config(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # as the companion reads [companion].signing_key_file and the emulator [sim].vehicle_file:
    # relative to the config's folder, whatever the working folder (it was the working one)
    (tmp_path / "cfg").mkdir()
    (tmp_path / "cfg" / "key.bin").write_bytes(bytes(range(32)))
    cfg = tmp_path / "cfg" / "s.toml"
    cfg.write_text(scenario_text(sim='signing_key_file = "key.bin"'))
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    sc = load_whole_scenario(cfg)
    assert signing_key_of(sc, sim_config_of(sc)) == bytes(range(32))


@pytest.mark.parametrize("option", ["--result", "--log"])
@pytest.mark.parametrize(("target", "problem"), [
    ("taken", "is a folder"),
    ("missing/out.json", "its folder does not exist"),
    ("s.toml", "is the config file itself"),
])
def test_unusable_output_path_is_refused_before_the_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, target: str,
        problem: str) -> None:
    cfg = tmp_path / "s.toml"
    text = scenario_text()
    cfg.write_text(text)
    (tmp_path / "taken").mkdir()
    err = one_line_error(capsys, [str(cfg), "--mavlink", f"udpin:127.0.0.1:{free_udp_port()}",
                                  "--free-run", "--max-time", "1", option,
                                  str(tmp_path / target)])
    assert option in err and str(tmp_path / target) in err and problem in err, err
    assert cfg.read_text() == text, "the config is untouched"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["s.toml", "taken"], \
        "nothing written"


def test_result_and_log_in_one_file_is_refused_before_the_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # one output overwrote the other (exit 0)
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    both = tmp_path / "x.json"
    err = one_line_error(capsys, [str(cfg), "--mavlink", f"udpin:127.0.0.1:{free_udp_port()}",
                                  "--free-run", "--max-time", "1", "--result", str(both),
                                  "--log", str(tmp_path / "." / "x.json")])
    assert "--log" in err and "--result" in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"], "nothing written"


def test_a_refused_tcp_connection_is_one_line_and_exit_1(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # pymavlink's retries printed "[Errno 111] Connection refused sleeping" twice first
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    assert main([str(cfg), "--mavlink", f"tcp:127.0.0.1:{port}", "--max-time", "1"]) == 1
    out = capsys.readouterr()
    assert out.out == "" and out.err.count("\n") == 1 and "refused" in out.err, out


def test_max_time_writes_a_timeout_result_atomically(tmp_path: Path) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    result = tmp_path / "r.json"
    proc = subprocess.run(
        [sys.executable, "-m", "sitl_sim", str(cfg), "--mavlink",
         f"udpin:127.0.0.1:{free_udp_port()}", "--free-run", "--max-time", "30",
         "--result", str(result), "--log", str(tmp_path / "truth.mcap")], cwd=ROOT,
        capture_output=True, text=True, timeout=60, check=False)
    assert proc.returncode == 0, proc.stderr
    import json  # noqa: PLC0415

    data = json.loads(result.read_text())
    assert data["outcome"] == "timeout"
    assert data["sim_time_s"] == pytest.approx(30.0, abs=0.05)
    assert {"mouth_offset_m", "approach_angle_deg", "speed_mps"} <= set(data)
    assert not list(tmp_path.glob(".*.tmp")), "no temporary file left behind"
    # the truth log, closed cleanly, ends with the same verdict
    rec = open_recording(tmp_path / "truth.mcap")
    assert rec.clean
    outcomes = rec.json("/truth/outcome")
    assert outcomes and outcomes[-1]["result"]["outcome"] == "timeout"
    states = rec.json("/truth/state")
    assert states[-1]["time_s"] == pytest.approx(30.0, abs=0.2)


def test_sigterm_stops_cleanly(tmp_path: Path) -> None:
    import signal  # noqa: PLC0415

    from tests.sitl.emulator_harness import Client  # noqa: PLC0415

    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    port = free_udp_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl_sim", str(cfg), "--mavlink", f"udpin:127.0.0.1:{port}",
         "--speedup", "10"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    c = Client(f"udpout:127.0.0.1:{port}")
    try:
        c.autopilot_heartbeat(wall_s=15.0)  # it runs
        proc.send_signal(signal.SIGTERM)
        _out, err = proc.communicate(timeout=10)
        assert proc.returncode == 0, err
        assert "Traceback" not in err
    finally:
        c.close()
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=5)


def test_an_address_that_cannot_be_bound_is_one_line(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    assert main([str(cfg), "--mavlink", "udpin:192.0.2.1:14550"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "udpin:192.0.2.1:14550" in err


def test_seed_overrides_the_config_and_makes_the_run_repeatable(tmp_path: Path) -> None:
    import json  # noqa: PLC0415

    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text(speed=1.0, sim="seed = 1\n[sim.current]\nspeed_noise = 0.3\n"
                                                "speed_max = 1.0"))

    def final(seed: int, name: str) -> dict:
        result = tmp_path / name
        proc = subprocess.run(
            [sys.executable, "-m", "sitl_sim", str(cfg), "--mavlink",
             f"udpin:127.0.0.1:{free_udp_port()}", "--free-run", "--max-time", "20",
             "--seed", str(seed), "--result", str(result)], cwd=ROOT, capture_output=True,
            text=True, timeout=60, check=False)
        assert proc.returncode == 0, proc.stderr
        return json.loads(result.read_text())

    a, b, c = final(3, "a.json"), final(3, "b.json"), final(4, "c.json")
    assert a["seed"] == b["seed"] == 3 and c["seed"] == 4  # not the config's 1
    assert a["final_position_ned_m"] == b["final_position_ned_m"]  # the same current drawn
    assert a["final_position_ned_m"] != c["final_position_ned_m"]


@pytest.mark.parametrize("option", ["--result", "--log"])
def test_a_fifo_output_is_refused_before_the_run(tmp_path: Path, option: str) -> None:
    # the verdict's temporary file was renamed over it, and the truth log waited for ever
    # for a reader to open the FIFO (a subprocess, so that a wait ends at the timeout)
    import os  # noqa: PLC0415
    import stat  # noqa: PLC0415

    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    fifo = tmp_path / "out"
    os.mkfifo(fifo)
    proc = subprocess.run(
        [sys.executable, "-m", "sitl_sim", str(cfg), "--mavlink",
         f"udpin:127.0.0.1:{free_udp_port()}", "--free-run", "--max-time", "1", option,
         str(fifo)], cwd=ROOT, capture_output=True, text=True, timeout=30, check=False)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert f"{fifo}: {option}: is not a regular file" in proc.stderr, proc.stderr
    assert stat.S_ISFIFO(fifo.lstat().st_mode)


def test_the_result_is_written_through_a_symlink(tmp_path: Path) -> None:
    import json  # noqa: PLC0415

    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    (tmp_path / "real").mkdir()
    target, link = tmp_path / "real" / "r.json", tmp_path / "r.json"
    link.symlink_to(target)
    proc = subprocess.run(
        [sys.executable, "-m", "sitl_sim", str(cfg), "--mavlink",
         f"udpin:127.0.0.1:{free_udp_port()}", "--free-run", "--max-time", "2",
         "--result", str(link)], cwd=ROOT, capture_output=True, text=True, timeout=60,
        check=False)
    assert proc.returncode == 0, proc.stderr
    assert link.is_symlink() and json.loads(target.read_text())["outcome"] == "timeout"
    assert [p.name for p in (tmp_path / "real").iterdir()] == ["r.json"]


@pytest.mark.parametrize("option", ["--result", "--log"])
def test_an_empty_output_name_is_named_as_empty(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str],
                                                option: str) -> None:
    # it said ".: --result: is a folder, want a file"
    cfg = tmp_path / "s.toml"
    cfg.write_text(scenario_text())
    err = one_line_error(capsys, [str(cfg), "--mavlink", f"udpin:127.0.0.1:{free_udp_port()}",
                                  "--free-run", "--max-time", "1", option, ""])
    assert f"'': {option}: is empty, want a file name" in err, err
