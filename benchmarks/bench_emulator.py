"""Emulator pacing and speed.

1. Paced: ``--speedup K`` (default 20) with a pymavlink client attached; over ``--duration``
   wall seconds (default 60), simulated time (time_boot_ms) against K x the wall clock.
2. Free-running: ``--free-run --max-time S``; simulated seconds per wall second.

    python benchmarks/bench_emulator.py [--speedup 20] [--duration 60] [--free-sim 600]
"""

from __future__ import annotations

import argparse
import os

os.environ["MAVLINK20"] = "1"

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.sitl.emulator_harness import Client, free_udp_port, scenario_text  # noqa: E402


def paced(tmp: Path, speedup: float, duration_s: float) -> dict[str, float]:
    cfg = tmp / "paced.toml"
    cfg.write_text(scenario_text())
    port = free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "sitl_sim", str(cfg), "--mavlink",
                             f"udpin:127.0.0.1:{port}", "--speedup", str(speedup)], cwd=ROOT)
    c = Client(f"udpout:127.0.0.1:{port}")
    try:
        c.autopilot_heartbeat(wall_s=15.0)
        first = None
        frames = 0
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            m = c.recv()
            if m is None:
                continue
            frames += 1
            if m.get_type() == "SYSTEM_TIME":
                sample = (time.monotonic(), m.time_boot_ms / 1000.0)
                first = first or sample
                last = sample
        wall = last[0] - first[0]
        sim = last[1] - first[1]
        return {"speedup": speedup, "wall_s": wall, "sim_s": sim,
                "achieved_speedup": sim / wall,
                "error_percent": 100.0 * (sim / (speedup * wall) - 1.0),
                "frames_per_wall_s": frames / duration_s}
    finally:
        c.close()
        proc.terminate()
        proc.wait(timeout=10)


def free_run(tmp: Path, sim_s: float) -> dict[str, float]:
    cfg = tmp / "free.toml"
    cfg.write_text(scenario_text())
    result = tmp / "free.json"
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-m", "sitl_sim", str(cfg), "--mavlink",
                    f"udpin:127.0.0.1:{free_udp_port()}", "--free-run", "--max-time",
                    str(sim_s), "--result", str(result)], cwd=ROOT, check=True, timeout=600)
    wall = time.monotonic() - t0
    done = json.loads(result.read_text())["sim_time_s"]
    return {"sim_s": done, "wall_s_incl_startup": wall, "real_time_factor": done / wall}


def run(quick: bool = False) -> dict:
    """One paced run (10 or 30 wall s at 20x) and free runs (1 x 30 or 3 x 200 sim s)."""
    import statistics  # noqa: PLC0415

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        pace = paced(tmp, 20.0, 10.0 if quick else 30.0)
        free = [free_run(tmp, 30.0 if quick else 200.0) for _ in range(1 if quick else 3)]
    factors = [f["real_time_factor"] for f in free]
    return {"paced": pace, "free_run": free[-1], "free_reps": len(free),
            "real_time_factor": statistics.median(factors),
            "spread": (max(factors) - min(factors)) / statistics.median(factors)}


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--speedup", type=float, default=20.0)
    p.add_argument("--duration", type=float, default=60.0, help="wall seconds, paced run")
    p.add_argument("--free-sim", type=float, default=600.0, help="simulated s, free run")
    a = p.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        print(json.dumps({"paced": paced(tmp, a.speedup, a.duration),
                          "free_run": free_run(tmp, a.free_sim)}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
