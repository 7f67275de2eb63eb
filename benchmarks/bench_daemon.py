"""Daemon speed: telemetry-to-setpoint processing latency, setpoint period jitter at a
speed-up, and CPU use at real-time speed (targets: p99 <= 2 ms, jitter <= 10 %, <= 5 % of a
core).

    python benchmarks/bench_daemon.py [--speedup 20] [--cpu-window 20] [--config FILE]

The daemon runs in this process (so its latency samples and CPU time can be read), the
emulator as a subprocess on loopback. Latency is measured per setpoint from the return of
``link.poll`` with the telemetry that made it due to the setpoint's frame handed to the
socket (decode, session log, guidance step, encode, send). Jitter is measured on the
setpoints' vehicle time (``time_boot_ms``) and on their host send times scaled by the
speed-up. CPU is this process's (all threads: loop and log writer), over a window of
tracking; the planning worker process is reported apart.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mcap.reader import make_reader  # noqa: E402

from benchmarks.stats import summary  # noqa: E402
from companion.config import load_scenario  # noqa: E402
from companion.daemon import Daemon, DaemonOptions  # noqa: E402

WALL_LIMIT_S = 300.0  # of one session, at any speed-up


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _children_cpu_s(pid: int) -> float:
    """CPU seconds of ``pid``'s child processes other than the emulator (the planner)."""
    total = 0.0
    tick = os.sysconf("SC_CLK_TCK")
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and "spawn" in (stat.parent / "cmdline").read_text():
            total += (int(fields[11]) + int(fields[12])) / tick
    return total


def run_session(config: Path, speedup: float, out: Path, *, stop_after_tracking_s: float | None
                = None) -> dict[str, Any]:
    sc = load_scenario(config)
    port = _free_port()
    emu: dict[str, subprocess.Popen[bytes]] = {}
    marks: dict[str, float] = {}
    daemon_box: list[Daemon] = []

    def listener(kind: str, data: dict[str, Any]) -> None:
        if kind == "ready":
            emu["p"] = subprocess.Popen(
                [sys.executable, "-m", "sitl_sim", str(config), "--mavlink",
                 f"udpout:127.0.0.1:{port}", "--speedup", str(speedup), "--exit-on-dock",
                 "--max-time", "600"], cwd=ROOT, stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL)
        elif kind == "state" and data["state"] == "tracking" and "cpu0" not in marks:
            marks["cpu0"], marks["wall0"] = time.process_time(), time.monotonic()
            marks["plan0"] = _children_cpu_s(os.getpid())
            if stop_after_tracking_s is not None:
                def stop() -> None:
                    marks["cpu1"], marks["wall1"] = time.process_time(), time.monotonic()
                    marks["plan1"] = _children_cpu_s(os.getpid())
                    daemon_box[0].request_stop()
                threading.Timer(stop_after_tracking_s, stop).start()

    d = Daemon(sc, DaemonOptions(url=f"udpin:127.0.0.1:{port}", log_dir=out, auto_start=True,
                                 max_time_s=600.0), listener)
    daemon_box.append(d)
    # vehicle time stands still without telemetry, so the daemon's max_time_s cannot end a
    # session whose emulator never spoke: a wall-time limit does
    timed_out: list[bool] = []

    def give_up() -> None:
        timed_out.append(True)
        d.request_stop()

    overdue = threading.Timer(WALL_LIMIT_S, give_up)
    overdue.start()
    try:
        res = d.run()
    finally:
        overdue.cancel()
        p = emu.get("p")
        if p is not None:
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    if timed_out:
        raise RuntimeError(f"the session did not end in {WALL_LIMIT_S:g} s of wall time")
    lat = np.asarray(d.latency_ns, dtype=float) * 1e-6
    t_boot, wall = [], []
    assert res.log_path is not None
    with res.log_path.open("rb") as f:
        for _s, _c, m in make_reader(f).iter_messages(topics=["/setpoint"]):
            t_boot.append(json.loads(m.data)["t_boot_s"])
            wall.append(m.log_time * 1e-9)
    out_d: dict[str, Any] = {"state": res.state.value, "setpoints": len(t_boot),
                             "latency_ms_p50": float(np.percentile(lat, 50)),
                             "latency_ms_p99": float(np.percentile(lat, 99)),
                             "latency_ms_max": float(lat.max())}
    period = 1.0 / sc.companion.setpoint_rate_hz
    for name, series, scale in (("vehicle", t_boot, 1.0), ("wall", wall, speedup)):
        gaps = np.diff(np.asarray(series)[5:-5]) * scale
        out_d[f"period_{name}_mean_s"] = float(gaps.mean())
        out_d[f"jitter_{name}_std_pct"] = float(100 * gaps.std() / period)
        out_d[f"jitter_{name}_p99_pct"] = float(100 * np.percentile(np.abs(gaps - period),
                                                                    99) / period)
    if "cpu1" in marks:
        window = marks["wall1"] - marks["wall0"]
        out_d["cpu_window_s"] = window
        out_d["cpu_pct_of_core"] = 100 * (marks["cpu1"] - marks["cpu0"]) / window
        out_d["planner_cpu_pct_of_core"] = 100 * (marks["plan1"] - marks["plan0"]) / window
    return out_d


