"""The real two-process closed loop, for spot checks: ``companion run`` (the daemon, with
its planner worker) and the emulator (``python -m sitl_sim``) talking MAVLink over UDP on
127.0.0.1, the emulator sped up ``SPEEDUP`` times. Both processes are always stopped.

The outcome comes from the emulator's result file; replans and the flown-against-planned
RMSD from the daemon's session log (``/plan``, ``/vehicle/state``, ``/guidance/state``).
Timing depends on the machine's load, so unlike the lockstep loop these rows are not
reproducible to the bit.
"""

from __future__ import annotations

import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from companion.config import Scenario
from companion.errors import CompanionError
from companion.montecarlo.closed_loop import default_max_time_s, path_distances
from companion.montecarlo.scenario_toml import scenario_toml
from companion.scenario_files import with_absolute_files

SPEEDUP = 20.0
READY_WALL_S = 60.0
STOP_WALL_S = 5.0
SLACK_WALL_S = 60.0
ROOT = Path(__file__).resolve().parents[2]


class LoopError(CompanionError, RuntimeError):
    """The two-process loop could not be run (a process did not start or answer)."""


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=STOP_WALL_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=STOP_WALL_S)


def _env() -> dict[str, str]:
    path = os.environ.get("PYTHONPATH", "")
    return dict(os.environ, PYTHONUNBUFFERED="1",
                PYTHONPATH=str(ROOT) + (os.pathsep + path if path else ""))


def _log_metrics(log: Path) -> tuple[int, float]:
    """(replans, flown RMSD) from a session log."""
    from mcap.reader import make_reader  # noqa: PLC0415 (only this mode reads logs)

    plans: list[tuple[int, dict[str, Any]]] = []
    states: list[tuple[int, str]] = []
    flown: list[tuple[int, list[float]]] = []
    with log.open("rb") as f:
        for _s, ch, msg in make_reader(f).iter_messages(
                topics=["/plan", "/vehicle/state", "/guidance/state"]):
            data = json.loads(msg.data)
            if ch.topic == "/plan":
                plans.append((msg.log_time, data))
            elif ch.topic == "/guidance/state":
                states.append((msg.log_time, data["state"]))
            else:
                flown.append((msg.log_time, data["position_ned_m"]))
    # every plan made is logged; the preflight plan only once it is flown
    replans = max(len(plans) - 1, 0)
    start = next((t for t, s in states if s == "tracking"), None)
    if start is None:
        return replans, math.nan
    end = next((t for t, s in states if s == "docked"), math.inf)
    followed = [(t, p) for t, p in plans if p["status"] == "feasible"]
    paths = [np.asarray(p["trajectory"]["position_ned_m"], dtype=float) for _, p in followed]
    groups: dict[int, list[list[float]]] = {}
    for t, pos in flown:
        live = [i for i, (pt, _) in enumerate(followed) if pt <= t]
        if start <= t < end and live:
            groups.setdefault(live[-1], []).append(pos)
    if not groups:
        return replans, math.nan
    sq = np.concatenate([path_distances(np.asarray(pts), paths[i]) ** 2
                         for i, pts in groups.items()])
    return replans, math.sqrt(float(np.mean(sq)))


def fly_udp(scenario: Scenario, *, solver: str | None = None,
            max_time_s: float | None = None) -> dict[str, Any]:
    """Fly ``scenario`` with the daemon and the emulator as two processes."""
    t_wall = time.perf_counter()
    limit = max_time_s if max_time_s is not None else default_max_time_s(scenario)
    if solver is not None:
        from dataclasses import replace  # noqa: PLC0415

        scenario = replace(scenario, planner=replace(scenario.planner, solver=solver))
    with tempfile.TemporaryDirectory(prefix="mc-udp-") as tmp_name:
        tmp = Path(tmp_name)
        cfg = tmp / "scenario.toml"
        # a copy in another folder: the files the scenario names must be found from there
        cfg.write_text(scenario_toml(with_absolute_files(scenario)), encoding="utf-8")
        port = free_udp_port()
        logs, result = tmp / "logs", tmp / "result.json"
        with (tmp / "daemon.log").open("wb") as out:
            daemon = subprocess.Popen(
                [sys.executable, "-m", "companion", "run", str(cfg), "--connect",
                 f"udpin:127.0.0.1:{port}", "--log-dir", str(logs), "--auto-start",
                 "--max-time", str(limit)], stdout=out, stderr=subprocess.STDOUT, env=_env())
        emulator = None
        try:
            deadline = time.monotonic() + READY_WALL_S
            while not list(logs.glob("*.mcap")):
                if daemon.poll() is not None or time.monotonic() > deadline:
                    raise LoopError("the daemon did not start: " + (tmp / "daemon.log")
                                    .read_text(errors="replace")[-300:].replace("\n", " "))
                time.sleep(0.05)
            time.sleep(0.3)  # its socket is bound just after the log is opened
            with (tmp / "emulator.log").open("wb") as out:
                emulator = subprocess.Popen(
                    [sys.executable, "-m", "sitl_sim", str(cfg), "--mavlink",
                     f"udpout:127.0.0.1:{port}", "--speedup", str(SPEEDUP), "--result",
                     str(result), "--exit-on-dock", "--max-time", str(limit)],
                    stdout=out, stderr=subprocess.STDOUT, env=_env())
            try:
                emulator.wait(timeout=limit / SPEEDUP + SLACK_WALL_S)
            except subprocess.TimeoutExpired:
                raise LoopError("the emulator did not finish in time") from None
            if not result.exists():
                raise LoopError("the emulator wrote no result")
            verdict = json.loads(result.read_text(encoding="utf-8"))
        finally:
            if emulator is not None:
                _stop(emulator)
            _stop(daemon)
        replans, rmsd = _log_metrics(sorted(logs.glob("*.mcap"))[-1])

    def num(key: str) -> float:
        v = verdict.get(key)
        return float(v) if isinstance(v, int | float) else math.nan

    outcome = str(verdict.get("outcome", "unknown"))
    return {"outcome": outcome, "flight_reason": str(verdict.get("reason", "")),
            "docked": outcome == "docked",
            "mouth_offset_m": num("mouth_offset_m"),
            "approach_angle_deg": num("approach_angle_deg"), "entry_speed_mps": num("speed_mps"),
            "replans": replans, "flown_rmsd_m": rmsd, "flown_time_s": num("sim_time_s"),
            "closed_loop_wall_s": time.perf_counter() - t_wall}