SESSIONS = 3  # of each kind in a full run: the figures are their medians, with the spread


def run(quick: bool = False) -> dict[str, Any]:
    """The figures for ``benchmarks.run_all``: latency and jitter at 20x, CPU at 1x, each
    the median over ``SESSIONS`` sessions (one in a quick run) with its spread: one
    session's p99 or CPU share swings by 10-25 % from the next on this machine."""
    config = ROOT / "configs" / "paper.toml"
    n = 1 if quick else SESSIONS
    fast, slow = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            fast.append(run_session(config, 20.0, Path(tmp) / f"fast{i}"))
            slow.append(run_session(config, 1.0, Path(tmp) / f"slow{i}",
                                    stop_after_tracking_s=5.0 if quick else 20.0))

    def over(runs: list[dict[str, Any]], key: str) -> dict[str, float]:
        return summary([r.get(key, float("nan")) for r in runs])

    docked = sum(r["state"] == "docked" for r in fast)
    return {"latency p50 at 20x (ms)": over(fast, "latency_ms_p50"),
            "latency p99 at 20x (ms, target <= 2)": over(fast, "latency_ms_p99"),
            "latency p99 at 1x (ms)": over(slow, "latency_ms_p99"),
            "setpoint jitter at 20x, vehicle time p99 (%)": over(fast, "jitter_vehicle_p99_pct"),
            "setpoint jitter at 20x, wall time std (%, target <= 10)":
                over(fast, "jitter_wall_std_pct"),
            "setpoint jitter at 1x, wall time std (%)": over(slow, "jitter_wall_std_pct"),
            "CPU at 1x (% of a core, target <= 5)": over(slow, "cpu_pct_of_core"),
            "outcome at 20x": f"docked {docked} of {n}"}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "paper.toml")
    ap.add_argument("--speedup", type=float, default=20.0)
    ap.add_argument("--cpu-window", type=float, default=20.0, help="wall seconds at 1x")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fast = run_session(args.config, args.speedup, Path(tmp) / "fast")
        print(f"at {args.speedup:g}x: {json.dumps(fast, indent=1)}")
        slow = run_session(args.config, 1.0, Path(tmp) / "slow",
                           stop_after_tracking_s=args.cpu_window)
        print(f"at 1x: {json.dumps(slow, indent=1)}")
    print(f"latency p99 {fast['latency_ms_p99']:.3f} ms (target <= 2 ms); "
          f"jitter at {args.speedup:g}x: vehicle-time p99 {fast['jitter_vehicle_p99_pct']:.1f} %"
          f", wall-time std {fast['jitter_wall_std_pct']:.1f} % (target <= 10 %); "
          f"CPU at 1x {slow.get('cpu_pct_of_core', float('nan')):.2f} % of a core "
          f"(target <= 5 %)")


if __name__ == "__main__":
    main()
